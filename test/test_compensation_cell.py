"""Deflection compensation in the cell: the fifth node in the graph, direct == lockstep, the
lateral deviation cut, and robustness to a robot stiffer or softer than assumed."""

from __future__ import annotations

import pytest

from launch_scripts.app.compensation import compensate_program
from launch_scripts.app.run import resolve, run_scenario
from launch_scripts.bags.reader import read_raw
from launch_scripts.graph.scenario import config_dir


def _messages(bag):
    out = {}
    for topic, _, ts, raw in read_raw(bag):
        out.setdefault(topic, []).append((ts, raw))
    return out


@pytest.mark.slow
def test_compensated_programs_are_current(tmp_path):
    for weld in ('short_weld', 'linear_weld', 'circular_weld'):
        run = compensate_program(f'{weld}.yaml', scenario=weld, out=tmp_path / f'{weld}.yaml')
        committed = config_dir() / 'programs' / f'{weld}_compensated.yaml'
        assert run.out.read_text() == committed.read_text(), \
            f'{committed.name} is stale: fsw-cell compensate {weld}.yaml -o {committed}'


@pytest.mark.slow
def test_the_fifth_node_gives_bit_identical_direct_and_lockstep_runs(tmp_path):
    a = run_scenario('short_weld_compensated', mode='direct', duration=8.0, out=tmp_path / 'd',
                     report=False, progress=False)
    b = run_scenario('short_weld_compensated', mode='lockstep', duration=8.0,
                     out=tmp_path / 'l', report=False, progress=False)
    c = run_scenario('short_weld_compensated', mode='lockstep', duration=8.0,
                     out=tmp_path / 'l2', report=False, progress=False)
    da, db = _messages(a.bag), _messages(b.bag)
    assert '/deflection/correction' in da and len(da['/deflection/correction']) == 2001
    assert set(da) == set(db) and all(da[t] == db[t] for t in da)
    assert (b.bag / 'bag.mcap').read_bytes() == (c.bag / 'bag.mcap').read_bytes()


def _lateral_rms(name, overrides, out):
    # 13 s: the plunge, the dwell and 5 s of the weld (at 500 mm/min, 42 mm of it).
    r = run_scenario(name, mode='direct', duration=13.0, overrides=overrides, out=out,
                     report=True, plot=False, progress=False)
    assert r.summary['status'] == 'ok', r.summary['reasons']
    return r.summary['lateral_deviation_rms'], r.summary['force_error_rms_filtered']


@pytest.mark.slow
@pytest.mark.parametrize('scale', [1.0, 0.7, 1.3])
def test_compensation_cuts_the_lateral_deviation_with_the_robot_stiffness_off(tmp_path, scale):
    nominal = resolve('short_weld').build('robot_plant')[0].joint_stiffness
    extra = []
    if scale != 1.0:
        extra = [f'robot_plant.joint_stiffness:={[k * scale for k in nominal]}']
        for node in ('deflection_compensator', 'trajectory_generator'):
            extra.append(f'{node}.robot.joint_stiffness:={list(nominal)}')
    none, f_none = _lateral_rms('short_weld', extra[:1], tmp_path / 'none')
    both, f_both = _lateral_rms('short_weld_compensated', extra, tmp_path / 'both')
    online, _ = _lateral_rms('short_weld_compensated',
                             ['trajectory_generator.program:=short_weld.yaml'] + extra,
                             tmp_path / 'online')
    print(f'\nstiffness x{scale}: lateral RMS none {none * 1e3:.3f} mm, online '
          f'{online * 1e3:.3f} mm ({100 * (1 - online / none):.1f} %), both '
          f'{both * 1e3:.3f} mm ({100 * (1 - both / none):.1f} %); force error RMS '
          f'{f_none:.1f} -> {f_both:.1f} N')
    assert online <= 0.3 * none and both <= 0.3 * none
    if scale == 1.0:
        # On the robot it was planned for (the catalogue joints and what identification
        # found), the offline program alone takes out 90 % and more; the online node adds its
        # weld-start transient (0.3 mm, decaying over ~1 s), a large share of a 5 s weld.
        offline, _ = _lateral_rms('short_weld_compensated', ['deflection_compensator.gain:=0.0'],
                                  tmp_path / 'offline')
        print(f'offline {offline * 1e3:.3f} mm ({100 * (1 - offline / none):.1f} %)')
        assert offline <= 0.1 * none and both <= 0.2 * none
    assert f_both <= 70.0  # 1 % of the 7 kN reference, filtered
