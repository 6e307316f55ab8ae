"""The compiled process step (``fsw_process_model.process_kernel``): the same bits as the Python
model modules on random states of every model and surface option, and the same bits with
``NUMBA_DISABLE_JIT=1``."""

from __future__ import annotations

from dataclasses import replace

from conftest import digest_with_and_without_jit
import numpy as np

from fsw_process_model.params import ProcessParams
from fsw_process_model.process import process_step, ProcessState

FIELDS = ('k_d', 'c_d', 'plunge_depth', 'plunge_depth_nominal', 'plunge_depth_compensated',
          'plunge_rate', 'phase', 'temperature', 'fault')


def _variants():
    base = ProcessParams()
    steps = ((0.05, 0.1, 0.2), (0.0, 0.02, 0.05), (0.001, -0.0005, 0.0008))
    for model in ('static', 'linear', 'nonlinear'):
        for averaged in (True, False):
            for feats in (((0.0,), (0.0,), (0.0,)), steps):
                for waviness in (0.0, 4e-4):
                    for vibration in (True, False):
                        yield replace(base, model=model, shoulder_averaged_surface=averaged,
                                      profile_feature_start=feats[0],
                                      profile_feature_length=feats[1],
                                      profile_feature_height=feats[2],
                                      waviness_amplitude=waviness,
                                      vibration_enabled=vibration,
                                      noise_rms=0.01 if vibration else 0.0)


def _random_steps(params, rng, n):
    """``n`` random (state, step arguments): in and out of contact, through the plate, tilted
    tools, spindle stopped or turning either way, several step sizes."""
    top = params.plate_top_z
    for _ in range(n):
        p = np.array([rng.uniform(1.4, 2.2), rng.uniform(-0.5, 0.5),
                      top + (rng.uniform(-0.008, 0.002) if rng.random() < 0.5
                             else rng.uniform(-3e-4, 1e-4))])
        quat = rng.normal(size=4) if rng.random() < 0.5 else (
            np.array([1.0, 0.0, 0.0, 0.0]) + rng.normal(size=4) * 1e-3)
        quat /= np.linalg.norm(quat)
        state = ProcessState(t=rng.uniform(0.0, 10.0), theta=rng.uniform(0.0, 1.2),
                             spindle_angle=rng.uniform(0.0, 1000.0),
                             phase=str(rng.choice(['approach', 'plunge', 'dwell', 'weld',
                                                   'retract', 'done'])), fault=None,
                             v_filt=tuple((rng.normal(size=3) * 0.01).tolist()))
        yield state, dict(t=state.t + 0.004, p_WT=p, quat_WT=quat,
                          V_WT=rng.normal(size=6) * [0.01, 0.01, 0.001, 0.1, 0.1, 0.1],
                          spindle_speed=float(rng.choice([0.0, 157.0, -120.0,
                                                          rng.uniform(-200.0, 200.0)])),
                          dt=float(rng.choice([0.004, 0.001, 0.012])),
                          p_WT_nominal=p + rng.normal(size=3) * 1e-4, quat_WT_nominal=quat)


def _same(a, b):
    (oa, sa), (ob, sb) = a, b
    return (oa.F_T_T.tobytes() == ob.F_T_T.tobytes() and oa.n_W.tobytes() == ob.n_W.tobytes()
            and all(repr(getattr(oa, f)) == repr(getattr(ob, f)) for f in FIELDS)
            and repr(sa) == repr(sb))


def test_compiled_step_gives_the_bits_of_the_python_modules_for_every_model_and_surface():
    rng = np.random.default_rng(3)
    n = 0
    for params in _variants():
        compiled, python = replace(params, engine='compiled'), replace(params, engine='python')
        for state, kw in _random_steps(params, rng, 100):
            a = process_step(compiled, state, **kw)
            b = process_step(python, state, **kw)
            assert _same(a, b), (params.model, params.shoulder_averaged_surface, kw, a, b)
            n += 1
    assert n == 48 * 100


def test_the_random_steps_reach_contact_and_a_plunge_through():
    # What the comparison above covers: force in contact and the latched plunge-through.
    rng = np.random.default_rng(3)
    params = next(iter(_variants()))
    outs = [process_step(params, s, **kw)[0] for s, kw in _random_steps(params, rng, 200)]
    assert sum(o.F_T_T[2] < 0.0 for o in outs) > 40
    assert sum(o.fault is not None for o in outs) > 5


_SCRIPT = '''
import hashlib
from dataclasses import replace
import numpy as np
from fsw_process_model.params import ProcessParams
from fsw_process_model.process import process_init, process_step
h = hashlib.sha256()
for model in ('static', 'linear', 'nonlinear'):
    p = replace(ProcessParams(), model=model, waviness_amplitude=4e-4)
    s = process_init(p)
    for k in range(300):
        z = p.plate_top_z + 1e-3 - 2e-5 * k
        o, s = process_step(p, s, t=0.004 * k, p_WT=np.array([1.8, 0.001 * k, z]),
                            quat_WT=np.array([1.0, 0.0, 0.0, 0.0]),
                            V_WT=np.array([0.0, 0.008, -0.005, 0.0, 0.0, 0.0]),
                            spindle_speed=157.0, dt=0.004)
        h.update(o.F_T_T.tobytes() + o.n_W.tobytes() + repr((o.k_d, o.c_d, s)).encode())
print(h.hexdigest())
'''


def test_jit_and_numba_disable_jit_give_the_same_bits():
    jit, plain = digest_with_and_without_jit(_SCRIPT)
    assert len(jit) == 64 and jit == plain


def test_each_kernel_function_gives_the_bits_of_its_python_model_function():
    # Dense samples where the subtle operations act: on the ramps (x ** 2 of the shoulder
    # mean, which is libm's pow and not x * x), the static model's travel term, the noise sum.
    from fsw_process_model import forces, process_kernel as kern, vibration, workpiece
    rng = np.random.default_rng(9)
    steps = ((0.05, 0.1, 0.2), (0.0, 0.02, 0.05), (0.001, -0.0005, 0.0008))
    for averaged in (True, False):
        p = replace(ProcessParams(), shoulder_averaged_surface=averaged, waviness_amplitude=4e-4,
                    profile_feature_start=steps[0], profile_feature_length=steps[1],
                    profile_feature_height=steps[2])
        pf, feats, _, _ = kern.pack(p)
        for s in rng.uniform(0.03, 0.27, 20000):   # s = y + 0.15 along the default profile
            x, y = rng.uniform(1.5, 2.1), s - 0.15
            assert kern.surface(pf, feats, x, y) == workpiece.contact_surface_height(p, x, y)
    for model in ('static', 'linear', 'nonlinear'):
        p = replace(ProcessParams(), model=model)
        pf, _, comps, harm = kern.pack(p)
        for _ in range(20000):
            depth = rng.uniform(-1e-4, 7e-3)
            rate, omega = rng.normal() * 1e-3, rng.uniform(-200.0, 200.0)
            travel, hard = abs(rng.normal()) * 0.01, rng.uniform(0.2, 1.6)
            assert kern._axial_force(pf, depth, rate, omega, travel, hard) == \
                forces.axial_force(p, depth, rate, spindle_speed=omega, travel_speed=travel,
                                   hardness=hard)
        for t, angle in zip(rng.uniform(0.0, 100.0, 5000), rng.uniform(0.0, 1e4, 5000)):
            assert kern._modulation(pf, comps, harm, t, angle) == \
                vibration.modulation(p, t, angle)
