"""The generated URDF: urdfdom accepts it, Pinocchio's URDF parser rebuilds the description's
kinematics and rigid dynamics from it, the shipped file is current, and `fsw-cell urdf`."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from fsw_process_model.params import ProcessParams
from fsw_robot_sim import frames
from fsw_robot_sim.description import (build_pinocchio_model, JOINT_NAMES, load_robot_params,
                                       mdh_transform, RobotParams, WELD_POSTURE_Q)
from fsw_robot_sim.urdf import LINK_NAMES, ToolShape, urdf_path, urdf_xml
from launch_scripts.app import cli

REPO = Path(__file__).resolve().parents[1]
N_FK = 10_000
N_DYN = 2_000


@pytest.fixture(scope='module')
def robot():
    return load_robot_params()


def _tilted(robot: RobotParams) -> RobotParams:
    """A description with every rotation and offset path of the generator exercised: base
    rotated and moved, sensor and tool turned, a payload inertia with products of inertia."""
    return dataclasses.replace(
        robot, base_xyz=(0.3, -0.2, 0.1), base_abc=(0.4, -0.1, 0.05),
        sensor_xyz=(0.01, -0.02, 0.07), sensor_abc=(0.5, 0.0, 0.0),
        tool_xyz=(0.03, 0.0, 0.42), tool_abc=(0.0, 0.2, -0.1),
        payload_com=(0.02, -0.01, 0.24), payload_inertia=(13.0, 12.0, 10.1, 0.4, -0.3, 0.2),
        link_com=tuple(c + 0.01 for c in robot.link_com))


def _mdh_link_poses(robot: RobotParams, Q: np.ndarray) -> np.ndarray:
    """``X_B<frame>`` (N, 9, 4, 4) of link1..link6, flange, ft_sensor, tool by the MDH product
    (independent of the generator: straight from the description's chain)."""
    X_B0 = np.eye(4)
    X_B0[2, 3] = robot.shoulder_height
    X_6F = np.eye(4)
    X_6F[2, 3] = robot.flange_offset
    X_FS = frames.transform_from_xyz_abc(np.array(robot.sensor_xyz), np.array(robot.sensor_abc))
    X_ST = frames.transform_from_xyz_abc(np.array(robot.tool_xyz), np.array(robot.tool_abc))
    out = np.empty((Q.shape[0], 9, 4, 4))
    for n, q in enumerate(Q):
        X = X_B0
        for j in range(6):
            X = X @ mdh_transform(robot.mdh_alpha[j], robot.mdh_d[j],
                                  q[j] + robot.mdh_theta_offset[j], robot.mdh_r[j])
            out[n, j] = X
        out[n, 6] = X @ X_6F
        out[n, 7] = out[n, 6] @ X_FS
        out[n, 8] = out[n, 7] @ X_ST
    return out


def _urdf_model(robot: RobotParams) -> pin.Model:
    model = pin.buildModelFromXML(urdf_xml(robot))
    # The URDF's root is base_link; gravity is the world's, seen in base_link.
    R_WB = frames.rot_from_abc(*robot.base_abc)
    model.gravity = pin.Motion(R_WB.T @ np.array(robot.gravity), np.zeros(3))
    return model


def test_check_urdf_of_urdfdom_accepts_the_shipped_urdf():
    prefix = Path(pin.__file__).resolve().parents[4]  # .../cmeel.prefix
    exe = prefix / 'bin' / 'check_urdf'
    assert exe.is_file(), f'check_urdf not found at {exe}'
    env = dict(os.environ, LD_LIBRARY_PATH=os.pathsep.join(
        [str(prefix / 'lib')] + [p for p in os.environ.get('LD_LIBRARY_PATH', '').split(':')
                                 if p]))
    out = subprocess.run([str(exe), str(urdf_path())], capture_output=True, text=True, env=env,
                         timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'Successfully Parsed XML' in out.stdout
    assert 'root Link: base_link' in out.stdout
    for link in LINK_NAMES[1:]:
        assert f'child(1):  {link}' in out.stdout


def test_check_urdf_refuses_a_broken_urdf(tmp_path):
    # The check above can fail: a joint whose child link does not exist is refused.
    prefix = Path(pin.__file__).resolve().parents[4]
    bad = tmp_path / 'bad.urdf'
    bad.write_text(urdf_xml(load_robot_params()).replace('<child link="tool"/>',
                                                         '<child link="no_such_link"/>'))
    env = dict(os.environ, LD_LIBRARY_PATH=str(prefix / 'lib'))
    out = subprocess.run([str(prefix / 'bin' / 'check_urdf'), str(bad)], capture_output=True,
                         text=True, env=env, timeout=60)
    assert out.returncode != 0


def test_shipped_urdf_is_the_generated_one(robot):
    shipped = (REPO / 'config' / 'urdf' / 'kr500_2mt_fsw.urdf').read_text()
    assert shipped == urdf_xml(robot), ('config/urdf/kr500_2mt_fsw.urdf is stale: run '
                                        '`make urdf`')


@pytest.mark.parametrize('tilted', [False, True], ids=['default', 'tilted'])
def test_urdf_forward_kinematics_equals_the_mdh_product(robot, tilted):
    robot = _tilted(robot) if tilted else robot
    model = _urdf_model(robot)
    data = model.createData()
    assert [model.names[i] for i in range(1, model.njoints)] == list(JOINT_NAMES)
    fids = [model.getFrameId(name) for name in LINK_NAMES[1:]]
    n = N_FK if not tilted else N_FK // 10
    Q = np.random.default_rng(7).uniform(robot.q_min, robot.q_max, (n, 6))
    ref = _mdh_link_poses(robot, Q)
    worst_p = worst_r = 0.0
    for q, X_ref in zip(Q, ref):
        pin.framesForwardKinematics(model, data, q)
        for k, fid in enumerate(fids):
            X = data.oMf[fid]
            worst_p = max(worst_p, float(np.max(np.abs(X.translation - X_ref[k, :3, 3]))))
            # Angle of the relative rotation (log map: accurate near 0, unlike an arccos).
            worst_r = max(worst_r, float(np.linalg.norm(
                pin.log3(X.rotation.T @ X_ref[k, :3, :3]))))
    assert worst_p < 1e-9 and worst_r < 1e-9, (worst_p, worst_r)


@pytest.mark.parametrize('tilted', [False, True], ids=['default', 'tilted'])
def test_urdf_mass_matrix_and_gravity_equal_the_plant_rigid_model(robot, tilted):
    robot = _tilted(robot) if tilted else robot
    model = _urdf_model(robot)
    data = model.createData()
    ref, _ = build_pinocchio_model(robot)
    rdata = ref.createData()
    Q = np.random.default_rng(11).uniform(robot.q_min, robot.q_max, (N_DYN, 6))
    worst_M = worst_g = 0.0
    for q in Q:
        M = pin.crba(model, data, q)
        Mr = pin.crba(ref, rdata, q)
        M, Mr = np.triu(M) + np.triu(M, 1).T, np.triu(Mr) + np.triu(Mr, 1).T
        worst_M = max(worst_M, float(np.max(np.abs(M - Mr)) / np.max(np.abs(Mr))))
        g = pin.computeGeneralizedGravity(model, data, q)
        gr = pin.computeGeneralizedGravity(ref, rdata, q)
        worst_g = max(worst_g, float(np.max(np.abs(g - gr)) / np.max(np.abs(gr))))
    assert worst_M < 1e-9 and worst_g < 1e-9, (worst_M, worst_g)
    # Same total mass on the moving links (sensor and payload included).
    moving = sum(robot.link_mass) + robot.sensor_mass + robot.payload_mass
    assert abs(sum(model.inertias[i].mass for i in range(1, 7)) - moving) < 1e-9


def test_urdf_joint_limits_are_the_description_s(robot):
    model = _urdf_model(robot)
    np.testing.assert_allclose(model.lowerPositionLimit, robot.q_min, rtol=1e-14)
    np.testing.assert_allclose(model.upperPositionLimit, robot.q_max, rtol=1e-14)
    np.testing.assert_allclose(model.velocityLimit, robot.v_max, rtol=1e-14)
    np.testing.assert_allclose(model.effortLimit, robot.tau_motor_max, rtol=1e-14)


def test_weld_posture_puts_the_urdf_tool_on_the_plate(robot):
    # The description's weld posture: TCP at (1.80, 0.00, 0.80) m, tool z pointing down.
    model = _urdf_model(robot)
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.array(WELD_POSTURE_Q))
    X = data.oMf[model.getFrameId('tool')]
    np.testing.assert_allclose(X.translation, [1.80, 0.0, 0.80], atol=1e-6)
    np.testing.assert_allclose(X.rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-6)


def test_drawn_tool_matches_the_process_tool():
    # One source per fact: the drawing's defaults are the process model's tool dimensions.
    proc = ProcessParams()
    tool = ToolShape()
    assert (tool.shoulder_diameter, tool.pin_diameter, tool.pin_length) == (
        proc.shoulder_diameter, proc.pin_diameter, proc.pin_length)


def test_cli_prints_the_urdf_and_applies_overrides(robot, capsys, tmp_path):
    assert cli.main(['urdf']) == 0
    assert capsys.readouterr().out == urdf_xml(robot)
    out = tmp_path / 'sub' / 'r.urdf'
    assert cli.main(['urdf', '-p', 'robot_plant.flange_offset:=0.31', '-o', str(out)]) == 0
    text = out.read_text()
    assert text == urdf_xml(dataclasses.replace(robot, flange_offset=0.31))
    assert '<origin xyz="0 0 0.31" rpy="0 0 0"/>' in text


@pytest.mark.parametrize('override, expected', [
    ('robot_plant.flange_offset:=7', "'flange_offset' = 7 is out of range; allowed: float [0, 1]"),
    ('robot_plant.kp:=3', 'the URDF takes robot_plant.<name> with <name> a robot description'),
    ('fsw_process.pin_length:=0.01', 'the URDF takes robot_plant.<name>'),
    ('flange_offset=0.3', "is not of the form 'node.param:=value'"),
])
def test_cli_refuses_bad_overrides_in_one_line(capsys, override, expected):
    assert cli.main(['urdf', '-p', override]) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count('\n') == 1, err


def test_installed_urdf_is_the_shipped_one():
    installed = Path(sys.prefix) / 'share' / 'fsw_cell' / 'urdf' / 'kr500_2mt_fsw.urdf'
    shipped = (REPO / 'config' / 'urdf' / 'kr500_2mt_fsw.urdf').read_text()
    assert installed.read_text() == shipped, f'{installed} is stale: run `make install`'
