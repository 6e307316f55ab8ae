"""Joint servo: fine interpolation, torque limits with anti-windup, PTP tracking on the plant."""

from __future__ import annotations

import numpy as np
import pytest

from fsw_robot_sim.description import load_robot_params
from fsw_robot_sim.plant import JointCommand, plant_init, plant_step, PlantParams
from fsw_robot_sim.servo import (interpolate, interpolator_hold, interpolator_new_setpoint,
                                 servo_init, servo_step, ServoGains)


def test_fine_interpolation_hits_setpoints_and_is_continuous_across_segments():
    s = interpolator_hold(0.0, np.zeros(6))
    s = interpolator_new_setpoint(s, 0.0, np.full(6, 0.1), np.full(6, 1.0), 0.012)
    q, v = interpolate(s, 0.012)
    assert np.allclose(q, 0.1) and np.allclose(v, 1.0)
    s2 = interpolator_new_setpoint(s, 0.012, np.full(6, 0.2), np.full(6, 0.5), 0.012)
    qa, va = interpolate(s2, 0.012)
    assert np.allclose(qa, q) and np.allclose(va, v)
    eps = 1e-7
    qm, _ = interpolate(s, 0.012 - eps)
    qp, _ = interpolate(s2, 0.012 + eps)
    assert np.allclose((qp - qm) / (2 * eps), v, rtol=1e-3)
    q_end, v_end = interpolate(s2, 0.1)
    assert np.allclose(q_end, 0.2) and np.allclose(v_end, 0.0)
    with pytest.raises(ValueError, match='ipo_period = 0.0 must be > 0'):
        interpolator_new_setpoint(s, 0.0, np.zeros(6), np.zeros(6), 0.0)


def test_torque_is_clipped_and_the_integrator_frozen_on_saturated_joints():
    g = ServoGains(kp=np.full(6, 20.0), kv=np.full(6, 1e5), ki=np.full(6, 1e6),
                   tau_max=np.full(6, 1000.0))
    st = servo_init()
    q_d = np.zeros(6)
    q_d[0] = 1.0
    tau, st2 = servo_step(g, st, q_d=q_d, v_d=np.zeros(6), theta=np.zeros(6),
                          theta_dot=np.zeros(6), tau_ff=np.zeros(6), dt=1e-3)
    assert tau[0] == 1000.0 and st2.integral[0] == 0.0
    assert np.all(tau[1:] == 0.0)


def test_ptp_motion_is_tracked_with_a_documented_error():
    robot, pp = load_robot_params(), PlantParams(ft_noise_force=0.0, ft_noise_torque=0.0)
    q0 = np.array(pp.initial_q)
    s = plant_init(robot, pp, q0)
    # PTP of 0.2 rad on A1 and -0.1 rad on A2, sin^2 velocity profile over 1.2 s, IPO 12 ms.
    T, dq = 1.2, np.array([0.2, -0.1, 0.0, 0.0, 0.0, 0.0])
    err, t = [], 0.0
    for k in range(400):
        cmd = None
        if k % 3 == 0:
            tc = min(t + 0.012, T)
            u = tc / T
            q = q0 + dq * (u - np.sin(2 * np.pi * u) / (2 * np.pi))
            v = dq / T * (1 - np.cos(2 * np.pi * u))
            cmd = JointCommand(t=t, q=q, v=v)
        o, s = plant_step(robot, pp, s, command=cmd, wrench=None, dt=0.004)
        t = o.t
        u = min(t / T, 1.0)
        err.append(o.theta - (q0 + dq * (u - np.sin(2 * np.pi * u) / (2 * np.pi))))
    err = np.abs(np.array(err))
    print(f'PTP tracking: max motor following error {err.max() * 1e3:.3f} mrad (A1 '
          f'{err[:, 0].max() * 1e3:.3f}, A2 {err[:, 1].max() * 1e3:.3f}); final '
          f'{err[-1].max() * 1e6:.2f} urad')
    assert err.max() < 0.015
    assert err[-1].max() < 1e-4


def test_a_segment_without_six_joint_values_is_refused_with_the_lengths():
    from fsw_robot_sim.servo import InterpolatorState
    six, three = np.zeros(6), np.zeros(3)
    with pytest.raises(ValueError, match=r'6 joint values, got q_a 6, v_a 6, q_b 3, v_b 6'):
        InterpolatorState(t_a=0.0, t_b=0.004, q_a=six, v_a=six, q_b=three, v_b=six)
