"""Live node processes forked from the warmed runner (``launch_scripts.runners.forked``): a
child is a process of its own with the command line, environment, output and exit status an
exec'ed executable would have; the runner forks only when it is single-threaded; the look for
another graph runs in a forked child and sees what is in the domain."""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys
import textwrap

import pytest

from launch_scripts.runners.forked import fork_allowed, START_ENV

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def _python(code: str, env: dict[str, str] | None = None, timeout: float = 60.0
            ) -> subprocess.CompletedProcess[str]:
    """``code`` in a fresh single-threaded interpreter (the shape of ``fsw-cell``)."""
    paths = os.pathsep.join([str(HERE), str(ROOT), os.environ.get('PYTHONPATH', '')])
    return subprocess.run([sys.executable, '-c', textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT,
                          env=dict(os.environ, PYTHONPATH=paths, **(env or {})))


def test_a_forked_child_has_the_argv_environment_output_and_exit_status_of_an_exec(tmp_path):
    out = _python(f'''
        import json, os, signal, sys, time
        from pathlib import Path
        from launch_scripts.runners.forked import fork_main
        tmp = Path({str(tmp_path)!r})
        keep = open(tmp / 'held-open', 'w')   # a descriptor the child must not inherit
        env = dict(os.environ, FORK_TARGET_VAR='given')
        res = {{}}
        for name in ('report', 'exits', 'raises'):
            p = fork_main(f'fork_targets:{{name}}', ['/x/bin/robot_plant', '--ros-args'], env,
                          tmp / f'{{name}}.log')
            res[name] = p.wait(timeout=30)
        p = fork_main('fork_targets:sleeps', ['sleeper'], env, tmp / 'sleeps.log')
        while 'sleeping' not in (tmp / 'sleeps.log').read_text():
            time.sleep(0.01)
        assert p.poll() is None
        p.send_signal(signal.SIGTERM)
        res['sleeps'] = p.wait(timeout=10)
        print(json.dumps(res))
    ''')
    assert out.returncode == 0, out.stderr
    codes = json.loads(out.stdout.strip().splitlines()[-1])
    # sys.exit's code, 1 for an uncaught exception, -N for a signal (as Popen says).
    assert codes == {'report': 0, 'exits': 3, 'raises': 1, 'sleeps': -15}
    rep = json.loads((tmp_path / 'report.log').read_text())
    assert rep['argv'] == ['/x/bin/robot_plant', '--ros-args']
    assert rep['var'] == 'given'
    assert rep['fds'][:3] == [0, 1, 2] and len(rep['fds']) <= 4   # + the listing's own
    assert rep['comm'] == 'robot_plant'
    raised = (tmp_path / 'raises.log').read_text()
    assert 'Traceback' in raised and 'ValueError: boom from a forked child' in raised


def test_only_a_single_threaded_runner_without_rclpy_forks(monkeypatch):
    out = _python('''
        import threading, time
        from launch_scripts.runners.forked import fork_allowed
        print(fork_allowed())
        t = threading.Thread(target=time.sleep, args=(2,)); t.start()
        print(fork_allowed())
        t.join()
        import rclpy
        print(fork_allowed())
    ''')
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines() == ['None', 'the runner has 2 threads',
                                       'rclpy is imported in the runner'], out.stdout
    monkeypatch.setenv(START_ENV, 'exec')
    assert fork_allowed() == f'{START_ENV}=exec'


@pytest.mark.slow
def test_the_forked_look_sees_a_node_and_a_publisher_already_in_the_domain(ros_context):
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from launch_scripts.ros import qos
    node = Node('robot_plant', context=ros_context)
    node.create_publisher(Clock, '/clock', qos.CLOCK)
    try:
        out = _python('''
            import json
            from launch_scripts.runners.forked import start_look
            look = start_look(1.0, ['/clock', '/joint_states'])
            assert look.proc is not None          # in a child: this process has no rclpy
            import sys; assert 'rclpy' not in sys.modules
            print(json.dumps(look.result()))
        ''')
    finally:
        node.destroy_node()
    assert out.returncode == 0, out.stderr
    seen = json.loads(out.stdout.strip().splitlines()[-1])
    assert 'robot_plant' in seen['nodes']
    assert seen['publishers'] == {'/clock': 1, '/joint_states': 0}


@pytest.mark.slow
def test_a_live_run_next_to_another_graph_is_refused_or_fails_naming_it(ros_context, tmp_path):
    from rclpy.node import Node
    node = Node('trajectory_generator', context=ros_context)
    try:
        out = subprocess.run([sys.executable, '-m', 'launch_scripts.app.cli', 'run',
                              'short_weld', '--mode', 'live', '--duration', '4', '-q',
                              '--no-report', '--out', str(tmp_path / 'run')],
                             capture_output=True, text=True, timeout=120, cwd=ROOT)
    finally:
        node.destroy_node()
    domain = os.environ.get('ROS_DOMAIN_ID', '0') or '0'
    assert 'Traceback' not in out.stderr
    logs = tmp_path / 'run' / 'logs'
    if out.returncode == 2:   # seen by the look: refused before any node process started
        assert out.stderr.strip().splitlines()[-1].startswith(
            f'fsw-cell run: error: another ROS graph is running in ROS_DOMAIN_ID={domain} '
            "(nodes ['trajectory_generator'])"), out.stderr
        assert not logs.exists() or not any(logs.iterdir())
    else:   # a participant that runs already may take its announcement period (3 s) to be
        # discovered: then the run sees it during the run, fails and says so
        assert out.returncode == 1, out.stdout + out.stderr
        summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
        assert summary['status'] == 'failed'
        assert any(r.startswith(f'another graph joined ROS_DOMAIN_ID={domain} at ') and
                   "(nodes ['trajectory_generator'] twice)" in r for r in summary['reasons'])
