"""Online deflection compensator core: the two estimators agree with the compliance model and
with each other on the plant held at rest, the correction cancels the deflection within its
bounds and rate limits, hold-then-zero on a lost input, chunked == whole, the offline residual,
the refusals, and the params file."""

from __future__ import annotations

from dataclasses import replace
import math
from pathlib import Path

from conftest import digest_with_and_without_jit
import numpy as np
import pytest

from fsw_robot_sim.compliance import compliance_model, tcp_deflection
from fsw_robot_sim.deflection import (compensator_init, compensator_step, CompensatorParams,
                                      estimate_deflection)
from fsw_robot_sim.description import load_robot_params, WELD_POSTURE_Q
from fsw_robot_sim.plant import plant_init, plant_step, sensor_reading
from fsw_robot_sim.plant_types import PlantParams, ProcessWrench
from launch_scripts.common.paramspec import build, load_params_file

REPO = Path(__file__).resolve().parents[1]
ROBOT = load_robot_params()
CM = compliance_model(ROBOT)
QUIET = PlantParams(ft_noise_force=0.0, ft_noise_torque=0.0, ft_cutoff_hz=0.0)
Q = np.array(WELD_POSTURE_Q)
F_WELD = np.array([350.0, 1050.0, -7000.0, 3.0, -1.0, -28.0])
DT = 0.004


def _sensor(F_T_T):
    return sensor_reading(ROBOT, QUIET, F_T_T)


@pytest.fixture(scope='module')
def at_rest():
    """Plant outputs after 10 s held at the weld posture under the weld wrench."""
    s = plant_init(ROBOT, QUIET, Q)
    w = ProcessWrench(t=0.0, F_T_T=F_WELD)
    o = None
    for i in range(2500):
        o, s = plant_step(ROBOT, QUIET, s, command=None, wrench=w if i == 0 else None,
                          dt=QUIET.exchange_period)
    return o


def test_config_file_holds_exactly_the_compensator_parameters_with_their_defaults():
    path = REPO / 'config' / 'deflection_compensator.yaml'
    values = load_params_file(path, 'deflection_compensator')
    assert set(values) == set(CompensatorParams.__dataclass_fields__)
    # The defaults, but for what the elastostatic identification found (its test reruns it).
    built = build(CompensatorParams, values)
    assert replace(built, identified_compliance_T=(0.0,) * 9,
                   identified_sag_T=(0.0,) * 3) == CompensatorParams()
    assert any(built.identified_compliance_T) and any(built.identified_sag_T)
    text = path.read_text()
    for name in values:
        line = next(i for i, s in enumerate(text.splitlines()) if s.strip().startswith(name))
        assert '[est:' in text.splitlines()[line - 1] or '[lit:' in text.splitlines()[line - 1]


def test_both_estimators_measure_the_plant_deflection_at_rest(at_rest):
    o = at_rest
    R = None
    measured_W = o.p_WT - o.p_WT_nominal
    from fsw_robot_sim.compliance import tool_pose
    _, R = tool_pose(CM, o.theta)
    measured_T = R.T @ measured_W
    d_c = estimate_deflection(CompensatorParams(estimator='compliance'), CM, F_S_S=o.F_S_S,
                              q=o.q, q_motor=o.theta)
    d_j = estimate_deflection(CompensatorParams(estimator='joint_deflection'), CM,
                              F_S_S=None, q=o.q, q_motor=o.theta)
    print(f'deflection in the tool frame [mm]: plant {measured_T * 1e3}, compliance '
          f'{d_c * 1e3}, joint deflection {d_j * 1e3}')
    # The observer is the forward kinematics of the two sides: exact.
    assert np.allclose(d_j, measured_T, rtol=0.0, atol=1e-12)
    # The compliance model from the sensor's wrench: first order, 0.3 %.
    assert np.linalg.norm(d_c - measured_T) < 0.003 * np.linalg.norm(measured_T)
    # The sensor wrench moved to the TCP is the process wrench: same as the model with it.
    ref = tcp_deflection(CM, o.theta, F_T_T=F_WELD, frame='tool')[:3]
    assert np.allclose(d_c, ref, rtol=0.0, atol=1e-12)
    assert abs(measured_T[0]) > 5e-4  # a deflection worth compensating


def test_the_compiled_joint_estimate_is_pinocchios_rigid_fk_difference_plus_the_identified_part():
    """The kernel (``deflection_kernel.joint_estimate``) against Pinocchio's FK of both sides
    and the identified compliance of the Python model (``compliance.identified_displacement``),
    over postures across the workspace: within 1e-13 m (the rounding of a ~1e-3 m difference
    of ~2 m positions, 1e-15 m each)."""
    from fsw_robot_sim.compliance import (identified_displacement, IdentifiedModel, tool_pose,
                                          tool_wrench_from_sensor)
    rng = np.random.default_rng(7)
    C_id = rng.uniform(-2e-8, 2e-8, 9)
    # A tool turned in the sensor frame (the shipped one is not: R_ST = I would hide a
    # transposed or missing rotation of the sensor force).
    robot = replace(ROBOT, tool_abc=(0.3, -0.2, 0.5))
    cm = compliance_model(robot, IdentifiedModel(identified_compliance_T=tuple(C_id)))
    assert np.abs(cm.R_ST - np.eye(3)).max() > 0.1
    p = CompensatorParams(identified_compliance_T=tuple(C_id))
    lo, hi = np.array(robot.q_min), np.array(robot.q_max)
    worst, largest = 0.0, 0.0
    for _ in range(200):
        theta = rng.uniform(lo + 0.01, hi - 0.01)
        q = theta + rng.uniform(-5e-3, 5e-3, 6)
        F_S = np.concatenate((rng.uniform(-8000.0, 8000.0, 3), rng.uniform(-300.0, 300.0, 3)))
        d = estimate_deflection(p, cm, F_S_S=F_S, q=q, q_motor=theta)
        (p_l, _), (p_m, R) = tool_pose(cm, q), tool_pose(cm, theta)
        ref = R.T @ (p_l - p_m) + identified_displacement(
            cm, tool_wrench_from_sensor(cm, F_S), gravity=False)
        worst = max(worst, float(np.abs(d - ref).max()))
        largest = max(largest, float(np.abs(ref).max()))
    print(f'compiled vs Pinocchio: worst {worst:.3g} m of estimates up to {largest:.3g} m')
    assert largest > 1e-3 and worst <= 1e-13


_SCRIPT = '''
import hashlib
import numpy as np
from fsw_robot_sim.deflection import compensator_init, compensator_step, CompensatorParams
from fsw_robot_sim.description import load_robot_params, WELD_POSTURE_Q
rng = np.random.default_rng(3)
p = CompensatorParams(identified_compliance_T=tuple(rng.uniform(-2e-8, 2e-8, 9)),
                      correction_rate_max=(0.05, 0.05))
s = compensator_init(load_robot_params(), p)
q0 = np.array(WELD_POSTURE_Q)
h = hashlib.sha256()
for k in range(400):
    theta = q0 + rng.uniform(-0.02, 0.02, 6)
    kw = dict(F_S_S=rng.uniform(-900.0, 900.0, 6), q=theta + rng.uniform(-3e-4, 3e-4, 6),
              q_motor=theta, offset_T=rng.uniform(-1e-3, 1e-3, 2),
              travel_T=rng.uniform(-0.01, 0.01, 3)) if k % 7 else {}
    out, s = compensator_step(p, s, t=k * 0.004, dt=0.004, **kw)
    h.update(out.correction_T.tobytes() + s.y.tobytes() + bytes([out.saturated, out.stale]))
print(h.hexdigest())
'''


def test_the_compiled_cycle_and_numba_disable_jit_give_the_same_bits():
    jit, plain = digest_with_and_without_jit(_SCRIPT)
    assert len(jit) == 64 and jit == plain


def _read_only(a):
    a = np.array(a, dtype=np.float64)
    a.flags.writeable = False
    return a


def test_read_only_inputs_use_the_cycle_compensator_init_loaded():
    """A direct run hands the plant's outputs over as read-only views; the kernels must not
    compile a second signature for them at the first cycle."""
    from fsw_robot_sim import deflection_kernel as dk
    p = CompensatorParams(identified_compliance_T=(1e-9,) * 9)
    s = compensator_init(ROBOT, p)
    known = {k: len(getattr(dk, k).signatures) for k in ('joint_estimate', 'correction')}
    for k in range(3):
        out, s = compensator_step(p, s, t=k * DT, dt=DT, F_S_S=_read_only(F_WELD / 10),
                                  q=_read_only(Q + 1e-4), q_motor=_read_only(Q),
                                  offset_T=_read_only([1e-4, 0.0, 0.0]),
                                  travel_T=_read_only([0.008, 0.0, 0.0]))
    assert out.deflection_T is not None
    assert {k: len(getattr(dk, k).signatures) for k in known} == known


def _run(params, n, *, inputs, state=None, offset=None):
    state = compensator_init(ROBOT, params) if state is None else state
    outs = []
    for k in range(n):
        t = k * DT
        kw = inputs(t)
        out, state = compensator_step(params, state, t=t, dt=DT, offset_T=offset, **kw)
        outs.append(out)
    return outs, state


def test_correction_cancels_the_in_plane_deflection_and_leaves_the_tool_axis_alone():
    p = CompensatorParams(estimator='compliance')
    F_S = _sensor(F_WELD)
    outs, _ = _run(p, 500, inputs=lambda t: {'F_S_S': F_S, 'q_motor': Q})
    d = tcp_deflection(CM, Q, F_T_T=F_WELD, frame='tool')[:3]
    c = outs[-1].correction_T
    assert np.allclose(c[:2], -d[:2], rtol=0.0, atol=1e-12) and c[2] == 0.0
    rate = np.diff(np.array([o.correction_T[:2] for o in outs]), axis=0) / DT
    assert np.max(np.abs(rate)) <= 0.005 + 1e-12
    assert any(o.saturated for o in outs[:20]) and not outs[-1].saturated


def test_correction_is_bounded_and_a_step_is_followed_at_the_rate_limit():
    p = CompensatorParams(estimator='compliance', correction_max=(0.0005, 0.004),
                          filter_time_constant=0.0)
    F_S = _sensor(F_WELD)
    outs, _ = _run(p, 300, inputs=lambda t: {'F_S_S': F_S, 'q_motor': Q})
    c = np.array([o.correction_T for o in outs])
    d = tcp_deflection(CM, Q, F_T_T=F_WELD, frame='tool')[:3]
    assert np.max(np.abs(c[:, 0])) == pytest.approx(0.0005, abs=1e-15)
    assert c[-1, 1] == pytest.approx(-d[1], abs=1e-12)
    # |d_y| = 0.81 mm at 5 mm/s: 0.16 s of rate limit.
    n_rate = int(abs(d[1]) / (0.005 * DT))
    assert np.allclose(np.diff(c[:n_rate, 1]), -0.005 * DT, rtol=1e-9, atol=0.0)


def test_a_lost_input_is_held_then_the_correction_returns_to_zero():
    p = CompensatorParams(estimator='compliance')
    F_S = _sensor(F_WELD)
    outs, _ = _run(p, 600, inputs=lambda t: {'F_S_S': F_S, 'q_motor': Q} if t < 1.2 else {})
    t = np.array([o.t for o in outs])
    c = np.array([o.correction_T[:2] for o in outs])
    stale = np.array([o.stale for o in outs])
    before = c[t < 1.2][-1]
    held = (t >= 1.2) & (t <= 1.2 - DT + p.hold_time + 1e-9)
    assert held.any() and np.allclose(c[held], before, rtol=0.0, atol=0.0)
    assert not stale[held].any() and stale[t > 1.25].all()
    assert np.all(c[-1] == 0.0)
    fall = np.diff(np.abs(c[(t > 1.23) & (t < 1.3), 0]))
    assert np.allclose(fall, -0.005 * DT, rtol=1e-9)


def test_split_run_equals_single_run():
    p = CompensatorParams(estimator='joint_deflection')
    rng = np.random.default_rng(3)
    qs = Q + 1e-3 * rng.standard_normal((200, 6))
    thetas = Q + 1e-3 * rng.standard_normal((200, 6))

    def inputs(t):
        k = int(round(t / DT))
        return {'q': qs[k % 200], 'q_motor': thetas[k % 200]}

    whole, _ = _run(p, 200, inputs=inputs)
    state = compensator_init(ROBOT, p)
    split = []
    for k in range(200):
        out, state = compensator_step(p, state, t=k * DT, dt=DT, **inputs(k * DT))
        split.append(out)
        if k == 99:  # a fresh start from the same state object, twice: no hidden state
            out2, _ = compensator_step(p, state, t=100 * DT, dt=DT, **inputs(100 * DT))
    assert all(np.array_equal(a.correction_T, b.correction_T) for a, b in zip(whole, split))
    assert np.array_equal(out2.correction_T, split[100].correction_T)


def test_with_the_offline_offset_only_the_residual_is_corrected():
    p = CompensatorParams(estimator='compliance', filter_time_constant=0.0)
    F_S = _sensor(F_WELD)
    d = tcp_deflection(CM, Q, F_T_T=F_WELD, frame='tool')[:3]
    pre = -0.8 * d[:2]  # the program already takes 80 % off
    outs, _ = _run(p, 300, inputs=lambda t: {'F_S_S': F_S, 'q_motor': Q}, offset=pre)
    assert np.allclose(outs[-1].correction_T[:2] + pre, -d[:2], rtol=0.0, atol=1e-12)
    # gain scales the residual: half of it, and none (the offline program acts alone).
    half, _ = _run(replace(p, gain=0.5), 300, inputs=lambda t: {'F_S_S': F_S, 'q_motor': Q},
                   offset=pre)
    assert np.allclose(half[-1].correction_T[:2], -0.5 * (d[:2] + pre), rtol=0.0, atol=1e-12)
    off, _ = _run(replace(p, gain=0.0), 300, inputs=lambda t: {'F_S_S': F_S, 'q_motor': Q},
                  offset=pre)
    assert all(not np.any(o.correction_T) for o in off)


@pytest.mark.parametrize('kw, message', [
    ({'F_S_S': [0.0, 0.0, math.nan, 0, 0, 0], 'q_motor': Q},
     r'F_S_S = \[0.0, 0.0, nan, 0.0, 0.0, 0.0\] must be 6 finite values \[N, N\*m\]'),
    ({'F_S_S': [0.0, 0.0, -3.0e5, 0, 0, 0], 'q_motor': Q},
     r'F_S_S force 300000 N exceeds force_max = 20000 N'),
    ({'F_S_S': [0.0, 0.0, -7.0e3, 0, 0, 5.0e4], 'q_motor': Q},
     r'F_S_S torque 50000 N\*m exceeds torque_max = 2000 N\*m'),
    ({'F_S_S': np.zeros(6), 'q_motor': [0.0, 3.0, 0.0, 0.0, 0.0, 0.0]},
     r'q_motor = \[0.0, 3.0, 0.0, 0.0, 0.0, 0.0\] is outside the joint limits'),
    ({'F_S_S': np.zeros(6), 'q_motor': Q, 'offset_T': [0.0, math.inf]},
     r'offset_T = \[0.0, inf\] must be 2 finite values'),
])
def test_bad_input_is_refused_naming_it_and_leaves_the_state_unchanged(kw, message):
    p = CompensatorParams(estimator='compliance')
    state = compensator_init(ROBOT, p)
    with pytest.raises(ValueError, match=message):
        compensator_step(p, state, t=0.0, dt=DT, **kw)
    assert state.t_valid is None and np.all(state.c == 0.0)


def test_an_absurd_joint_deflection_is_refused():
    p = CompensatorParams(estimator='joint_deflection')
    state = compensator_init(ROBOT, p)
    with pytest.raises(ValueError, match=r'\|q - q_motor\| = 0.1 rad exceeds '
                                         r'joint_deflection_max = 0.02 rad'):
        compensator_step(p, state, t=0.0, dt=DT, q=Q + np.array([0, 0.1, 0, 0, 0, 0]),
                         q_motor=Q)
    with pytest.raises(ValueError, match=r't = 0.0, dt = 0.0: t must be finite and dt'):
        compensator_step(p, state, t=0.0, dt=0.0, q=Q, q_motor=Q)


def test_while_the_tool_travels_only_the_deflection_across_the_travel_is_corrected():
    p = CompensatorParams(estimator='compliance', filter_time_constant=0.0)
    F_S = _sensor(F_WELD)
    d = tcp_deflection(CM, Q, F_T_T=F_WELD, frame='tool')[:3]
    travel = np.array([0.0, -0.5 / 60, 0.0])  # +y world at 500 mm/min, tool y is -y world
    outs, _ = _run(p, 300, inputs=lambda t: {'F_S_S': F_S, 'q_motor': Q, 'travel_T': travel})
    c = outs[-1].correction_T
    assert c[1] == 0.0 and c[0] == pytest.approx(-d[0], abs=1e-12)
    # Along the tool axis (a plunge) there is no travel in the plane: both components.
    plunge = np.array([0.0, 0.0, 3e-4])
    outs, _ = _run(p, 300, inputs=lambda t: {'F_S_S': F_S, 'q_motor': Q, 'travel_T': plunge})
    assert np.allclose(outs[-1].correction_T[:2], -d[:2], rtol=0.0, atol=1e-12)
    # The in-plane part counts from 10 % of the travel speed (and 1 µm/s) on.
    for share, across in ((0.09, False), (0.11, True)):
        v = np.array([0.0, -share, np.sqrt(1.0 - share ** 2)]) * 3e-4
        outs, _ = _run(p, 300, inputs=lambda t: {'F_S_S': F_S, 'q_motor': Q, 'travel_T': v})
        c = outs[-1].correction_T
        assert (c[1] == 0.0) == across and c[0] == pytest.approx(-d[0], abs=1e-12), share
    slow = np.array([0.0, -0.9e-6, 0.0])
    outs, _ = _run(p, 300, inputs=lambda t: {'F_S_S': F_S, 'q_motor': Q, 'travel_T': slow})
    assert np.allclose(outs[-1].correction_T[:2], -d[:2], rtol=0.0, atol=1e-12)
