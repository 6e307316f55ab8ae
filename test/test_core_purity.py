"""Pure cores (STYLE.md): every core module imports without pulling in rclpy.

The set of non-core modules is the one setup.cfg type-checks without the strict flags (the
modules that touch rclpy), so the two checks cannot drift apart; a new core module joins this
test by existing.
"""

from __future__ import annotations

import configparser
from pathlib import Path
import re
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ('fsw_robot_sim', 'fsw_process_model', 'fsw_force_controller', 'launch_scripts')


def _not_core() -> re.Pattern[str]:
    """Module-name pattern of setup.cfg's non-strict mypy section."""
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


def test_there_are_core_modules_to_check():
    mods = _core_modules()
    assert 'launch_scripts.common.paramspec' in mods and 'fsw_robot_sim.frames' in mods
    assert not any(m.endswith('_node') for m in mods)


@pytest.mark.parametrize('module', _core_modules())
def test_core_module_does_not_import_rclpy(module):
    code = (f'import sys, importlib; importlib.import_module({module!r}); '
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'rosidl_runtime_py', 'std_msgs', 'geometry_msgs', 'sensor_msgs')); "
            'print(bad)')
    out = subprocess.run([sys.executable, '-c', code], cwd=REPO, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == '[]', f'{module} imports {out.stdout.strip()}'
