"""A run that went wrong never looks like a success: the verdict, the exit status, one-line
errors (each case run through the real ``fsw-cell`` command)."""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node

from fsw_robot_sim.structure import catalogue_overrides
from launch_scripts.app.verdict import exit_code, HELD_INPUT_BUDGET, LATE_STEP_BUDGET, verdict
from launch_scripts.graph.scenario import config_dir
from launch_scripts.ros import qos


def _cli(*args, timeout=240, cwd=None):
    return subprocess.run([sys.executable, '-m', 'launch_scripts.app.cli', *args],
                          capture_output=True, text=True, timeout=timeout, cwd=cwd,
                          env=dict(os.environ))


def _summary(out):
    return json.loads((Path(out) / 'summary.json').read_text())


def test_verdict_orders_failed_over_fault_over_interrupted():
    none = dict(lost={}, node_errors={}, node_faults={})
    assert verdict(interrupted=False, **none) == ('ok', [])
    assert verdict(interrupted=True, **none)[0] == 'interrupted'
    status, why = verdict(interrupted=True, lost={}, node_errors={},
                          node_faults={'fsw_process': ['plunge through at 7 s']})
    assert status == 'fault' and why == ['fsw_process: plunge through at 7 s']
    status, why = verdict(interrupted=False, lost={'/tf': 3, '/clock': -2}, node_errors={},
                          node_faults={'x': ['f']})
    assert status == 'failed'
    assert why[0] == "messages lost: {'/tf': 3}"
    assert why[1].startswith('foreign messages recorded (another graph in this ROS domain?): ')
    assert why[1].endswith("{'/clock': 2}") and why[-1] == 'x: f'
    assert verdict(interrupted=False, late_share=LATE_STEP_BUDGET, **none)[0] == 'ok'
    status, why = verdict(interrupted=False, late_share=2 * LATE_STEP_BUDGET, **none)
    assert status == 'failed' and 'late plant steps: 2.00 %' in why[0]
    assert [exit_code(s) for s in ('ok', 'fault', 'interrupted', 'failed')] == [0, 3, 130, 1]
    assert exit_code('fault', allow_fault=True) == 0 and exit_code('failed', allow_fault=True)


def test_a_live_plant_that_held_its_inputs_too_often_fails_the_run_naming_the_input():
    none = dict(interrupted=False, lost={}, node_errors={}, node_faults={})
    within = int(HELD_INPUT_BUDGET * 2000)

    def plant(command, wrench):
        return {'robot_plant': {'paced_steps': 2000, 'paced_wall_us': 8_000_000,
                                'stale_command_steps': command, 'stale_wrench_steps': wrench}}
    assert verdict(node_stats=plant(within, within), live=True, **none) == ('ok', [])
    status, why = verdict(node_stats=plant(3, within + 1), live=True, **none)
    assert status == 'failed' and why == [
        f'robot_plant: inputs late: the wrench held from an earlier cycle in {within + 1} of '
        f'2000 steps ({100 * (within + 1) / 2000:.1f} %, budget 5 %): the live loop ran with an '
        'extra cycle of delay']
    status, why = verdict(node_stats=plant(480, 505), live=True, **none)
    assert [w.split(' held')[0] for w in why] == ['robot_plant: inputs late: the command',
                                                  'robot_plant: inputs late: the wrench']
    # Direct and lockstep runs pace nothing: the rule is of live runs.
    assert verdict(node_stats=plant(480, 505), live=False, **none) == ('ok', [])


@pytest.mark.slow
def test_a_weld_pressed_through_the_plate_latches_a_fault_and_exits_3(tmp_path):
    # A program 1 mm deeper is refused before anything runs (test_scenario_outcomes.py); a
    # force reference of 10 kN passes that check and presses the tool through under force
    # control: the run-time fault.
    program = tmp_path / 'deep.yaml'
    text = (config_dir() / 'programs' / 'short_weld.yaml').read_text()
    program.write_text(text.replace('force_reference: 7000', 'force_reference: 10000'))
    out = _cli('run', 'short_weld', '--mode', 'direct', '--out', str(tmp_path / 'run'), '-q',
               '--no-report', '-p', f'trajectory_generator.program:={program}')
    assert out.returncode == 3, out.stderr
    s = _summary(tmp_path / 'run')
    assert s['status'] == 'fault'
    assert any(r.startswith('fsw_process: process fault at') and 'plunge through' in r
               for r in s['reasons'])
    assert out.stderr.strip().splitlines()[-1].startswith('status: fault — ')
    again = _cli('run', 'short_weld', '--mode', 'direct', '--out', str(tmp_path / 'run2'),
                 '-q', '--no-report', '--duration', '10', '--allow-fault', '-p',
                 f'trajectory_generator.program:={program}')
    assert again.returncode == 0 and _summary(tmp_path / 'run2')['status'] == 'fault'


@pytest.mark.slow
def test_an_unreachable_program_fails_the_lockstep_run_naming_the_segment(tmp_path):
    program = tmp_path / 'far.yaml'
    text = (config_dir() / 'programs' / 'short_weld.yaml').read_text()
    program.write_text(text.replace('x: 1800, y: -90, z: 794.1', 'x: 4800, y: -90, z: 794.1'))
    out = _cli('run', 'short_weld', '--out', str(tmp_path / 'run'), '-q', '--no-report',
               '-p', f'trajectory_generator.program:={program}')
    assert out.returncode == 1, out.stderr
    s = _summary(tmp_path / 'run')
    assert s['status'] == 'failed'
    assert s['reasons'][0].startswith(f'trajectory_generator: program {program} refused: ')
    assert 'weld' in s['reasons'][0]
    assert s['sim_time'] < 1.0  # the run stopped at once
    assert out.stderr.strip().splitlines()[-1].startswith('status: failed — ')


@pytest.mark.slow
def test_a_plant_state_gone_nan_fails_the_run(tmp_path):
    # A rotor inertia 1e-7 of the real one: the motor side is far too stiff for the 1 ms step.
    tiny = '[' + ', '.join(['1.0e-7'] * 6) + ']'
    out = _cli('run', 'short_weld', '--mode', 'direct', '--duration', '2', '--out',
               str(tmp_path / 'run'), '-q', '--no-report', '-p',
               f'robot_plant.rotor_inertia:={tiny}')
    assert out.returncode == 1, out.stderr
    s = _summary(tmp_path / 'run')
    assert s['status'] == 'failed' and 'robot_plant: plant state is not finite at' in \
        s['reasons'][0]
    assert s['sim_time'] < 0.1


@pytest.mark.slow
def test_a_second_graph_in_the_domain_is_refused_naming_the_domain(tmp_path):
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node('other_graph_clock', context=ctx)
    from rosgraph_msgs.msg import Clock
    node.create_publisher(Clock, '/clock', qos.CLOCK)
    try:
        # 25 s of sim time (4-6 s of wall time in lockstep, longer than Fast DDS's 3 s
        # participant announcement period): a discovery that misses the start is caught by the
        # end of the run (8 s, ~1.3-2.5 s of wall time once lockstep got faster, missed it once).
        out = _cli('run', 'short_weld', '--duration', '25', '--out', str(tmp_path / 'run'),
                   '-q', '--no-report')
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    domain = os.environ['ROS_DOMAIN_ID']
    why = (f'another ROS graph is running in ROS_DOMAIN_ID={domain}: /clock has 2 publishers, '
           'this run 1')
    assert 'Traceback' not in out.stderr
    if out.returncode == 2:   # discovered before the start: refused (the usual case)
        line = out.stderr.strip().splitlines()[-1]
        assert line.startswith(f'fsw-cell run: error: {why}'), line
    else:   # discovered only during the run (a slow discovery): the run failed, saying why
        assert out.returncode == 1, out.stdout + out.stderr
        summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
        assert summary['status'] == 'failed'
        assert any(r.startswith(why) for r in summary['reasons']), summary['reasons']


@pytest.mark.slow
def test_a_graph_the_start_check_missed_fails_the_lockstep_run_at_its_end(
        tmp_path, monkeypatch):
    from launch_scripts.app.run import run_scenario
    from launch_scripts.runners import lockstep
    from rosgraph_msgs.msg import Clock
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node('other_graph_clock', context=ctx)
    node.create_publisher(Clock, '/clock', qos.CLOCK)
    # As if discovery had not reached the other graph yet when the run started.
    monkeypatch.setattr(lockstep, 'refuse_foreign_graph', lambda *a: None)
    try:
        r = run_scenario('short_weld', mode='lockstep', duration=5.0, out=tmp_path / 'run',
                         report=False, progress=False)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert r.summary['status'] == 'failed'
    domain = os.environ['ROS_DOMAIN_ID']
    assert any(f'another ROS graph is running in ROS_DOMAIN_ID={domain}: /clock has 2 '
               'publishers, this run 1' in x and 'seen at the end of the run' in x
               for x in r.summary['reasons']), r.summary['reasons']
    assert exit_code(r.summary['status']) == 1


@pytest.mark.slow
@pytest.mark.parametrize('args,text', [
    (['run', 'no_such_scenario'], "fsw-cell run: error: no scenario 'no_such_scenario'"),
    (['run', 'short_weld', '-p', 'force_controller.force_limit:=7e3', '--mode', 'direct',
      '--duration', '0.1', '--no-report', '-q'], 'force_limit = 7000.0 must exceed'),
    (['run', 'short_weld', '-p', 'robot_plant.ft_seed:=5.5', '--mode', 'direct', '-q'],
     'ft_seed'),
])
def test_user_errors_are_one_line_naming_key_and_value(tmp_path, args, text):
    out = _cli(*args, '--out', str(tmp_path / 'x'), cwd=tmp_path) if args[0] == 'run' and \
        len(args) > 2 else _cli(*args, cwd=tmp_path)
    assert out.returncode == 2, out.stdout + out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and text in lines[0], out.stderr


def test_a_corrupt_scenario_file_is_named_with_its_line(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('description: x\nprogram: [short_weld.yaml\nduration: 1\n')
    out = _cli('run', str(bad), cwd=tmp_path)
    assert out.returncode == 2
    line = out.stderr.strip().splitlines()
    assert len(line) == 1 and str(bad) in line[0] and 'line' in line[0] and 'YAML' in line[0]


# --- the rules that know the loop -------------------------------------------------------------

_LOOP = {'trajectory_generator': {'force_control_requested_ms': 7368},
         'force_controller': {'force_control_active_ms': 7368, 'force_control_fault_ms': 0,
                              'in_ft_wrench': 4251, 'in_ft_wrench_dropped': 0}}


def _judge(stats, **kw):
    return verdict(interrupted=False, lost={}, node_errors={}, node_faults={},
                   node_stats=stats, **kw)


def test_each_loop_rule_fails_a_run_alone_and_names_what_went_wrong():
    assert _judge(_LOOP) == ('ok', [])
    never = {**_LOOP, 'force_controller': {**_LOOP['force_controller'],
                                           'force_control_active_ms': 0}}
    status, why = _judge(never)
    assert status == 'failed' and why == [
        'force_controller: force control was requested for 7.368 s but the controller never '
        'closed the loop (never active with fresh force samples)']
    half = {**_LOOP, 'force_controller': {**_LOOP['force_controller'],
                                          'force_control_active_ms': 7268}}
    status, why = _judge(half)
    assert status == 'failed' and why == [
        'force_controller: out of closed loop for 0.100 s (1.4 %) of the 7.368 s force control '
        'was requested (budget 1 %)']
    # A latched fault (retracting) is a fault of the weld, not a loop that never closed.
    faulted = {**_LOOP, 'force_controller': {**_LOOP['force_controller'],
                                             'force_control_active_ms': 100,
                                             'force_control_fault_ms': 7268}}
    assert _judge(faulted) == ('ok', [])
    drops = {**_LOOP, 'force_controller': {**_LOOP['force_controller'],
                                           'in_ft_wrench_dropped': 43, 'dropped_stale': 43}}
    status, why = _judge(drops)
    assert status == 'failed' and why == [
        'force_controller: dropped 43 of 4251 ft_wrench inputs (1.0 %, budget 1 %; by reason: '
        'stale 43)']
    assert _judge({**drops, 'force_controller': {**drops['force_controller'],
                                                 'in_ft_wrench_dropped': 42}})[0] == 'ok'
    stall = {**_LOOP, 'fsw_process': {'output_gap_max_us': 104_000,
                                      'output_gap_at_ns': 7_900_000_000}}
    assert _judge(stall)[0] == 'ok'   # wall-clock stalls count in live runs only
    status, why = _judge(stall, live=True)
    assert status == 'failed' and why == [
        'fsw_process: stalled, no output for 104 ms (26 exchange periods, limit 25) before '
        '7.900 s']
    late = {**_LOOP, 'robot_plant': {'late_steps': 1, 'paced_steps': 4250, 'late_us': 2_000_000,
                                     'max_late_us': 2_000_000, 'max_late_at_ns': 5_000_000_000,
                                     'paced_wall_us': 17_000_000}}
    status, why = _judge(late, live=True, late_share=1 / 4250)
    assert status == 'failed' and why == [
        'robot_plant: stalled, a step 2000 ms late (500 exchange periods, limit 25) at 5.000 s',
        'robot_plant: late by 2000 ms in all, 11.76 % of the paced wall time (budget 1.0 %)']
    # A controller of another process (--replace): the loop as the trajectory generator saw it.
    mine = {'trajectory_generator': {'force_control_requested_ms': 7368,
                                     'force_control_stale_correction_ms': 73}}
    assert _judge(mine) == ('ok', [])
    mine['trajectory_generator']['force_control_stale_correction_ms'] = 74
    status, why = _judge(mine)
    assert status == 'failed' and why == [
        'trajectory_generator: no fresh /rsi/correction for 0.074 s (1.0 %) of the 7.368 s force '
        'control was requested (budget 1 %): the force loop was open']
    status, why = _judge(_LOOP, force_error=120.0, force_error_tolerance=100.0)
    assert status == 'fault' and why == [
        "force error 120.0 N RMS (5 Hz filtered) under force control, beyond the scenario's "
        'tolerance of 100 N']


@pytest.mark.slow
def test_a_controller_that_drops_its_force_samples_fails_the_run_naming_the_loop(tmp_path):
    # Every F/T sample beyond sensor_force_max: the controller never closes the loop.
    # The catalogue robot, where the nominal program presses with about the reference.
    cat = [a for o in catalogue_overrides() for a in ('-p', o)]
    out = _cli('run', 'short_weld', '--mode', 'direct', '--out', str(tmp_path / 'run'), '-q',
               '--no-report', '-p', 'force_controller.sensor_force_max:=1.0', *cat)
    assert out.returncode == 1, out.stderr
    why = _summary(tmp_path / 'run')['reasons']
    assert any(r.startswith('force_controller: force control was requested for 7.368 s but '
                            'the controller never closed the loop') for r in why), why
    assert any(r.startswith('force_controller: dropped ') and 'ft_wrench inputs' in r
               and 'range ' in r for r in why), why
    # The nominal program happens to press with about the reference: the force error alone
    # would not have told.
    assert _summary(tmp_path / 'run')['force_error_rms_filtered'] < 100.0


@pytest.mark.slow
def test_a_force_error_beyond_the_scenario_tolerance_is_a_fault(tmp_path):
    sc = tmp_path / 'tight.yaml'
    sc.write_text((config_dir() / 'scenarios' / 'short_weld.yaml').read_text()
                  + 'force_error_tolerance: 5.0\n')
    out = _cli('run', str(sc), '--mode', 'direct', '--out', str(tmp_path / 'run'), '-q',
               '--no-report')
    assert out.returncode == 3, out.stderr
    s = _summary(tmp_path / 'run')
    assert s['status'] == 'fault' and s['reasons'] == [
        f'force error {s["force_error_rms_filtered"]:.1f} N RMS (5 Hz filtered) under force '
        "control, beyond the scenario's tolerance of 5 N"]
    assert 25.0 < s['force_error_rms_filtered'] < 45.0
