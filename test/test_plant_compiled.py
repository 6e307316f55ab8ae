"""The compiled plant engine against the Pinocchio reference, each difference stated against the
rounding floor (the Pinocchio engine against itself with one input one ulp away): link dynamics
at random states, exchanges of every integrator, a changed description; the compiled code
against itself as plain Python; the state contract and the error messages."""

from __future__ import annotations

import dataclasses

from conftest import digest_with_and_without_jit
import numpy as np
import pinocchio as pin
import pytest

from fsw_robot_sim import symbolic
from fsw_robot_sim.description import build_pinocchio_model, load_robot_params
from fsw_robot_sim.dynamics import FlexibleJointModel
from fsw_robot_sim.plant import (JointCommand, plant_init, plant_model, plant_outputs,
                                 plant_step, PlantOutputs, PlantParams, PlantState,
                                 ProcessWrench)
from fsw_robot_sim.plant_compiled import closed_form_model

ROBOT = load_robot_params()
COMP = PlantParams(engine='compiled')
PIN = PlantParams(engine='pinocchio')
EPS = float(np.finfo(float).eps)
N_W = np.array([0.0, 0.0, -1.0])
FIELDS = ('q', 'v', 'tau', 'theta', 'theta_dot', 'tau_m', 'p_WT', 'quat_WT', 'V_WT',
          'p_WT_nominal', 'quat_WT_nominal', 'F_S_S', 'F_T_T')


def _up(a):
    return np.nextafter(a, np.inf)


def test_the_default_engine_is_compiled():
    assert PlantParams().engine == 'compiled'
    assert plant_model(ROBOT, COMP).compiled is not None
    assert plant_model(ROBOT, PIN).compiled is None


def test_mass_matrix_bias_and_acceleration_agree_with_pinocchio_at_the_one_ulp_floor():
    cp = plant_model(ROBOT, COMP).compiled
    fm = FlexibleJointModel(ROBOT)
    m, d = fm.model, fm.data
    rng = np.random.default_rng(3)
    err, floor = np.zeros(3), np.zeros(3)

    def pin_all(q, v, tau, F):
        M = pin.crba(m, d, q).copy()
        M = np.triu(M) + np.triu(M, 1).T
        hg = pin.rnea(m, d, q, v, np.zeros(6)).copy()
        return M, hg, fm.link_acceleration(q, v, tau, F).copy()

    for _ in range(1000):
        q = rng.uniform(ROBOT.q_min, ROBOT.q_max)
        v = rng.uniform(-np.array(ROBOT.v_max), ROBOT.v_max)
        tau, F = rng.normal(0.0, 5e3, 6), rng.normal(0.0, 3e3, 6)
        ref = pin_all(q, v, tau, F)
        got = cp.link_dynamics(q, v, tau, F)
        nudged = pin_all(_up(q), _up(v), _up(tau), _up(F))
        scale = [EPS * np.abs(r).max() for r in ref]
        err = np.maximum(err, [np.abs(g - r).max() / s for g, r, s in zip(got, ref, scale)])
        floor = np.maximum(floor, [np.abs(u - r).max() / s for u, r, s in zip(nudged, ref, scale)])
    print(f'\ncompiled vs Pinocchio over 1000 states, in eps * max|.|: M {err[0]:.1f}, '
          f'h + G {err[1]:.1f}, qdd {err[2]:.1f}; Pinocchio vs itself one ulp away: '
          f'M {floor[0]:.1f}, h + G {floor[1]:.1f}, qdd {floor[2]:.1f}')
    assert np.all(err <= 5.0 * floor)


def _sequence(pp, n, *, tz=0.0, nudge=False):
    q0 = np.array(pp.initial_q)
    s = plant_init(ROBOT, pp, _up(q0) if nudge else q0)
    out = []
    for i in range(n):
        t = i * pp.exchange_period
        v = np.array([0.01, -0.02, 0.01, 0.1, 0.0, 0.3])
        cmd = JointCommand(t=t, q=q0 + v * (t + pp.ipo_period), v=v)
        F = np.array([0.0, 0.0, -7000.0 * min(1.0, t / 0.05), 0.0, 0.0, tz])
        w = ProcessWrench(t=t, F_T_T=F, k_d=5e6, c_d=1e4, n_W=N_W)
        o, s = plant_step(ROBOT, pp, s, command=cmd, wrench=w, dt=pp.exchange_period)
        out.append(o)
    return out


@pytest.mark.parametrize('scheme', ['euler', 'heun', 'rk4'])
@pytest.mark.parametrize('n, tz', [(1, 0.0), (100, 0.0), (100, 3000.0)])
def test_exchanges_of_every_integrator_agree_with_pinocchio_within_the_one_ulp_floor(
        scheme, n, tz):
    comp = _sequence(dataclasses.replace(COMP, integrator=scheme), n, tz=tz)
    ref = _sequence(dataclasses.replace(PIN, integrator=scheme), n, tz=tz)
    nudged = _sequence(dataclasses.replace(PIN, integrator=scheme), n, tz=tz, nudge=True)
    if tz:
        # 3 kN·m about the tool axis exceeds A6's 2 kN·m: the clipped, anti-windup servo runs.
        assert min(o.tau_m[5] for o in ref) == min(o.tau_m[5] for o in comp) == -2000.0
    worst = 0.0
    for f in FIELDS:
        d = max(np.abs(getattr(a, f) - getattr(b, f)).max() for a, b in zip(comp, ref))
        fl = max(np.abs(getattr(a, f) - getattr(b, f)).max() for a, b in zip(nudged, ref))
        scale = EPS * max(np.abs(getattr(b, f)).max() for b in ref)
        if f == 'tau':
            # K (theta - q) cancels two terms of ~1e6 N·m: their rounding is the floor.
            K = np.array(ROBOT.joint_stiffness)
            scale = EPS * max(np.abs(K * b.theta).max() for b in ref)
        elif f in ('F_S_S', 'F_T_T'):
            # The axial force is k_d n·(p_WT - p0): the rounding of positions of ~2 m.
            scale = max(scale, EPS * 5e6 * max(np.abs(b.p_WT).max() for b in ref))
        worst = max(worst, d / max(fl, scale))
        assert d <= 8.0 * max(fl, scale), (f, d, fl)
    print(f'\n{scheme}, {n} exchanges, {tz} N*m about the tool axis: compiled vs Pinocchio at '
          f'most {worst:.1f} x the one-ulp floor of any output')


def test_a_changed_payload_gets_its_own_closed_form_model_that_agrees_with_pinocchio():
    robot = dataclasses.replace(ROBOT, payload_mass=300.0)
    table = symbolic.table_from_robot(robot, build_pinocchio_model(robot, armature=True)[0])
    assert table.digest() != symbolic.load_terms().digest
    model = closed_form_model(robot)
    assert model.digest == table.digest()
    cp = plant_model(robot, COMP).compiled
    fm = FlexibleJointModel(robot)
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = rng.uniform(robot.q_min, robot.q_max)
        v = rng.uniform(-1.0, 1.0, 6)
        tau, F = rng.normal(0.0, 5e3, 6), rng.normal(0.0, 3e3, 6)
        qdd = cp.link_dynamics(q, v, tau, F)[2]
        ref = fm.link_acceleration(q, v, tau, F)
        assert np.abs(qdd - ref).max() < 1e3 * EPS * np.abs(ref).max()
    # The payload really entered: the default description's model gives another answer.
    other = plant_model(ROBOT, COMP).compiled.link_dynamics(q, v, tau, F)[2]
    assert np.abs(other - ref).max() > 1e-6 * np.abs(ref).max()


_SCRIPT = '''
import hashlib, sys
import numpy as np
from fsw_robot_sim.description import load_robot_params
from fsw_robot_sim.plant import JointCommand, plant_init, plant_step, PlantParams, ProcessWrench
robot = load_robot_params()
h = hashlib.sha256()
for scheme in ('euler', 'heun', 'rk4'):
    pp = PlantParams(engine='compiled', integrator=scheme, ft_compensate_weight=False,
                     ft_bias=(1.0, 2.0, 3.0, 0.1, 0.2, 0.3))
    q0 = np.array(pp.initial_q)
    s = plant_init(robot, pp, q0)
    for i in range(12):
        t = i * 0.004
        v = np.array([0.01, -0.02, 0.01, 0.1, 0.0, 0.3 + 3.0 * (i == 5)])
        cmd = JointCommand(t=t, q=q0 + v * (t + 0.012), v=v)
        F = np.array([0.0, 0.0, -7000.0 * min(1.0, t / 0.02), 0.0, 0.0, 3000.0 * (i > 8)])
        w = ProcessWrench(t=t, F_T_T=F, k_d=5e6 * (i != 3), c_d=1e4, n_W=np.array([0, 0, -1.0]))
        o, s = plant_step(robot, pp, s, command=cmd, wrench=w, dt=0.004 * (1 + (i == 7)))
        for a in (o.q, o.v, o.tau_m, o.p_WT, o.quat_WT, o.V_WT, o.F_S_S, o.F_T_T, s.x):
            h.update(a.tobytes())
        h.update(bytes([o.clamped]))
print(h.hexdigest())
'''


def test_jit_and_numba_disable_jit_give_the_same_bits_on_a_short_run():
    jit, plain = digest_with_and_without_jit(_SCRIPT)
    assert len(jit) == 64 and jit == plain


def test_chunked_exchange_equals_two_exchanges_and_the_given_state_is_not_modified():
    s = plant_init(ROBOT, COMP, np.array(COMP.initial_q))
    cmd = JointCommand(t=0.0, q=np.array(COMP.initial_q) + 0.001, v=np.zeros(6))
    w = ProcessWrench(t=0.0, F_T_T=np.array([0.0, 0.0, -7000.0, 0.0, 0.0, 0.0]), k_d=5e6,
                      c_d=1e4, n_W=N_W)
    x0 = s.x.copy()
    o1, s1 = plant_step(ROBOT, COMP, s, command=cmd, wrench=w, dt=0.004)
    o2, s2 = plant_step(ROBOT, COMP, s1, command=None, wrench=None, dt=0.004)
    o, s12 = plant_step(ROBOT, COMP, s, command=cmd, wrench=w, dt=0.008)
    assert np.array_equal(s.x, x0) and s1.x is not s.x
    for f in FIELDS:
        if f != 'F_S_S':    # the sensor takes one sample per call
            assert np.array_equal(getattr(o, f), getattr(o2, f)), f
    assert np.array_equal(s12.x, s2.x) and s12.k == s2.k == 8
    again, _ = plant_step(ROBOT, COMP, s, command=cmd, wrench=w, dt=0.004)
    assert all(np.array_equal(getattr(again, f), getattr(o1, f)) for f in FIELDS)


def test_a_state_whose_fields_were_replaced_is_stepped_from_those_fields():
    s = plant_init(ROBOT, COMP, np.array(COMP.initial_q))
    w = ProcessWrench(t=0.0, F_T_T=np.array([0.0, 0.0, -7000.0, 0.0, 0.0, 0.0]), k_d=5e6,
                      c_d=1e4, n_W=N_W)
    _, s1 = plant_step(ROBOT, COMP, s, command=None, wrench=w, dt=0.004)
    a, _ = plant_step(ROBOT, COMP, s1, command=None, wrench=None, dt=0.004)
    b, _ = plant_step(ROBOT, COMP, dataclasses.replace(s1, packed=None), command=None,
                      wrench=None, dt=0.004)
    assert all(np.array_equal(getattr(a, f), getattr(b, f)) for f in FIELDS)
    x = s1.x.copy()
    x[18] += 0.01     # A1 motor turning
    c, _ = plant_step(ROBOT, COMP, dataclasses.replace(s1, x=x), command=None, wrench=None,
                      dt=0.004)
    ref, _ = plant_step(ROBOT, PIN, dataclasses.replace(s1, x=x, packed=None), command=None,
                        wrench=None, dt=0.004)
    assert not np.array_equal(c.theta, a.theta)
    assert np.abs(c.theta - ref.theta).max() < 1e-12


def test_t0_outputs_agree_with_the_pinocchio_engine():
    s_c = plant_init(ROBOT, COMP, np.array(COMP.initial_q))
    s_p = plant_init(ROBOT, PIN, np.array(PIN.initial_q))
    assert np.abs(s_c.x - s_p.x).max() < 1e-15
    o_c, o_p = plant_outputs(ROBOT, COMP, s_c), plant_outputs(ROBOT, PIN, s_p)
    for f in FIELDS:
        ref = getattr(o_p, f)
        assert np.abs(getattr(o_c, f) - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max()), f


def test_bad_inputs_are_refused_with_the_messages_of_the_reference():
    s = plant_init(ROBOT, COMP, np.array(COMP.initial_q))
    nan6 = np.full(6, np.nan)
    cases = [
        (dict(command=JointCommand(t=0.0, q=nan6, v=np.zeros(6)), wrench=None),
         r'command.q = \[nan'),
        (dict(command=JointCommand(t=0.0, q=np.zeros(6), v=np.array([0, 0, 0, np.inf, 0, 0])),
              wrench=None), r'command.v = \[0.0, 0.0, 0.0, inf'),
        (dict(command=JointCommand(t=0.0, q=np.zeros(5), v=np.zeros(6)), wrench=None),
         r'command.q = \[0.0, 0.0, 0.0, 0.0, 0.0\] must be 6 finite values'),
        (dict(command=None, wrench=ProcessWrench(t=0.0, F_T_T=nan6)), r'wrench.F_T_T = \[nan'),
    ]
    s_pin = plant_init(ROBOT, PIN, np.array(PIN.initial_q))
    for kwargs, text in cases:
        for pp, state in ((COMP, s), (PIN, s_pin)):
            with pytest.raises(ValueError, match=text):
                plant_step(ROBOT, pp, state, dt=0.004, **kwargs)
    with pytest.raises(ValueError, match='dt = 0.0035 must be a positive whole multiple'):
        plant_step(ROBOT, COMP, s, command=None, wrench=None, dt=0.0035)


def test_a_clamped_setpoint_is_reported_and_held_inside_the_limits():
    s = plant_init(ROBOT, COMP, np.array(COMP.initial_q))
    q = np.array(COMP.initial_q)
    q[0] = 4.0
    v = np.full(6, 0.5)
    o, s1 = plant_step(ROBOT, COMP, s, command=JointCommand(t=0.0, q=q, v=v), wrench=None,
                       dt=0.004)
    assert o.clamped and s1.interp.q_b[0] == ROBOT.q_max[0] and s1.interp.v_b[0] == 0.0
    assert s1.interp.v_b[1] == 0.5 and s1.last_cmd_t == 0.0
    o, _ = plant_step(ROBOT, COMP, s1, command=JointCommand(t=0.0, q=q, v=v), wrench=None,
                      dt=0.004)
    assert not o.clamped     # not newer than the last one taken: ignored


def test_simplified_model_runs_compiled_and_agrees_with_its_pinocchio_engine_run():
    comp = _sequence(dataclasses.replace(COMP, model='simplified'), 50)
    ref = _sequence(dataclasses.replace(PIN, model='simplified'), 50)
    full = _sequence(COMP, 50)
    d = max(np.abs(a.p_WT - b.p_WT).max() for a, b in zip(comp, ref))
    d_full = max(np.abs(a.p_WT - b.p_WT).max() for a, b in zip(comp, full))
    print(f'\nsimplified model over 0.2 s: compiled vs Pinocchio engine TCP {d:.1e} m '
          f'(vs the full model {d_full:.1e} m)')
    assert d < 1e-14 < d_full


def test_step_objects_equal_their_init_built_copies_field_by_field():
    s = plant_init(ROBOT, COMP, np.array(COMP.initial_q))
    w = ProcessWrench(t=0.0, F_T_T=np.array([0.0, 0.0, -7000.0, 0.0, 0.0, 0.0]), k_d=5e6,
                      c_d=0.0, n_W=N_W)
    cmd = JointCommand(t=0.0, q=np.array(COMP.initial_q), v=np.zeros(6))
    o, s2 = plant_step(ROBOT, COMP, s, command=cmd, wrench=w, dt=0.004)
    assert isinstance(o, PlantOutputs) and isinstance(s2, PlantState)
    for obj in (o, s2, s2.ft, s2.servo, s2.contact, s2.interp):
        ref = dataclasses.replace(obj)    # through the generated __init__
        names = [f.name for f in dataclasses.fields(obj)]
        assert sorted(vars(obj)) == sorted(vars(ref)) == sorted(names)
        for name in names:
            if name == 'W':     # derived by InterpolatorState.__post_init__: the same bits
                assert np.array_equal(obj.W, ref.W)
            else:
                assert getattr(obj, name) is getattr(ref, name), name
