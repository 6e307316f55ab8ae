"""Your node in the cell: ``fsw-cell run --replace``.

Lockstep builds the replacement in-process from MODULE:FACTORY and stays deterministic; live
leaves the node out and waits for one in another process (the example PI controller, started
as a user would from a second shell), and fails naming the topics when none comes.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys

from live_helpers import on_time
import numpy as np
import pytest

from launch_scripts.app.run import parse_replace, resolve

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / 'examples' / 'pi_force_controller'


def _cli(*args, timeout=300, env=None, **kw):
    return subprocess.run([sys.executable, '-m', 'launch_scripts.app.cli', *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          env=dict(os.environ, **(env or {})), **kw)


def _summary(out):
    return json.loads((out / 'summary.json').read_text())


def _mcap_bytes(bag):
    return (bag / 'bag.mcap').read_bytes()


@pytest.mark.slow
def test_a_replaced_controller_in_lockstep_is_deterministic_and_recorded(tmp_path):
    env = {'PYTHONPATH': f'{EXAMPLE}{os.pathsep}{ROOT}'}
    args = ['run', 'short_weld', '--mode', 'lockstep', '-q', '--no-report',
            '--replace', 'force_controller=pi_controller:PiForceController']
    first = _cli(*args, '--out', str(tmp_path / 'a'), env=env)
    second = _cli(*args, '--out', str(tmp_path / 'b'), env=env)
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    s = _summary(tmp_path / 'a')
    assert s['status'] == 'ok' and s['replaced'] == {
        'force_controller': '/pi_force_controller (in this process)'}
    assert s['force_error_rms_filtered'] < 100.0
    assert s['node_stats']['force_controller']['published /rsi/correction'] > 4000
    assert _mcap_bytes(tmp_path / 'a' / 'bag') == _mcap_bytes(tmp_path / 'b' / 'bag')


@pytest.mark.slow
def test_a_replacement_that_falls_silent_fails_the_run_naming_the_open_loop(tmp_path):
    # The example PI controller, silent from 10 s on: its last correction is held, and the
    # force error alone (about 80 N) is within the scenario's tolerance of 100 N.
    (tmp_path / 'quiet_pi.py').write_text(
        'from pi_controller import PiForceController\n\n\n'
        'class QuietAfter10(PiForceController):\n'
        '    def on_wrench(self, msg):\n'
        '        if msg.header.stamp.sec < 10:\n'
        '            super().on_wrench(msg)\n')
    env = {'PYTHONPATH': os.pathsep.join(map(str, (tmp_path, EXAMPLE, ROOT)))}
    r = _cli('run', 'short_weld', '--mode', 'lockstep', '-q', '--no-report', '--out',
             str(tmp_path / 'run'), '--replace', 'force_controller=quiet_pi:QuietAfter10',
             env=env)
    assert r.returncode == 1, r.stderr
    s = _summary(tmp_path / 'run')
    assert s['force_error_rms_filtered'] < 100.0
    # From 10.000 s to the end of force control at 15.228 s, less the 3 cycles it stays fresh.
    assert s['status'] == 'failed' and s['reasons'] == [
        'trajectory_generator: no fresh /rsi/correction for 5.220 s (70.8 %) of the 7.368 s '
        'force control was requested (budget 1 %): the force loop was open']


def test_replace_refuses_what_it_cannot_do_in_one_line():
    sc = resolve('short_weld')
    cases = [('no_such_node', 'lockstep', "'no_such_node' is not a node of the graph"),
             ('force_controller', 'direct', 'a direct run has no ROS nodes to replace'),
             ('force_controller', 'lockstep', 'give force_controller=MODULE:FACTORY'),
             ('force_controller=nope.nothing:X', 'lockstep', "cannot import 'nope.nothing:X'"),
             ('force_controller=os:path', 'live', 'in live mode start your node yourself')]
    for item, mode, text in cases:
        with pytest.raises(ValueError, match=text):
            parse_replace([item], sc, mode)


@pytest.mark.slow
@pytest.mark.live
def test_a_live_run_takes_a_controller_from_another_process(tmp_path):
    # Four attempts: with a sixth process (the PI node) on two cores a run lost real time
    # twice in a row once in CI (1.7-2.4 % late steps; 0.1-0.2 % idle), three times on a
    # noisy day (4.2, 1.7, 3.3 %; the tree of the stop before lost it as often that day).
    out = on_time(lambda i: _live_with_pi(tmp_path / f'run{i}'),
                  lambda out: _summary(out)['reasons'], attempts=4)
    s = _summary(out)
    print(f'\nlive, PI controller from another process: {s["status"]}, filtered force error '
          f'{s.get("force_error_rms_filtered")} N, late steps {s.get("late_plant_steps")}')
    assert s['replaced'] == {'force_controller': '/pi_force_controller'}
    assert (s['status'], s['reasons']) == ('ok', []), s['reasons']
    # The whole run: the force error is judged over all of force control (the switch-on
    # transient alone, over a shorter run, is above the scenario's tolerance).
    assert s['messages_recorded'] > 60000
    # The loop as the trajectory generator saw it (the verdict's rule for a replacement),
    # and the corrections recorded: one per F/T sample of the run.
    stale = s['node_stats']['trajectory_generator']['force_control_stale_correction_ms']
    from launch_scripts.bags.reader import read_series
    stamps = read_series(out / 'bag', ['/rsi/correction'])['/rsi/correction'].stamp_ns
    gaps = [(round(a * 1e-9, 3), int(d // 1_000_000)) for a, d in
            zip(stamps[1:], np.diff(stamps)) if d > 4_000_000]
    print(f'stale corrections under force control {stale} ms; {len(stamps)} corrections from '
          f'{stamps[0] * 1e-9:.3f} s, gaps [(s, ms)] {gaps[:10]}')
    assert stale <= 0.01 * s['node_stats']['trajectory_generator']['force_control_requested_ms']
    assert len(stamps) >= 0.99 * (17.0 / 0.004 + 1), (stamps[0], gaps[:10])


def _live_with_pi(out):
    run = subprocess.Popen([sys.executable, '-m', 'launch_scripts.app.cli', 'run',
                            'short_weld', '--mode', 'live', '--replace', 'force_controller',
                            '--out', str(out), '--no-report'], cwd=ROOT,
                           env=dict(os.environ), stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    # The user's second shell: the example node, on sim time, once the run waits for it.
    mine = subprocess.Popen([sys.executable, str(EXAMPLE / 'pi_controller.py'), '--ros-args',
                             '-p', 'use_sim_time:=true'], env=dict(os.environ),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _, err = run.communicate(timeout=300)
    finally:
        mine.terminate()
        mine.wait(timeout=30)
    # The run either waited for the node (and said so) or found it up already.
    assert (out / 'summary.json').exists(), err
    return out


@pytest.mark.slow
@pytest.mark.live
def test_a_live_run_without_its_replacement_fails_naming_the_topics(tmp_path):
    out = tmp_path / 'run'
    r = _cli('run', 'short_weld', '--mode', 'live', '--replace', 'force_controller',
             '--replace-wait', '3', '--out', str(out), '-q', '--no-report')
    assert r.returncode == 1, r.stderr
    s = _summary(out)
    assert s['status'] == 'failed' and s['reasons'] == [
        'no replacement appeared within 3 s (--replace): nobody publishes force_controller: '
        '/rsi/correction']


@pytest.mark.slow
def test_a_sweep_runs_every_point_with_the_users_controller(tmp_path):
    spec = tmp_path / 'spec.yaml'
    spec.write_text('name: pi_window\nscenario: short_weld\nduration: 9.0\nrecord: summary\n'
                    'grid:\n  fsw_process.nl_damping: [1.0e5, 2.0e5]\n'
                    'metrics: [status, replaced, force_error_rms_filtered]\n')
    r = _cli('sweep', str(spec), '--workers', '1', '--out', str(tmp_path / 'sweep'), '-q',
             '--replace', 'force_controller=pi_controller:PiForceController',
             env={'PYTHONPATH': f'{EXAMPLE}{os.pathsep}{ROOT}'})
    assert r.returncode == 0, r.stderr
    import csv
    with open(tmp_path / 'sweep' / 'results.csv') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2
    for row in rows:
        assert row['status'] == 'ok', row
        assert '/pi_force_controller (in this process)' in row['replaced']
    refused = _cli('sweep', str(spec), '--mode', 'direct', '--out', str(tmp_path / 'x'),
                   '--replace', 'force_controller=pi_controller:PiForceController')
    assert refused.returncode == 2 and 'a direct sweep has no ROS nodes' in refused.stderr
