"""The whole cell: direct == lockstep, determinism, coupling, recording, replay, bad bags.

Runs use the ``short_weld`` scenario (same plate, tool, process and controller as
``linear_weld``, a 60 mm weld after a quick plunge) so the suite stays within its time budget;
the lockstep runs cover the approach and the first contact, where the plant-process coupling is
exercised.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from bag_helpers import payloads_by_topic
from conftest import node_kwargs
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import String

from launch_scripts.app.run import resolve, run_scenario
from launch_scripts.bags.catalogue import TOPICS
from launch_scripts.bags.reader import read_decoded, read_raw
from launch_scripts.common.paramspec import load_params_file
from launch_scripts.ros import qos
from launch_scripts.ros.node import CountingNode
from launch_scripts.runners.direct import DirectGraph
from launch_scripts.runners.lockstep import LockstepRunner


LOCKSTEP_S = 3.0
REPO = Path(__file__).resolve().parents[1]
REFERENCE_BAG = REPO / 'bags' / 'short_weld_reference'


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp('cell')
    out = {}
    for name, mode in (('a', 'lockstep'), ('b', 'lockstep'), ('d', 'direct')):
        out[name] = run_scenario('short_weld', mode=mode, duration=LOCKSTEP_S,
                                 out=base / name, report=(name == 'a'), progress=False)
    return out


@pytest.mark.slow
def test_two_lockstep_runs_with_the_same_seed_give_identical_payloads(runs):
    a, b = payloads_by_topic(runs['a'].bag), payloads_by_topic(runs['b'].bag)
    assert set(a) == set(b) and '/fsw/wrench' in a
    for topic in a:
        assert a[topic] == b[topic], topic
    # The run reached contact: the tool pushed into the plate with a real force.
    from launch_scripts.bags.reader import read_decoded
    forces = [-m.wrench.force.z for _, m in read_decoded(runs['a'].bag, ['/fsw/wrench'])[
        '/fsw/wrench']]
    assert max(forces) > 500.0


@pytest.mark.slow
def test_direct_and_lockstep_give_bit_identical_payloads(runs):
    a, d = payloads_by_topic(runs['a'].bag), payloads_by_topic(runs['d'].bag)
    differing = [t for t in a if a[t] != d.get(t)]
    assert set(a) == set(d)
    assert differing == [], f'topics that differ: {differing}'


def _nonzero(counts):
    """Topic counts without the topics of no message: the catalogue's visualisation topics
    are recorded (0 messages) before every one of them has a publisher in the graph."""
    return {t: n for t, n in counts.items() if n}


@pytest.mark.slow
def test_recording_loses_nothing_in_lockstep_and_counts_match_the_rates(runs):
    for name in ('a', 'd'):
        r = runs[name]
        assert _nonzero(r.published) == _nonzero(r.recorded), name
        assert r.summary['messages_lost'] == {}
    counts = runs['a'].recorded
    steps = int(round(LOCKSTEP_S / 0.004))
    for topic in ('/clock', '/joint_states', '/motor_states', '/tcp_pose', '/tcp_twist',
                  '/tcp_pose_nominal', '/ft_sensor/wrench', '/fsw/wrench', '/fsw/plunge_depth',
                  '/fsw/contact_jacobian', '/fsw/tool_temperature', '/rsi/correction',
                  '/joint_command', '/tcp_pose_programmed'):
        assert abs(counts[topic] - (steps + 1)) <= 1, (topic, counts[topic])


@pytest.mark.slow
def test_bag_decodes_with_rosbags_and_mcap_and_report_exists(runs):
    r = runs['a']
    seen: dict[str, int] = {}
    for f in r.bag.glob('*.mcap'):
        with open(f, 'rb') as fh:
            for _, channel, _, decoded in make_reader(
                    fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                seen[channel.topic] = seen.get(channel.topic, 0) + 1
                assert decoded is not None
    assert seen == {t: n for t, n in r.recorded.items() if n}
    assert r.report_png.stat().st_size > 10_000
    summary = json.loads(r.summary_json.read_text())
    assert summary['mode'] == 'lockstep' and summary['sim_time'] == pytest.approx(LOCKSTEP_S)
    params = load_params_file(r.out / 'parameters.yaml', 'fsw_process')
    assert params['seed'] == 6  # short_weld seed 5 + 1
    print(f"\nlockstep real-time factor over {LOCKSTEP_S} s: {summary['real_time_factor']:.2f}")


def _weld_metrics(params, *, steps):
    cell = DirectGraph(params)
    ctrl, proc = cell.block('force_controller'), cell.block('fsw_process')
    cell.start()
    force, depth, t = [], [], []
    for _ in range(steps):
        cell.step()
        if ctrl.enabled:
            t.append(cell.t_ns * 1e-9)
            force.append(proc.last_axial_force)
            depth.append(proc.last_plunge_depth)
    return np.array(t), np.array(force), np.array(depth)


@pytest.mark.slow
def test_graph_coupling_agrees_with_the_process_evaluated_every_integration_step():
    sc = resolve('short_weld', ['fsw_process.vibration_enabled:=false',
                                'robot_plant.ft_noise_force:=0.0',
                                'robot_plant.ft_noise_torque:=0.0'])
    fine = {k: dict(v) for k, v in sc.params.items()}
    fine['robot_plant']['exchange_period'] = 0.001
    t4, f4, d4 = _weld_metrics(sc.params, steps=int(sc.duration / 0.004))
    t1, f1, d1 = _weld_metrics(fine, steps=int(sc.duration / 0.001))
    # Compare at the 4 ms instants of the graph run.
    idx = np.searchsorted(np.round(t1, 6), np.round(t4, 6))
    ok = (idx < t1.size)
    idx, t4, f4, d4 = idx[ok], t4[ok], f4[ok], d4[ok]
    assert np.allclose(t1[idx], t4)
    rms = float(np.sqrt(np.mean((f4 - f1[idx]) ** 2)))
    ddiff = float(np.max(np.abs(d4 - d1[idx])))
    print(f'\ncoupling over {t4.size} weld samples: force RMS difference {rms:.1f} N '
          f'({100 * rms / 7000:.3f} % of 7 kN), plunge depth max difference {ddiff * 1e3:.4f} mm')
    assert t4.size > 1000
    assert rms < 0.01 * 7000.0
    assert ddiff < 0.01e-3


class _Sink(CountingNode):
    def __init__(self, **kw):
        super().__init__('correction_sink', **kw)
        self.got: list[tuple[int, float, float, float]] = []
        from geometry_msgs.msg import Vector3Stamped
        self.create_subscription(Vector3Stamped, '/rsi/correction', self._on, qos.SENSOR)
        self.create_subscription(String, '/force_controller/state', lambda m: None, qos.SENSOR)

    def _on(self, m):
        ns = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        self.got.append((ns, m.vector.x, m.vector.y, m.vector.z))


@pytest.mark.slow
def test_replayed_ft_wrench_drives_force_controller_to_the_recorded_correction(ros_context):
    from launch_scripts.bags.reader import read_decoded
    from launch_scripts.ros.nodes.controller_node import ForceControllerNode
    from launch_scripts.ros.nodes.player_node import BagPlayerNode

    assert REFERENCE_BAG.exists(), 'reference bag missing: python bags/make_reference_bag.py'
    topics = ['/clock', '/ft_sensor/wrench', '/fsw/force_reference',
              '/fsw/force_control_enable', '/fsw/fault']
    player = BagPlayerNode(bag=REFERENCE_BAG / 'bag', **node_kwargs(ros_context, topics=topics))
    params = load_params_file(REFERENCE_BAG / 'parameters.yaml', 'force_controller')
    overrides = [Parameter('use_sim_time', value=True)] + [
        Parameter(k, value=v) for k, v in params.items()]
    ctrl = ForceControllerNode(context=ros_context, parameter_overrides=overrides)
    sink = _Sink(**node_kwargs(ros_context))
    runner = LockstepRunner(ros_context, [player, ctrl, sink], advance=player.advance)
    runner.wait_for_discovery()
    while player.advance():
        runner.spin_until_quiescent()
    recorded = [(ts, m.vector.x, m.vector.y, m.vector.z)
                for ts, m in read_decoded(REFERENCE_BAG / 'bag', ['/rsi/correction'])[
                    '/rsi/correction']]
    got = {ns: v for ns, *v in sink.got}
    want = {ts: v for ts, *v in recorded}
    common = sorted(set(got) & set(want))
    assert len(common) >= len(want) - 1
    active = [ns for ns in common if abs(want[ns][2]) > 1e-6]
    assert len(active) > 100, 'the reference bag must contain active force control'
    worst = max(abs(got[ns][2] - want[ns][2]) for ns in common)
    print(f'\nreplay: {len(common)} corrections compared ({len(active)} active), '
          f'largest difference {worst:.3e} m')
    assert worst == 0.0
    runner.shutdown()


def _cli(*args, timeout=120):
    return subprocess.run([sys.executable, '-m', 'launch_scripts.app.cli', *args],
                          capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ))


@pytest.mark.slow
@pytest.mark.parametrize('command', ['info', 'report', 'play', 'identify process'])
def test_truncated_bag_is_refused_by_every_command_naming_the_file(tmp_path, command):
    import shutil
    bag = tmp_path / 'bag'
    shutil.copytree(REFERENCE_BAG / 'bag', bag)
    mcap = next(bag.glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    out = _cli(*command.split(), str(bag))
    assert out.returncode == 2, out.stdout + out.stderr
    assert str(mcap) in out.stderr and 'byte offset' in out.stderr, out.stderr


@pytest.mark.slow
def test_sigint_in_the_middle_of_a_run_leaves_a_readable_bag_with_everything(tmp_path):
    out = tmp_path / 'run'
    proc = subprocess.Popen([sys.executable, '-m', 'launch_scripts.app.cli', 'run', 'short_weld',
                             '--out', str(out), '-q'], env=dict(os.environ),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120.0
    mcap = None
    while time.monotonic() < deadline and proc.poll() is None:
        files = list((out / 'bag').glob('*.mcap')) if (out / 'bag').exists() else []
        if files and files[0].stat().st_size > 200_000:  # the run is well under way
            mcap = files[0]
            break
        time.sleep(0.2)  # polling a file another process writes; not a synchronisation
    assert mcap is not None, 'the run never got going'
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['interrupted'] is True
    assert 0.0 < summary['sim_time'] < 17.0
    assert summary['messages_lost'] == {}
    assert summary['messages_recorded'] == summary['messages_published'] > 0
    counts = {}
    for topic, _, _, _ in read_raw(out / 'bag'):
        counts[topic] = counts.get(topic, 0) + 1
    assert sum(counts.values()) == summary['messages_recorded']


def test_topics_table_covers_design_topics():
    design = {'/clock', '/joint_command', '/joint_states', '/motor_states', '/tcp_pose',
              '/tcp_twist', '/tcp_pose_nominal', '/fsw/wrench', '/fsw/plunge_depth',
              '/fsw/phase', '/fsw/tool_temperature', '/ft_sensor/wrench',
              '/fsw/force_reference', '/rsi/correction'}
    assert design <= set(TOPICS)


@pytest.mark.slow
@pytest.mark.live
def test_live_run_one_process_per_node_records_everything_published(tmp_path, monkeypatch):
    # Each executable exec'ed, as ros2 run starts it (the forked start: test_live_vs_lockstep).
    monkeypatch.setenv('FSW_CELL_LIVE_START', 'exec')
    r = run_scenario('short_weld', mode='live', duration=2.0, out=tmp_path / 'live',
                     report=False, progress=False)
    assert r.summary['node_start'] == 'exec (FSW_CELL_LIVE_START=exec)'
    assert r.sim_time >= 2.0
    assert r.published and _nonzero(r.published) == _nonzero(r.recorded), r.summary[
        'messages_lost']
    stats = r.summary['node_stats']
    assert set(stats) == {'robot_plant', 'trajectory_generator', 'fsw_process',
                          'force_controller', 'bag_recorder'}
    assert stats['robot_plant']['bad_messages'] == 0
    # Pacing is measured in bench/bench_cell.py; here only that the counter exists.
    assert isinstance(r.summary['late_plant_steps'], int)
    assert r.recorded['/tcp_pose'] >= 2.0 / 0.004
    # Every paced step published one pose (t = 0 is published before pacing starts), and the
    # plant, paced by the wall clock, never ran ahead of it by more than the one period its
    # first (anchoring) step may have been late (a wall-clock invariant, not a speed: late
    # steps only make it lower).
    n = stats['robot_plant']['paced_steps']
    assert n == r.recorded['/tcp_pose'] - 1
    assert 0.0 < r.summary['paced_real_time_factor'] <= (n - 1) / (n - 2)
    # The plant started only once every consumer had matched: the process answered the very
    # first pose (t = 0).
    first_wrench = read_decoded(r.bag, ['/fsw/wrench'])['/fsw/wrench'][0][1]
    assert (first_wrench.header.stamp.sec, first_wrench.header.stamp.nanosec) == (0, 0)


@pytest.mark.slow
def test_plant_with_the_simplified_model_welds_within_one_percent_of_the_full_model():
    base = ['fsw_process.vibration_enabled:=false']
    sc_full = resolve('short_weld', base)
    sc_simp = resolve('short_weld', base + ['robot_plant.model:=simplified'])
    steps = int(sc_full.duration / 0.004)
    tf, ff, df = _weld_metrics(sc_full.params, steps=steps)
    ts, fs, ds = _weld_metrics(sc_simp.params, steps=steps)
    assert tf.size > 1000 and np.array_equal(tf, ts)
    rms = float(np.sqrt(np.mean((ff - fs) ** 2)))
    dmean = abs(float(np.mean(df) - np.mean(ds)))
    print(f'\nsimplified vs full plant over the weld: force RMS difference {rms:.1f} N '
          f'({100 * rms / 7000:.3f} %), mean plunge depth difference {dmean * 1e3:.5f} mm '
          f'({100 * dmean / np.mean(df):.4f} %)')
    assert not np.array_equal(ff, fs)  # the simplified model really ran
    assert rms < 0.01 * 7000.0
    assert dmean < 0.01 * float(np.mean(df))
