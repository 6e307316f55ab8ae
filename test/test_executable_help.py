"""``--help`` / ``-h`` of every installed executable prints its usage and exits 0 before anything
starts: no node on the ROS graph, no file written (current folder, home, ROS log folder), with
the node's params file and topics from the graph description. ROS arguments (``--ros-args ...
--``) are never taken for a request for help, and a node still starts with them."""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node

from launch_scripts.graph.description import CELL
from launch_scripts.ros.usage import user_args, wants_help


BIN = Path(sys.executable).parent
EXECUTABLES = sorted(CELL.executables())


def _files(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob('*'))


def _run_watched(cmd: list[str], tmp_path: Path) -> tuple[subprocess.CompletedProcess, set]:
    """Run ``cmd`` in an empty folder with an empty home and ROS log folder while a watcher
    node looks at the ROS graph; returns the result and the node names seen meanwhile."""
    cwd, home = tmp_path / 'cwd', tmp_path / 'home'
    cwd.mkdir()
    home.mkdir()
    env = dict(os.environ, HOME=str(home), ROS_HOME=str(home / '.ros'),
               ROS_LOG_DIR=str(home / 'log'))
    ctx = Context()
    rclpy.init(context=ctx)
    watcher = Node('help_watcher', context=ctx)
    seen: set = set()
    try:
        proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60.0
        while proc.poll() is None and time.monotonic() < deadline:
            seen |= set(watcher.get_node_names()) - {'help_watcher'}
            time.sleep(0.02)  # polling another process's graph; not a synchronisation
        if proc.poll() is None:
            proc.kill()
        out, err = proc.communicate(timeout=10)
    finally:
        watcher.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err), seen


def test_ros_arguments_are_not_a_request_for_help():
    assert user_args(['--ros-args', '-p', 'a:=1', '--', '-h']) == ['-h']
    assert user_args(['--ros-args', '-r', '__node:=x', '--help']) == []
    assert user_args(['x', '--ros-args', '--params-file', 'f.yaml', '--', 'y', '--ros-args',
                      '-p', 'b:=2']) == ['x', 'y']
    assert wants_help(['--help'])
    assert wants_help(['--ros-args', '-p', 'a:=1', '--', '-h'])
    assert not wants_help(['--ros-args', '-p', 'help:=--help'])
    assert not wants_help([])


@pytest.mark.slow
@pytest.mark.parametrize('flag', ['--help', '-h'])
@pytest.mark.parametrize('exe', EXECUTABLES)
def test_help_prints_usage_and_starts_nothing(exe, flag, tmp_path):
    done, seen = _run_watched([str(BIN / exe), flag], tmp_path)
    assert done.returncode == 0, done.stderr
    assert 'usage' in done.stdout.lower()
    assert seen == set(), f'{exe} {flag} started node(s) {seen}'
    assert _files(tmp_path / 'cwd') == [] and _files(tmp_path / 'home') == []
    if exe in CELL.names:
        spec = CELL.node(exe)
        assert 'params file: ' in done.stdout and spec.config in done.stdout
        for port in spec.inputs + spec.outputs:
            assert port.topic in done.stdout
        for srv in spec.services:
            assert srv.name in done.stdout
        first = (sys.modules.get(spec.entry.split(':')[0]) or __import__(
            spec.entry.split(':')[0], fromlist=['_'])).__doc__.split('\n')[0]
        # What the node does: its summary line (rst literals shown plain).
        assert first.replace('``', '').split(':')[0] in done.stdout
    elif exe in ('bag_recorder', 'bag_player'):
        for topic in CELL.catalogue:
            assert topic in done.stdout


@pytest.mark.slow
def test_help_after_ros_arguments_still_prints_usage(tmp_path):
    done, seen = _run_watched([str(BIN / 'force_controller'), '--ros-args', '-p',
                               'use_sim_time:=true', '--', '--help'], tmp_path)
    assert done.returncode == 0 and 'usage' in done.stdout and seen == set()


@pytest.mark.slow
def test_a_node_given_ros_arguments_starts(tmp_path):
    """``--ros-args`` alone (a help flag among them is a parameter value, not a flag): the
    recorder starts its node under the remapped name, writes where it is told, stops on
    SIGINT."""
    name = f'help_rec_{os.getpid()}'
    bag = tmp_path / 'bag'
    proc = subprocess.Popen([str(BIN / 'bag_recorder'), '--ros-args', '-r', f'__node:={name}',
                             '-p', f'output:={bag}', '-p', 'topics:=[/clock]'],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    ctx = Context()
    rclpy.init(context=ctx)
    watcher = Node('help_watcher', context=ctx)
    try:
        deadline = time.monotonic() + 60.0
        while name not in watcher.get_node_names() and time.monotonic() < deadline \
                and proc.poll() is None:
            time.sleep(0.05)
        assert name in watcher.get_node_names(), proc.poll()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
        assert (bag / 'metadata.yaml').exists()
    finally:
        if proc.poll() is None:
            proc.kill()
        watcher.destroy_node()
        rclpy.try_shutdown(context=ctx)
