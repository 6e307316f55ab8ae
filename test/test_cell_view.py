"""The matplotlib cell view: its own URDF reader poses the links as the MDH kinematics does,
the picture shows the robot, and the run report gains the cell panel (robot at mid-weld)."""

from __future__ import annotations

import math

import matplotlib
import numpy as np
import pytest

from fsw_robot_sim import kinematics as kin
from fsw_robot_sim.description import load_robot_params, WELD_POSTURE_Q
from fsw_robot_sim.urdf import urdf_path, urdf_xml
from launch_scripts.app import cell_view as cv
from launch_scripts.app import report
from launch_scripts.bags.catalogue import TOPICS
from launch_scripts.bags.writer import BagWriter
from launch_scripts.common import cdr

matplotlib.use('Agg')


def test_link_poses_of_the_urdf_reader_equal_the_mdh_forward_kinematics():
    robot = load_robot_params()
    model = cv.parse_urdf(urdf_path().read_text())
    assert model.root == 'base_link' and model.joint_names == ('a1', 'a2', 'a3', 'a4', 'a5', 'a6')
    km = kin.kinematic_model(robot)
    for q in np.random.default_rng(2).uniform(robot.q_min, robot.q_max, (300, 6)):
        poses = cv.link_poses(model, q)
        assert np.max(np.abs(poses['tool'] - kin.fk(km, q))) < 1e-9
        F = kin.fk_frames(km, q)
        for j in range(6):
            assert np.max(np.abs(poses[f'link{j + 1}'] - F[j])) < 1e-9


def test_every_visual_of_the_urdf_is_read_with_its_colour():
    text = urdf_path().read_text()
    model = cv.parse_urdf(text)
    assert sum(len(v) for v in model.visuals.values()) == text.count('<visual>')
    colours = {v.rgba for vs in model.visuals.values() for v in vs}
    assert (1.0, 0.42, 0.0, 1.0) in colours  # the links' orange, from the named material


@pytest.mark.parametrize('text, message', [
    ('<robot', 'not valid XML'),
    ('<link name="a"/>', 'root element is <link>'),
    ('<robot><link name="a"/><link name="b"/></robot>',
     "expected one root link, found ['a', 'b']"),
    ('<robot><link name="a"/><joint name="j" type="fixed"><parent link="a"/>'
     '<child link="z"/></joint></robot>', "joint 'j' names unknown link 'z'"),
])
def test_parse_urdf_refuses_what_it_cannot_draw(text, message):
    with pytest.raises(ValueError, match=message.replace('[', r'\[').replace(']', r'\]')):
        cv.parse_urdf(text)


def _orange(png):
    """Mask of the links' orange in a PNG."""
    import matplotlib.image as mpimg
    img = mpimg.imread(png)[..., :3]
    return (img[..., 0] > 0.55) & (img[..., 1] > 0.15) & (img[..., 1] < 0.5) & (
        img[..., 2] < 0.15)


def test_rendered_picture_shows_the_orange_robot(tmp_path):
    png = cv.render_png(tmp_path / 'r.png', urdf_xml(load_robot_params()), WELD_POSTURE_Q,
                        plate=((1.5, 2.1), (-0.4, 0.4), 0.8, 0.006))
    assert _orange(png).mean() > 0.03, _orange(png).mean()


def _tiny_run(folder):
    """A 2 s run: joints moving, TCP poses, programmed poses, phases with a weld."""
    bag = folder / 'bag'
    topics = ('/joint_states', '/tcp_pose', '/tcp_pose_programmed', '/fsw/phase', '/fsw/wrench')
    w = BagWriter(bag, {t: TOPICS[t] for t in topics})
    names = ('a1', 'a2', 'a3', 'a4', 'a5', 'a6')
    for k in range(501):
        ns = 4_000_000 * k
        q = np.array(WELD_POSTURE_Q) + [0.0, 0.0, 0.0, 0.0, 0.0, 1e-3 * k]
        w.write('/joint_states', ns, cdr.joint_state(ns, '', names, q, np.zeros(6), np.zeros(6)))
        p = [1.8, -0.15 + 1e-4 * k, 0.7941]
        w.write('/tcp_pose', ns, cdr.pose_stamped(ns, 'world', p, [1.0, 0.0, 0.0, 0.0]))
        w.write('/tcp_pose_programmed', ns, cdr.pose_stamped(ns, 'world', p,
                                                             [1.0, 0.0, 0.0, 0.0]))
        w.write('/fsw/wrench', ns, cdr.wrench_stamped(ns, 'tool', [0, 0, -7000.0, 0, 0, 0]))
    w.write('/fsw/phase', 0, cdr.string('dwell'))
    w.write('/fsw/phase', 1_000_000_000, cdr.string('weld'))
    w.write('/fsw/phase', 1_800_000_000, cdr.string('retract'))
    w.close()
    return bag


def test_report_cell_view_draws_the_robot_at_mid_weld_and_the_weld_paths(tmp_path):
    bag = _tiny_run(tmp_path)
    run = report.load_run(bag)
    c = report.cell_inputs(run)
    # Weld from 1.0 s to 1.8 s: the middle is 1.4 s, sample 350.
    assert c['q'][5] == pytest.approx(WELD_POSTURE_Q[5] + 0.35, abs=1e-12)
    assert c['title'] == 'cell at mid-weld'
    assert len(c['seam_W']) == len(c['path_W']) == 200
    assert c['path_W'][0][1] == pytest.approx(-0.15 + 1e-4 * 250)
    assert c['urdf'] == urdf_xml(load_robot_params())
    summary, png, _ = report.write_report(bag, out_dir=tmp_path / 'out')
    assert math.isfinite(summary['duration'])
    # The cell panel is the right part of the page: the orange robot is there, not elsewhere.
    img = _orange(png)
    right = img[:, int(0.65 * img.shape[1]):]
    assert right.mean() > 0.01 and img[:, :int(0.6 * img.shape[1])].mean() < 1e-3


def test_report_cell_view_without_joint_states_uses_the_weld_posture(tmp_path):
    bag = tmp_path / 'bag'
    w = BagWriter(bag, {'/fsw/wrench': TOPICS['/fsw/wrench']})
    w.write('/fsw/wrench', 0, cdr.wrench_stamped(0, 'tool', [0.0] * 6))
    w.close()
    c = report.cell_inputs(report.load_run(bag))
    assert list(c['q']) == list(WELD_POSTURE_Q)
    assert 'no /joint_states' in c['title']
