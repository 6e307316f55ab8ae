"""Pure cores: every core module imports without pulling in rclpy, and the cores of the three
packages use only the common layer of launch_scripts.

The set of non-core modules is the one setup.cfg type-checks without the strict flags (the
modules that touch rclpy), so the two checks cannot drift apart; a new core module joins this
test by existing. The layer rule (the modules of fsw_robot_sim, fsw_process_model,
fsw_force_controller and launch_scripts.common may import ``launch_scripts.common.*`` but never
``launch_scripts.graph``, ``.runners``, ``.ros``, ``.bags`` or ``.app``) is checked twice: on
every import statement of the module's source, those inside functions included, and on what
importing the module actually loads. The whole layer order is setup.cfg's import-linter
contract (``make lint``, ``test/test_import_layers.py``).
"""

from __future__ import annotations

import ast
import configparser
from functools import lru_cache
import json
import os
from pathlib import Path
import re
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ('fsw_robot_sim', 'fsw_process_model', 'fsw_force_controller', 'launch_scripts')
CORE_PACKAGES = ('fsw_robot_sim', 'fsw_process_model', 'fsw_force_controller')
ROS = ('rclpy', 'rosidl_runtime_py', 'std_msgs', 'geometry_msgs', 'sensor_msgs')
UPPER_LAYERS = ('launch_scripts.graph', 'launch_scripts.runners', 'launch_scripts.ros',
                'launch_scripts.bags', 'launch_scripts.app')


def _not_core() -> re.Pattern[str]:
    """Module-name pattern of setup.cfg's non-strict mypy section (the modules that touch
    rclpy)."""
    cfg = configparser.ConfigParser()
    cfg.read(REPO / 'setup.cfg')
    for section in cfg.sections():
        if section.startswith('mypy-') and cfg[section].get('disallow_untyped_defs') == 'False':
            names = section.removeprefix('mypy-').split(',')
            return re.compile('|'.join(re.escape(n).replace(r'\*', '.*') + '$' for n in names))
    raise AssertionError('setup.cfg has no non-strict mypy section')


def _core_modules() -> list[str]:
    not_core = _not_core()
    out = []
    for pkg in PACKAGES:
        for path in sorted((REPO / pkg).rglob('*.py')):
            mod = path.relative_to(REPO).as_posix()[:-3].replace('/', '.')
            mod = mod.removesuffix('.__init__')
            if not not_core.match(mod):
                out.append(mod)
    return out


def _layered_modules() -> list[str]:
    """The core modules the layer rule applies to."""
    return [m for m in _core_modules()
            if m.split('.')[0] in CORE_PACKAGES
            or m == 'launch_scripts.common' or m.startswith('launch_scripts.common.')]


def _source(module: str) -> Path:
    path = REPO / Path(*module.split('.'))
    return path / '__init__.py' if path.is_dir() else path.with_suffix('.py')


def _imported_names(module: str) -> list[tuple[int, str]]:
    """``(line, module name)`` of every import statement in the module's source, anywhere."""
    path = _source(module)
    package = module if path.name == '__init__.py' else module.rpartition('.')[0]
    return _imports_in(path, package)


def _imports_in(path: Path, package: str) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                parts = package.split('.')
                parent = '.'.join(parts[:len(parts) - node.level + 1])
                base = f'{parent}.{base}' if base else parent
            out += [(node.lineno, base)] + [(node.lineno, f'{base}.{a.name}')
                                            for a in node.names]
    return out


def _in(name: str, roots: tuple[str, ...]) -> bool:
    return any(name == r or name.startswith(r + '.') for r in roots)


# Run in one interpreter: the heavy third-party imports once, then each module imported alone in
# a forked child that reports what the import loaded (one interpreter per module took minutes).
_PROBE = '''
import importlib, json, os, sys
import numpy, scipy.linalg, scipy.signal, yaml
import numba, pinocchio
ros, up = json.loads(sys.argv[1]), json.loads(sys.argv[2])
inside = lambda m, roots: any(m == r or m.startswith(r + '.') for r in roots)
for module in sys.argv[3:]:
    sys.stdout.flush()
    pid = os.fork()
    if pid == 0:
        try:
            importlib.import_module(module)
            res = {'ros': sorted(m for m in sys.modules if inside(m, ros)),
                   'layers': sorted(m for m in sys.modules if inside(m, up))}
        except BaseException as exc:
            res = {'error': f'{type(exc).__name__}: {exc}'}
        print(json.dumps({'module': module, **res}), flush=True)
        os._exit(0)
    os.waitpid(pid, 0)
'''


@lru_cache(maxsize=None)
def _all_loaded() -> dict[str, dict[str, list[str]]]:
    """Per core module, the ROS and upper-layer modules in ``sys.modules`` after importing it
    into an interpreter that has imported no project module."""
    env = {**os.environ, 'OPENBLAS_NUM_THREADS': '1'}
    out = subprocess.run([sys.executable, '-c', _PROBE, json.dumps(ROS), json.dumps(UPPER_LAYERS),
                          *_core_modules()], cwd=REPO, capture_output=True, text=True,
                         timeout=300, env=env)
    assert out.returncode == 0, out.stderr
    rows = [json.loads(line) for line in out.stdout.splitlines() if line.startswith('{')]
    return {r.pop('module'): r for r in rows}


def _loaded(module: str) -> dict[str, list[str]]:
    res = _all_loaded()[module]
    assert 'error' not in res, f'importing {module}: {res.get("error")}'
    return res


def test_there_are_core_modules_to_check():
    mods = _core_modules()
    assert 'launch_scripts.common.paramspec' in mods and 'fsw_robot_sim.frames' in mods
    assert not any(m.endswith('_node') for m in mods)
    layered = _layered_modules()
    for m in ('fsw_robot_sim.simplify', 'fsw_robot_sim.simplify.reporting',
              'fsw_force_controller.design', 'fsw_force_controller.verify',
              'launch_scripts.common.paramspec'):
        assert m in layered
    assert not any(m.startswith(UPPER_LAYERS) for m in layered)


def test_the_source_check_finds_imports_inside_functions_and_relative_ones(tmp_path):
    src = tmp_path / 'probe.py'
    src.write_text('import numpy\n\n\ndef f():\n    from launch_scripts.graph.scenario import '
                   'load_scenario\n\n\nclass C:\n    def g(self):\n        from ..ros import '
                   'node\n')
    names = _imports_in(src, 'launch_scripts.common')
    assert (1, 'numpy') in names
    assert (5, 'launch_scripts.graph.scenario') in names
    assert (10, 'launch_scripts.ros.node') in names
    assert [line for line, n in names if _in(n, UPPER_LAYERS)] == [5, 5, 10, 10]


@pytest.mark.parametrize('module', _core_modules())
def test_core_module_does_not_import_rclpy(module):
    assert _loaded(module)['ros'] == [], f'{module} imports {_loaded(module)["ros"]}'


@pytest.mark.parametrize('module', _layered_modules())
def test_core_module_source_imports_only_the_common_layer_of_launch_scripts(module):
    bad = [f'line {line}: {name}' for line, name in _imported_names(module)
           if _in(name, UPPER_LAYERS) or _in(name, ROS)]
    assert bad == [], f'{module} ({_source(module).relative_to(REPO)}) imports {bad}'


@pytest.mark.parametrize('module', _layered_modules())
def test_core_module_loads_only_the_common_layer_of_launch_scripts(module):
    assert _loaded(module)['layers'] == [], f'{module} loads {_loaded(module)["layers"]}'
