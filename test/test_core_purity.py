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


def test_no_core_module_imports_rclpy_or_message_types():
    # One interpreter imports the core modules one by one and names the first that brings in
    # rclpy or a message package (a process per module would cost ~2 s each).
    code = ('import sys, importlib\n'
            f'for m in {_core_modules()!r}:\n'
            '    importlib.import_module(m)\n'
            "    bad = sorted(x for x in sys.modules if x.split('.')[0] in ('rclpy', "
            "'rosidl_runtime_py', 'std_msgs', 'geometry_msgs', 'sensor_msgs'))\n"
            '    if bad:\n'
            "        print(m, 'imports', bad)\n"
            '        break\n')
    out = subprocess.run([sys.executable, '-c', code], cwd=REPO, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ''
