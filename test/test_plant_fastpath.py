"""Plant fast paths (output FK + quaternion, sensor without orientation, state objects): the
same bits / objects as the plain paths."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from fsw_robot_sim.description import load_robot_params
from fsw_robot_sim.dynamics import FlexibleJointModel
from fsw_robot_sim.ft_sensor import ft_init, ft_step, FtSensorModel
from fsw_robot_sim.plant import plant_init, plant_step, PlantOutputs, PlantParams
from fsw_robot_sim.plant import PlantState, ProcessWrench, quat_from_rot


@pytest.fixture(scope='module')
def fm():
    return FlexibleJointModel(load_robot_params())


def test_tool_pose_quat_equals_tool_pose_then_quat_from_rot_bit_for_bit(fm):
    rng = np.random.default_rng(7)
    for _ in range(2000):
        q = rng.uniform(-3.0, 3.0, 6)
        p_ref, R_ref = fm.tool_pose(q)
        p, quat = fm.tool_pose_quat(q)
        assert p.tobytes() == p_ref.tobytes()
        assert quat.tobytes() == quat_from_rot(R_ref).tobytes()
        assert quat[3] >= 0.0


def test_tool_motion_quat_equals_tool_motion_then_quat_from_rot_bit_for_bit(fm):
    rng = np.random.default_rng(8)
    for _ in range(2000):
        q, v = rng.uniform(-3.0, 3.0, 6), rng.uniform(-1.0, 1.0, 6)
        p_ref, R_ref, V_ref = fm.tool_motion(q, v)
        p, quat, V = fm.tool_motion_quat(q, v)
        R = fm.tool_rotation()
        assert p.tobytes() == p_ref.tobytes() and R.tobytes() == R_ref.tobytes()
        assert V.tobytes() == V_ref.tobytes()
        assert quat.tobytes() == quat_from_rot(R_ref).tobytes()


def test_quaternions_of_a_joint_1_sweep_have_w_non_negative_also_where_eigen_gives_w_below_0(fm):
    flipped = 0
    for a in np.linspace(-np.pi, np.pi, 101):
        q = np.array([a, -1.2, 1.4, 0.3, 0.8, -2.9])
        _, quat = fm.tool_pose_quat(q)
        raw = pin.SE3ToXYZQUAT(fm.data.oMf[fm.tool_id])[3:]
        flipped += raw[3] < 0.0
        assert quat[3] >= 0.0 and abs(np.linalg.norm(quat) - 1.0) < 1e-12
        assert np.array_equal(np.abs(quat), np.abs(raw))
    assert flipped > 0


def _sensor(compensate_weight, payload_mass=380.0):
    return FtSensorModel(R_ST=np.eye(3), p_ST=np.array([0.0, 0.0, 0.3]),
                         payload_mass=payload_mass, c_S=np.array([0.0, 0.0, 0.2]),
                         compensate_weight=compensate_weight, bias=np.zeros(6),
                         noise_std=np.zeros(6), cutoff_hz=0.0)


def test_sensor_without_orientation_is_refused_only_when_the_payload_weight_enters():
    F = np.array([1.0, 2.0, -7000.0, 3.0, 4.0, 5.0])
    g = np.array([0.0, 0.0, -9.81])
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    for m in (_sensor(True), _sensor(False, payload_mass=0.0)):
        assert not m.weighs_payload
        y_none, _ = ft_step(m, ft_init(0), F_T_T=F, R_WS=None, gravity_W=g, dt=0.004)
        y_R, _ = ft_step(m, ft_init(0), F_T_T=F, R_WS=R, gravity_W=g, dt=0.004)
        assert np.array_equal(y_none, y_R)
    m = _sensor(False)
    assert m.weighs_payload
    with pytest.raises(ValueError, match=r'R_WS = None, but the payload weight \(380.0 kg'):
        ft_step(m, ft_init(0), F_T_T=F, R_WS=None, gravity_W=g, dt=0.004)
    y, _ = ft_step(m, ft_init(0), F_T_T=F, R_WS=R, gravity_W=g, dt=0.004)
    assert y[2] == pytest.approx(-7000.0 - 380.0 * 9.81)


def test_plant_step_objects_equal_their_init_built_copies_field_by_field():
    robot, pp = load_robot_params(), PlantParams(engine='pinocchio')
    for cls in (PlantOutputs, PlantState):
        # The fast constructor skips __init__: it is only valid without a __post_init__.
        assert not hasattr(cls, '__post_init__')
    s = plant_init(robot, pp, np.array(pp.initial_q))
    w = ProcessWrench(t=0.0, F_T_T=np.array([0.0, 0.0, -7000.0, 0.0, 0.0, 0.0]), k_d=5e6,
                      c_d=0.0, n_W=np.array([0.0, 0.0, -1.0]))
    o, s2 = plant_step(robot, pp, s, command=None, wrench=w, dt=pp.exchange_period)
    for obj in (o, s2):
        ref = dataclasses.replace(obj)    # through the generated __init__
        names = [f.name for f in dataclasses.fields(obj)]
        assert sorted(vars(obj)) == sorted(vars(ref)) == sorted(names)
        for name in names:
            a, b = getattr(obj, name), getattr(ref, name)
            assert a is b, name
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, names[0], None)
    assert o.t == pp.exchange_period and s2.k == 4 and s2.contact is not None
