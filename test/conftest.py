"""Shared test fixtures: environment defaults, one ROS domain per pytest process, one Context
per test (rclpy's own test style), and the core loop.

Nothing here imports rclpy: a test module that does not need ROS runs without it. With
``FSW_CELL_TEST_CORE=1`` (``make test-core``) the test files that touch ROS — they import
rclpy, a message package or a project module that does (nodes, runners, the harness), or use
the ``ros_context`` fixture — are not collected, and the session fails if rclpy was imported
all the same.
"""

from __future__ import annotations

import ast
import fcntl
import fnmatch
import os
from pathlib import Path
import sys
import tempfile
import weakref

import pytest

from launch_scripts.ros.env import apply_defaults
from launch_scripts.ros.leftovers import domain_busy

CORE = os.environ.get('FSW_CELL_TEST_CORE') == '1'
_CLAIM: list[int] = []   # the open lock file of this process's domain (held until exit)


def _claim_domain() -> str:
    """A ROS_DOMAIN_ID in 1..101 for this pytest process (each xdist worker is one) that no
    other test process of this host holds and no fsw-cell run of this host uses."""
    named = os.environ.get('FSW_CELL_TEST_DOMAIN')
    if named:
        return named
    start = os.getpid() % 101
    for k in range(101):
        domain = 1 + (start + k) % 101
        path = Path(tempfile.gettempdir()) / f'fsw_cell_test_domain_{domain}.lock'
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        if domain_busy(domain):
            os.close(fd)
            continue
        _CLAIM.append(fd)
        return str(domain)
    raise RuntimeError('no free ROS_DOMAIN_ID in 1..101 for this test process')


# Before any rclpy.init: loopback-only discovery, and a ROS domain of this process's own so that
# parallel test processes (xdist workers, other checkouts) never see each other.
apply_defaults()
os.environ['ROS_DOMAIN_ID'] = _claim_domain()


# --- the core loop ------------------------------------------------------------------------------

#: Imports that make a test module a ROS test (not collected by ``make test-core``).
ROS_IMPORTS = ('rclpy', 'rosgraph_msgs', 'std_msgs', 'std_srvs', 'geometry_msgs',
               'sensor_msgs', 'tf2_msgs', 'visualization_msgs', 'builtin_interfaces',
               'launch_scripts.ros', 'launch_scripts.testing', 'launch_scripts.runners.lockstep',
               'launch_scripts.runners.live')


def touches_ros(path: Path) -> bool:
    """Whether a test file imports ROS (anywhere in it) or uses the ``ros_context`` fixture."""
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f'{node.module}.{a.name}' for a in node.names]
        if any(n == r or n.startswith(r + '.') for n in names for r in ROS_IMPORTS):
            return True
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and any(
                a.arg == 'ros_context' for a in node.args.args):
            return True
    return False


def runs_node_js(path: Path) -> bool:
    """Whether a test file runs the TypeScript readers of test/ts_readers (Node.js, npm)."""
    return "'ts_readers'" in path.read_text()


#: The files the Makefile's live phase greps (``LIVE_TESTS``), relative to the repository.
LIVE_GLOBS = ('test/test_*.py', 'examples/*/test_*.py')


def declares_live(path: Path) -> bool:
    """Whether the Makefile's live phase collects a test file: one of :data:`LIVE_GLOBS` that
    names the ``live`` marker (``grep -l 'mark\\.live'``), not the whole suite again."""
    rel = path.resolve().relative_to(Path(__file__).resolve().parents[1]).as_posix()
    return any(fnmatch.fnmatch(rel, g) for g in LIVE_GLOBS) and 'mark.live' in path.read_text()


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    hidden = sorted({str(item.path) for item in items
                     if item.get_closest_marker('live') and not declares_live(item.path)})
    if hidden:
        raise pytest.UsageError(
            f'live tests in {hidden}: their files do not name `pytest.mark.live` or are not '
            f'{" or ".join(LIVE_GLOBS)}, so the live phase of `make test` would never run '
            'them; mark them there, or move them')


def pytest_ignore_collect(collection_path, config):
    if CORE and collection_path.suffix == '.py' and collection_path.name.startswith('test_'):
        return touches_ros(collection_path) or runs_node_js(collection_path)
    return None


def pytest_sessionfinish(session, exitstatus):
    if CORE and 'rclpy' in sys.modules:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
        print('\nmake test-core: a core test imported rclpy (the core loop runs without ROS); '
              'give the test a ROS import of its own or make it pure', file=sys.stderr)


# --- ROS fixtures (rclpy imported when a test needs it) ----------------------------------------

_LIVE_NODES: weakref.WeakSet = weakref.WeakSet()


def _track_nodes() -> None:
    """Count every rclpy Node created from now on (once rclpy is loaded)."""
    from rclpy.node import Node
    if getattr(Node.__init__, '_tracked', False):
        return
    init = Node.__init__

    def tracked(self, *args, **kwargs):
        init(self, *args, **kwargs)
        _LIVE_NODES.add(self)
    tracked._tracked = True
    Node.__init__ = tracked


@pytest.fixture(autouse=True)
def _destroy_leftover_nodes():
    """Destroy the nodes a test leaves alive (a failing assertion keeps its frame, and with it
    the nodes, alive): a leftover transient-local publisher in this process's ROS domain would
    reach every later test's subscribers."""
    if 'rclpy.node' in sys.modules:
        _track_nodes()
    yield
    _destroy_nodes()


def _destroy_nodes(context=None):
    for node in list(_LIVE_NODES):
        if context is None or node.context is context:
            try:
                node.destroy_node()
            except Exception:  # destroyed already
                pass
            _LIVE_NODES.discard(node)


@pytest.fixture
def ros_context():
    """A fresh rclpy Context, initialised for this test and shut down after it."""
    import rclpy
    from rclpy.context import Context
    _track_nodes()
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        _destroy_nodes(ctx)
        rclpy.try_shutdown(context=ctx)


def node_kwargs(ctx, **overrides):
    """Keyword arguments for a project node: the test's context and parameter overrides."""
    from rclpy.parameter import Parameter
    params = [Parameter(k, value=v) for k, v in overrides.items()]
    return {'context': ctx, 'parameter_overrides': params}


def digest_with_and_without_jit(script):
    """The stdout (a digest) of ``python -c script`` run from the repository with numba's JIT
    and with ``NUMBA_DISABLE_JIT=1`` (the kernels as plain Python): ``(jit, plain)``."""
    import subprocess

    def run(disable):
        env = dict(os.environ)
        env.pop('NUMBA_DISABLE_JIT', None)
        if disable:
            env['NUMBA_DISABLE_JIT'] = '1'
        out = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                             env=env, cwd=Path(__file__).resolve().parents[1], check=True,
                             timeout=300)
        return out.stdout.strip()

    return run(False), run(True)
