"""`ros2 run fsw_cell <exe>` layout: a real colcon build, executables resolved as ros2run does,
each started, seen to create its node, and stopped with SIGINT."""

from __future__ import annotations

import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node

from launch_scripts.graph.description import CELL


REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
# The entity each cell node creates last in its constructor (the generic adapter makes the
# subscriptions, then the services): seeing it means construction is done (a SIGINT during
# construction would be a different test).
READY = {n.executable: ('srv', n.services[-1].name) if n.services else
         ('sub', n.inputs[-1].topic) for n in CELL.nodes}


def _entities(watcher, kind, node_name):
    get = {'sub': watcher.get_subscriber_names_and_types_by_node,
           'srv': watcher.get_service_names_and_types_by_node}[kind]
    return {name for name, _ in get(node_name, '/')}


# The numba kernel groups (the Makefile's KERNELS) of launch_scripts.app.warm.
KERNELS = re.search(r'^KERNELS := ((?:.*\\\n)*.*)$', (REPO / 'Makefile').read_text(),
                    re.M).group(1).replace('\\\n', ' ').split()


# Executable -> node it creates (None: a CLI without a node), from the graph description.
EXPECTED = {n.executable: n.name for n in CELL.nodes}
EXPECTED.update({t.executable: t.node for t in CELL.tools})


def _setup_py_executables() -> dict[str, str]:
    """setup.py's literal EXECUTABLES table: executable -> ``module:function``."""
    text = (REPO / 'setup.py').read_text()
    return dict(re.findall(r"^    '([\w-]+)': '([\w.]+:\w+)',$", text, re.M))


def _entry_points() -> list[str]:
    """Executables of setup.py whose module exists (setup.py installs these)."""
    return [exe for exe, target in _setup_py_executables().items()
            if (REPO / (target.split(':')[0].replace('.', '/') + '.py')).exists()]


def test_setup_py_entry_points_are_the_graph_descriptions_executables():
    assert _setup_py_executables() == CELL.executables()


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory):
    """colcon build of the repository into a temporary directory; returns the environment that
    `source install/setup.bash` would give (AMENT_PREFIX_PATH, PYTHONPATH)."""
    base = tmp_path_factory.mktemp('colcon')
    # A numba cache of its own: what the build compiles is all a node of this install finds.
    build_env = dict(os.environ, NUMBA_CACHE_DIR=str(base / 'numba'))
    cmd = [str(VENV_BIN / 'colcon'), '--log-base', str(base / 'log'), 'build',
           '--base-paths', str(REPO), '--build-base', str(base / 'build'),
           '--install-base', str(base / 'install')]
    done = subprocess.run(cmd, cwd=base, capture_output=True, text=True, timeout=600,
                          env=build_env)
    assert done.returncode == 0, done.stdout + done.stderr
    prefix = base / 'install' / 'fsw_cell'
    env = dict(build_env)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join([str(prefix), env.get('AMENT_PREFIX_PATH', '')])
    site = prefix / 'lib' / f'python{sys.version_info.major}.{sys.version_info.minor}' / \
        'site-packages'
    env['PYTHONPATH'] = os.pathsep.join([str(site), env.get('PYTHONPATH', '')])
    # The kernels a node of the install imports are the install's copies, compiled by the
    # build (setup.py's install command) into the cache of their content.
    where = subprocess.run([sys.executable, '-c', 'from launch_scripts.common import jit; '
                            'print(jit.ROOT, jit.cache_dir(), *jit.kernel_files())'], env=env,
                           cwd='/', capture_output=True, text=True, timeout=60)
    root, cache, *files = where.stdout.split()
    assert root == str(site) and files and all(f.startswith(str(site)) for f in files), \
        where.stdout + where.stderr
    assert Path(cache).is_dir() and any(Path(cache).glob('*.nbi')), cache
    return prefix, env


def _resolve(env, exe):
    # Resolve in a child process with the install's environment, as `ros2 run` would after
    # sourcing install/setup.bash.
    code = ('from launch_scripts.ros.ros2run import find_executable; import sys; '
            f'print(find_executable({exe!r}))')
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                         timeout=60, cwd='/')
    assert out.returncode == 0, out.stderr
    return Path(out.stdout.strip())


@pytest.mark.slow
def test_colcon_installs_every_existing_executable_under_lib(colcon_install):
    prefix, env = colcon_install
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'fsw_cell').exists()
    assert (prefix / 'share' / 'fsw_cell' / 'package.xml').exists()
    installed = sorted(p.name for p in (prefix / 'lib' / 'fsw_cell').iterdir()) \
        if (prefix / 'lib' / 'fsw_cell').exists() else []
    assert installed == sorted(_entry_points())
    for exe in installed:
        assert _resolve(env, exe) == prefix / 'lib' / 'fsw_cell' / exe
    configs = sorted(p.relative_to(REPO / 'config') for kind in ('*.yaml', '*.xml')
                     for p in (REPO / 'config').rglob(kind))
    assert Path('dds/localhost_only.xml') in configs   # the transport profile
    for rel in configs:
        assert (prefix / 'share' / 'fsw_cell' / 'config' / rel).exists(), rel


@pytest.mark.slow
def test_unknown_executable_is_reported_with_the_ones_that_exist(colcon_install):
    _, env = colcon_install
    code = ('from launch_scripts.ros.ros2run import find_executable\n'
            'try:\n    find_executable("no_such_exe")\n'
            'except FileNotFoundError as e:\n    print(e)\n')
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                         timeout=60, cwd='/')
    assert "no executable 'no_such_exe'" in out.stdout


@pytest.mark.slow
@pytest.mark.parametrize('exe', _entry_points())
def test_executable_starts_creates_its_node_and_exits_cleanly_on_sigint(
        colcon_install, exe, tmp_path):
    prefix, env = colcon_install
    path = _resolve(env, exe)
    node_name = EXPECTED[exe]
    if node_name is None:
        out = subprocess.run([str(path), '--help'], env=env, capture_output=True, text=True,
                             timeout=60)
        assert out.returncode == 0, out.stderr
        assert 'usage' in out.stdout.lower()
        return
    # A unique node name (remapped as `ros2 run ... --ros-args -r __node:=...` would), so that
    # a node of another graph in the same domain cannot be mistaken for this one.
    node_name = f'{node_name}_{os.getpid()}'
    # In tmp_path: what a node writes by default (the recorder's bag) stays out of the tree.
    proc = subprocess.Popen([str(path), '--ros-args', '-r', f'__node:={node_name}'], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=tmp_path)
    ctx = Context()
    rclpy.init(context=ctx)
    watcher = Node('layout_watcher', context=ctx)
    try:
        deadline = time.monotonic() + 30.0
        seen = False
        while time.monotonic() < deadline and proc.poll() is None:
            if node_name in watcher.get_node_names():
                ready = READY.get(exe)
                if ready is None or ready[1] in _entities(watcher, ready[0], node_name):
                    seen = True
                    break
            time.sleep(0.05)  # polling the ROS graph of another process; not a synchronisation
        assert seen, f'{exe} never created node {node_name!r}; rc={proc.poll()}'
        time.sleep(0.5 if exe in READY else 1.0)  # the constructor's last few statements
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=10.0)
        elapsed = time.monotonic() - t0
        output = proc.stdout.read() if proc.stdout else ''
        assert rc == 0, output
        assert elapsed < 5.0, f'{exe} took {elapsed:.2f} s to stop'
    finally:
        if proc.poll() is None:
            proc.kill()
        watcher.destroy_node()
        rclpy.try_shutdown(context=ctx)


@pytest.mark.slow
def test_the_build_compiled_the_installs_kernels(colcon_install):
    """After `colcon build` alone, compiling a kernel of the install loads it from numba's
    cache and saves nothing: no node has anything left to compile."""
    _, env = colcon_install
    for kernel in KERNELS:
        out = subprocess.run([sys.executable, '-m', 'launch_scripts.app.warm', '--kernel', kernel],
                             env=dict(env, NUMBA_DEBUG_CACHE='1'),
                             cwd='/', capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stdout + out.stderr
        assert '[cache] data loaded' in out.stdout, (kernel, out.stdout[-2000:])
        assert '[cache] data saved' not in out.stdout, (kernel, out.stdout[-2000:])


def _interrupted(env, after, extra=()):
    """`ros2 run fsw_cell robot_plant` SIGINTed ``after`` seconds after its start: (seconds it
    took to exit, its output)."""
    path = _resolve(env, 'robot_plant')
    proc = subprocess.Popen([str(path), '--ros-args', '-r', f'__node:=rp_{os.getpid()}',
                             *extra], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, cwd='/')
    try:
        time.sleep(after)  # the moment of the Ctrl-C, not a synchronisation
        assert proc.poll() is None, proc.stdout.read() if proc.stdout else ''
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60.0)
        return time.monotonic() - t0, proc.stdout.read() if proc.stdout else ''
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.slow
@pytest.mark.parametrize('after', [1.0, 4.0, 8.0])
def test_robot_plant_of_a_fresh_install_stops_within_a_second_of_ctrl_c(colcon_install, after):
    _, env = colcon_install
    took, out = _interrupted(env, after)
    assert took < 1.0, f'Ctrl-C at {after} s: exited {took:.2f} s later\n{out[-2000:]}'
    assert 'compiling the numba kernels' not in out


@pytest.mark.slow
@pytest.mark.parametrize('after', [1.0, 4.0, 8.0])
def test_a_node_that_must_compile_says_so_and_ctrl_c_stops_it_at_once(
        colcon_install, after, tmp_path):
    """With an empty numba cache a paced plant (it starts at once) compiles its kernel while
    it is built (10-90 s here): one line says so, and Ctrl-C ends it at once."""
    _, env = colcon_install
    took, out = _interrupted(dict(env, NUMBA_CACHE_DIR=str(tmp_path / 'empty')), after,
                             ['-p', 'lockstep:=false'])
    assert took < 1.0, f'Ctrl-C at {after} s: exited {took:.2f} s later\n{out[-2000:]}'
    if after >= 4.0:
        notice = [ln for ln in out.splitlines() if 'compiling the numba kernels' in ln]
        assert len(notice) == 1, out[-2000:]
        assert notice[0].startswith('robot_plant: ')
