"""A whole short_weld in direct mode with the compiled and the Pinocchio plant engines: axial
force and TCP position differences against the rounding floor, measured over the same run as
the Pinocchio engine against itself with the initial joint angle of A2 one ulp away."""

from __future__ import annotations

import numpy as np
import pytest

from launch_scripts.app.run import resolve, run_scenario
from launch_scripts.bags.reader import read_decoded

pytestmark = pytest.mark.slow

TOPICS = ['/fsw/wrench', '/tcp_pose']


def _run(tmp_path, name, overrides):
    r = run_scenario('short_weld', mode='direct', overrides=overrides, out=tmp_path / name,
                     report=False, progress=False, topics=TOPICS)
    d = read_decoded(r.bag, TOPICS)
    force = np.array([-m.wrench.force.z for _, m in d['/fsw/wrench']])
    p = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z]
                  for _, m in d['/tcp_pose']])
    return force, p


def test_compiled_short_weld_agrees_with_pinocchio_at_the_rounding_floor(tmp_path):
    q0 = [float(x) for x in resolve('short_weld').params['robot_plant']['initial_q']]
    q0[1] = float(np.nextafter(q0[1], np.inf))
    f_ref, p_ref = _run(tmp_path, 'pinocchio', ['robot_plant.engine:=pinocchio'])
    f_ulp, p_ulp = _run(tmp_path, 'ulp', ['robot_plant.engine:=pinocchio',
                                          f'robot_plant.initial_q:={q0!r}'])
    f_c, p_c = _run(tmp_path, 'compiled', ['robot_plant.engine:=compiled'])
    assert f_ref.size == f_c.size > 4000 and f_ref.max() > 5000.0
    floor_f, floor_p = np.abs(f_ulp - f_ref).max(), np.abs(p_ulp - p_ref).max()
    d_f, d_p = np.abs(f_c - f_ref).max(), np.abs(p_c - p_ref).max()
    print(f'\nshort_weld direct, compiled vs Pinocchio: axial force max {d_f:.2e} N, TCP max '
          f'{d_p:.2e} m; floor (Pinocchio, A2 start one ulp away): {floor_f:.2e} N, '
          f'{floor_p:.2e} m; peak force {f_ref.max():.0f} N')
    assert 0.0 < floor_f and 0.0 < floor_p
    assert d_f <= 10.0 * floor_f and d_p <= 10.0 * floor_p
