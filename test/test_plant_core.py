"""Plant core: rest, static deflection vs J K^-1 J^T, disturbance rejection, chunking, sensor
(on both engines); the Pinocchio engine's fast Euler loop vs its reference, integrator accuracy,
purity, the simplified model."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from fsw_robot_sim import frames
from fsw_robot_sim.description import load_robot_params
from fsw_robot_sim.dynamics import Contact, flexible_model, FlexibleJointModel
from fsw_robot_sim.plant import (JointCommand, plant_init, plant_model, plant_outputs,
                                 plant_step, PlantParams, ProcessWrench, quat_from_rot)
from fsw_robot_sim.servo import interpolate, interpolator_new_setpoint, servo_step, ServoGains
from launch_scripts.common.paramspec import build

ROBOT = load_robot_params()
QUIET = PlantParams(ft_noise_force=0.0, ft_noise_torque=0.0, coupling='stiffness_damping',
                    engine='pinocchio')
ENGINES = ('pinocchio', 'compiled')
F7 = np.array([0.0, 0.0, -7000.0, 0.0, 0.0, 0.0])


def _run(pp, s, n, **kw):
    outs = []
    for i in range(n):
        o, s = plant_step(ROBOT, pp, s, command=kw.get('command') if i == 0 else None,
                          wrench=kw.get('wrench') if i == 0 else None, dt=pp.exchange_period)
        outs.append(o)
    return outs, s


@pytest.mark.parametrize('engine', ENGINES)
def test_plant_without_command_stays_at_rest_in_its_gravity_equilibrium(engine):
    pp = replace(QUIET, engine=engine)
    s = plant_init(ROBOT, pp, np.array(pp.initial_q))
    o0 = plant_outputs(ROBOT, pp, s)
    outs, _ = _run(pp, s, 250)
    assert np.max(np.abs(outs[-1].q - o0.q)) < 1e-10
    assert np.allclose(outs[-1].theta, pp.initial_q, atol=1e-12)
    sag = o0.p_WT_nominal - o0.p_WT
    print(f'gravity sag of the TCP [mm]: {sag * 1e3}')
    assert 0.0 < sag[2] < 5e-3


@pytest.mark.parametrize('engine', ENGINES)
def test_static_deflection_under_7_kn_matches_the_joint_compliance_within_1_percent(engine):
    pp = replace(QUIET, engine=engine)
    s = plant_init(ROBOT, pp, np.array(pp.initial_q))
    o0 = plant_outputs(ROBOT, pp, s)
    outs, _ = _run(pp, s, 750, wrench=ProcessWrench(t=0.0, F_T_T=F7))
    fm = flexible_model(ROBOT, pp.friction_vel)
    J = pin.computeFrameJacobian(fm.model, fm.data, o0.q, fm.tool_id, pin.LOCAL_WORLD_ALIGNED)
    Jl = pin.computeFrameJacobian(fm.model, fm.data, o0.q, fm.tool_id, pin.LOCAL)
    predicted = J[:3] @ (Jl.T @ F7 / fm.K)
    measured = outs[-1].p_WT - o0.p_WT
    print(f'deflection under 7 kN: measured {measured * 1e3} mm, J K^-1 J^T {predicted * 1e3} mm')
    assert measured[2] == pytest.approx(predicted[2], rel=0.01)
    assert np.linalg.norm(measured - predicted) < 0.01 * np.linalg.norm(predicted)


@pytest.mark.parametrize('engine', ENGINES)
def test_a_wrench_step_is_rejected_by_the_servo_with_a_documented_transient(engine):
    pp = replace(QUIET, engine=engine)
    s = plant_init(ROBOT, pp, np.array(pp.initial_q))
    o0 = plant_outputs(ROBOT, pp, s)
    outs, _ = _run(pp, s, 750, wrench=ProcessWrench(t=0.0, F_T_T=F7))
    z = np.array([o.p_WT[2] - o0.p_WT[2] for o in outs])
    th_err = np.array([np.max(np.abs(o.theta - o0.theta)) for o in outs])
    final = z[-1]
    settled = np.nonzero(np.abs(z - final) > 0.05 * abs(final))[0]
    t_settle = (settled[-1] + 1) * pp.exchange_period if settled.size else 0.0
    print(f'7 kN step: TCP z final {final * 1e3:.3f} mm, peak {z.max() * 1e3:.3f} mm '
          f'(overshoot {100 * (z.max() / final - 1):.0f} %), 5 % settling {t_settle:.3f} s, '
          f'motor error peak {th_err.max() * 1e3:.3f} mrad, final {th_err[-1] * 1e6:.3f} urad')
    assert z.max() < 3.0 * final and t_settle < 2.5
    assert th_err[-1] < 1e-5


@pytest.mark.parametrize('engine', ENGINES)
def test_chunked_exchange_equals_one_long_step(engine):
    pp = replace(QUIET, engine=engine)
    s = plant_init(ROBOT, pp, np.array(pp.initial_q))
    cmd = JointCommand(t=0.0, q=np.array(pp.initial_q) + 0.001, v=np.zeros(6))
    w = ProcessWrench(t=0.0, F_T_T=F7, k_d=5e6, c_d=1e4, n_W=np.array([0.0, 0.0, -1.0]))
    o1, s1 = plant_step(ROBOT, pp, s, command=cmd, wrench=w, dt=0.004)
    o2, _ = plant_step(ROBOT, pp, s1, command=None, wrench=None, dt=0.004)
    o, _ = plant_step(ROBOT, pp, s, command=cmd, wrench=w, dt=0.008)
    assert np.array_equal(o.q, o2.q) and np.array_equal(o.theta, o2.theta)


@pytest.mark.parametrize('engine', ENGINES)
@pytest.mark.parametrize('coupling, use_k, use_c', [('stiffness', 1.0, 0.0),
                                                    ('stiffness_damping', 1.0, 1.0),
                                                    ('hold', 0.0, 0.0)])
def test_axial_force_is_extrapolated_from_the_pose_the_wrench_answered(coupling, use_k, use_c,
                                                                       engine):
    pp = replace(QUIET, coupling=coupling, engine=engine)
    s = plant_init(ROBOT, pp, np.array(pp.initial_q))
    o0 = plant_outputs(ROBOT, pp, s)
    n = np.array([0.0, 0.0, -1.0])
    w = ProcessWrench(t=0.0, F_T_T=F7, k_d=5e6, c_d=1e4, n_W=n)
    o, _ = plant_step(ROBOT, pp, s, command=None, wrench=w, dt=0.004)
    expected = (7000.0 + use_k * 5e6 * n @ (o.p_WT - o0.p_WT)
                + use_c * 1e4 * n @ (o.V_WT[:3] - o0.V_WT[:3]))
    assert -o.F_T_T[2] == pytest.approx(expected, rel=1e-12)
    if use_k:
        assert -o.F_T_T[2] < 7000.0  # the tool moved up, out of the material


@pytest.mark.parametrize('engine', ENGINES)
def test_ft_sensor_is_reproducible_from_its_seed_and_measures_the_tool_weight(engine):
    pp = PlantParams(ft_compensate_weight=False, engine=engine)
    s = plant_init(ROBOT, pp, np.array(pp.initial_q))
    a, _ = _run(pp, s, 50)
    b, _ = _run(pp, s, 50)
    c, _ = _run(replace(pp, ft_seed=7), plant_init(ROBOT, replace(pp, ft_seed=7),
                                                   np.array(pp.initial_q)), 50)
    fa = np.array([o.F_S_S for o in a])
    assert np.array_equal(fa, np.array([o.F_S_S for o in b]))
    assert not np.array_equal(fa, np.array([o.F_S_S for o in c]))
    # Tool pointing down: the spindle-head weight pulls along +z of the sensor frame.
    assert fa[:, 2].mean() == pytest.approx(ROBOT.payload_mass * 9.81, rel=1e-3)
    assert 0.5 < np.std(fa[:, 0]) < 3.0


@pytest.mark.parametrize('engine', ENGINES)
def test_bad_arguments_are_refused_with_the_name_value_and_range(engine):
    pp = replace(QUIET, engine=engine)
    s = plant_init(ROBOT, pp, np.array(pp.initial_q))
    with pytest.raises(ValueError, match='dt = 0.0035 must be a positive whole multiple'):
        plant_step(ROBOT, pp, s, command=None, wrench=None, dt=0.0035)
    with pytest.raises(ValueError, match='exchange_period = 0.0045 must be a whole multiple'):
        build(PlantParams, {'exchange_period': 0.0045})
    with pytest.raises(ValueError, match='q0 = .* is outside the joint limits'):
        plant_init(ROBOT, pp, np.array([4.0, 0, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match=r'command.q = \[nan'):
        plant_step(ROBOT, pp, s, command=JointCommand(t=0.0, q=np.full(6, np.nan),
                                                      v=np.zeros(6)), wrench=None, dt=0.004)


def _reference_loop(pp, n_ex, *, scheme, sub, contact_of):
    """The plant's loop written with the public pieces: servo_step, interpolate, fm.step."""
    fm = FlexibleJointModel(ROBOT, friction_vel=pp.friction_vel)
    s = plant_init(ROBOT, pp, np.array(pp.initial_q))
    g = ServoGains(kp=np.array(pp.servo_kp), kv=np.array(pp.servo_kv),
                   ki=np.array(pp.servo_ki), tau_max=np.array(ROBOT.tau_motor_max))
    c = contact_of(plant_outputs(ROBOT, pp, s))
    x, sv, h = s.x.copy(), s.servo, pp.integration_step
    m = int(round(pp.exchange_period / h))
    out = []
    for k in range(n_ex * m):
        q_d, v_d = interpolate(s.interp, k * h)
        tau, sv = servo_step(g, sv, q_d=q_d, v_d=v_d, theta=x[12:18], theta_dot=x[18:24],
                             tau_ff=fm.gravity(q_d), dt=h)
        for _ in range(sub):
            x = fm.step(x, tau, c, h / sub, scheme)
        if (k + 1) % m == 0:
            out.append(fm.tool_pose(x[:6])[0])
    return np.array(out)


def _plant_tcp(pp, n_ex, wrench):
    s = plant_init(ROBOT, pp, np.array(pp.initial_q))
    outs, _ = _run(pp, s, n_ex, wrench=wrench)
    return np.array([o.p_WT for o in outs])


N_W = np.array([0.0, 0.0, -1.0])


def _linearised(o0):
    return Contact(F_T_T=F7, k_d=5e6, c_d=1e4, n_W=N_W, p0=o0.p_WT, v0=o0.V_WT[:3])


def test_fast_euler_loop_equals_servo_step_plus_flexible_model_euler():
    n_ex = 100
    held = _reference_loop(QUIET, n_ex, scheme='euler', sub=1,
                           contact_of=lambda o0: Contact(F_T_T=F7))
    fast = _plant_tcp(QUIET, n_ex, ProcessWrench(t=0.0, F_T_T=F7))
    lin_ref = _reference_loop(QUIET, n_ex, scheme='euler', sub=1, contact_of=_linearised)
    lin = _plant_tcp(QUIET, n_ex, ProcessWrench(t=0.0, F_T_T=F7, k_d=5e6, c_d=1e4, n_W=N_W))
    # 3 kN·m about the tool axis exceeds A6's 2 kN·m: the servo saturates (term-by-term path).
    F_sat = np.array([0.0, 0.0, -7000.0, 0.0, 0.0, 3000.0])
    sat_ref = _reference_loop(QUIET, n_ex, scheme='euler', sub=1,
                              contact_of=lambda o0: Contact(F_T_T=F_sat))
    s = plant_init(ROBOT, QUIET, np.array(QUIET.initial_q))
    outs, _ = _run(QUIET, s, n_ex, wrench=ProcessWrench(t=0.0, F_T_T=F_sat))
    sat = np.array([o.p_WT for o in outs])
    d_held, d_lin = np.abs(fast - held).max(), np.abs(lin - lin_ref).max()
    d_sat = np.abs(sat - sat_ref).max()
    print(f'fast loop vs reference loop, TCP over 0.4 s: held wrench {d_held:.2e} m, '
          f'linearised contact (first-order kinematics within an exchange) {d_lin:.2e} m, '
          f'saturated servo {d_sat:.2e} m')
    assert d_held < 1e-12 and d_sat < 1e-12
    assert min(o.tau_m[5] for o in outs) == -ROBOT.tau_motor_max[5]
    assert d_lin < 1e-7


def test_euler_default_stays_near_a_tight_reference_through_a_7_kn_contact_step():
    assert PlantParams().integrator == 'euler'
    n_ex = 250  # 1 s
    ref = _reference_loop(QUIET, n_ex, scheme='rk4', sub=10, contact_of=_linearised)
    w = ProcessWrench(t=0.0, F_T_T=F7, k_d=5e6, c_d=1e4, n_W=N_W)
    err = {}
    for scheme in ('euler', 'heun', 'rk4'):
        p = _plant_tcp(replace(QUIET, integrator=scheme), n_ex, w)
        e = np.linalg.norm(p - ref, axis=1)
        err[scheme] = (e.max(), e[-25:].max())
    s = plant_init(ROBOT, QUIET, np.array(QUIET.initial_q))
    dz = ref[-1, 2] - plant_outputs(ROBOT, QUIET, s).p_WT[2]
    print(f'TCP error vs rk4 at 0.1 ms over a 7 kN step (deflection {dz * 1e3:.3f} mm): '
          + ', '.join(f'{k} max {v[0] * 1e6:.3f} um, last 0.1 s {v[1] * 1e6:.4f} um'
                      for k, v in err.items()))
    # Transient: first order in h (~40 um at 1 kHz, 4x the 0.01 mm plunge tolerance);
    # settled: far below it.
    assert err['euler'][0] < 60e-6 and err['euler'][1] < 0.1e-6
    assert err['rk4'][0] < 0.1e-6 < err['heun'][0] < err['euler'][0]


@pytest.mark.parametrize('engine', ENGINES)
def test_plant_step_does_not_modify_the_state_it_is_given(engine):
    pp = replace(QUIET, engine=engine)
    s = plant_init(ROBOT, pp, np.array(pp.initial_q))
    w = ProcessWrench(t=0.0, F_T_T=F7, k_d=5e6, c_d=1e4, n_W=N_W)
    cmd = JointCommand(t=0.0, q=np.array(pp.initial_q) + 0.001, v=np.zeros(6))
    x0, i0 = s.x.copy(), s.servo.integral.copy()
    o1, s1 = plant_step(ROBOT, pp, s, command=cmd, wrench=w, dt=0.004)
    o2, s2 = plant_step(ROBOT, pp, s, command=cmd, wrench=w, dt=0.004)
    assert np.array_equal(s.x, x0) and np.array_equal(s.servo.integral, i0)
    assert np.array_equal(o1.p_WT, o2.p_WT) and np.array_equal(s1.x, s2.x)
    assert s1.x is not s.x


def test_quaternions_agree_with_the_frames_module():
    rng = np.random.default_rng(5)
    for _ in range(50):
        R = pin.exp3(rng.normal(0.0, 1.5, 3))
        assert np.allclose(quat_from_rot(R), frames.quat_from_rot(R), atol=1e-12)


def test_simplified_model_follows_the_full_model_under_a_7_kn_wrench():
    pp_s = replace(QUIET, model='simplified')
    w = ProcessWrench(t=0.0, F_T_T=F7, k_d=5e6, c_d=1e4, n_W=N_W)
    n_ex = 500  # 2 s
    full = _plant_tcp(QUIET, n_ex, w)
    simp = _plant_tcp(pp_s, n_ex, w)
    d = np.linalg.norm(simp - full, axis=1)
    s = plant_init(ROBOT, QUIET, np.array(QUIET.initial_q))
    defl = np.linalg.norm(full[-1] - plant_outputs(ROBOT, QUIET, s).p_WT)
    print(f'simplified vs full model over 2 s under 7 kN: TCP max {d.max() * 1e6:.2f} um, '
          f'final {d[-1] * 1e6:.3f} um (deflection {defl * 1e3:.3f} mm)')
    assert d.max() < 20e-6 and d[-1] < 1e-6


def test_model_option_is_validated_and_a_missing_file_is_named():
    with pytest.raises(ValueError, match=r"'model' = 'rigid' is not an allowed choice"):
        build(PlantParams, {'model': 'rigid'})
    with pytest.raises(ValueError, match=r"simplified_model = '/nonexistent.json' is not a "
                                         'file'):
        plant_init(ROBOT, replace(QUIET, model='simplified',
                                  simplified_model='/nonexistent.json'),
                   np.array(QUIET.initial_q))


def test_euler_plunge_error_stays_below_its_tolerance_for_a_force_that_builds_over_2_s():
    # The process answers every exchange (re-linearised about the pose it was given), with the
    # axial force rising to 7 kN over 2 s as in a (fast) plunge; rk4 (0.04 um from the tight
    # reference above) stands for the exact solution. Plunge error = TCP error along n_W.
    def tcp(pp):
        s = plant_init(ROBOT, pp, np.array(pp.initial_q))
        out = []
        for i in range(625):
            t = i * pp.exchange_period
            w = ProcessWrench(t=t, F_T_T=F7 * min(1.0, t / 2.0), k_d=5e6, c_d=1e4, n_W=N_W)
            o, s = plant_step(ROBOT, pp, s, command=None, wrench=w, dt=pp.exchange_period)
            out.append(o.p_WT)
        return np.array(out)

    d = tcp(QUIET) - tcp(replace(QUIET, integrator='rk4'))
    plunge, total = np.abs(d @ N_W).max(), np.linalg.norm(d, axis=1).max()
    print(f'2 s force ramp to 7 kN: euler vs rk4 plunge-direction error max {plunge * 1e6:.2f} '
          f'um, TCP {total * 1e6:.2f} um (plunge-depth tolerance 10 um)')
    assert plunge < 10e-6


def test_fast_euler_loop_follows_a_ptp_motion_like_the_reference_loop():
    pm = plant_model(ROBOT, QUIET)
    fm = FlexibleJointModel(ROBOT, friction_vel=QUIET.friction_vel)
    q0 = np.array(QUIET.initial_q)
    T, dq = 1.2, np.array([0.2, -0.1, 0.0, 0.0, 0.0, 0.0])

    def command(t):
        tc = min(t + 0.012, T)
        u = tc / T
        return JointCommand(t=t, q=q0 + dq * (u - np.sin(2 * np.pi * u) / (2 * np.pi)),
                            v=dq / T * (1 - np.cos(2 * np.pi * u)))

    s = plant_init(ROBOT, QUIET, q0)
    x, sv, interp, h = s.x.copy(), s.servo, s.interp, QUIET.integration_step
    ff_err = 0.0
    fast, ref = [], []
    for i in range(150):
        cmd = command(i * 0.004) if i % 3 == 0 else None
        o, s = plant_step(ROBOT, QUIET, s, command=cmd, wrench=None, dt=0.004)
        fast.append(o.theta)
        if cmd is not None:
            interp = interpolator_new_setpoint(interp, i * 0.004, cmd.q, cmd.v, 0.012)
        for j in range(4):
            t = (4 * i + j) * h
            q_d, v_d = interpolate(interp, t)
            ff = pm.feedforward_at(interp, t)
            ff_err = max(ff_err, float(np.max(np.abs(ff - fm.gravity(q_d)))))
            tau, sv = servo_step(pm.gains, sv, q_d=q_d, v_d=v_d, theta=x[12:18],
                                 theta_dot=x[18:24], tau_ff=ff, dt=h)
            x = fm.step(x, tau, None, h, 'euler')
        ref.append(x[12:18].copy())
    d = np.abs(np.array(fast) - np.array(ref)).max()
    print(f'PTP 0.6 s: fast loop vs reference loop motor angles {d:.2e} rad; segment-end '
          f'gravity feedforward vs G(q_d) at every sample: max {ff_err:.3f} N*m')
    assert d < 1e-12
    assert ff_err < 1.0
