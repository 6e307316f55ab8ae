"""Resolve an executable the way ``ros2 run <package> <executable>`` does.

ros2run looks the package up in the ament index (``AMENT_PREFIX_PATH``) and runs the file named
exactly ``<executable>`` under ``<prefix>/lib/<package>/``. Without a ROS CLI here, the live
runner and the tests use this function, so the layout they exercise is the one ``ros2 run``
needs after ``colcon build``.
"""

from __future__ import annotations

import os
from pathlib import Path

from ament_index_python.packages import get_package_prefix, PackageNotFoundError

PACKAGE = 'fsw_cell'


def list_executables(package: str = PACKAGE) -> list[str]:
    """Executable files under ``<prefix>/lib/<package>/`` of the first prefix holding it."""
    lib = Path(get_package_prefix(package)) / 'lib' / package
    if not lib.is_dir():
        return []
    return sorted(p.name for p in lib.iterdir() if p.is_file() and os.access(p, os.X_OK))


def find_executable(executable: str, package: str = PACKAGE) -> Path:
    """Path of ``executable`` of ``package``, exactly as ros2run resolves it.

    Raises
    ------
    FileNotFoundError
        When the package is not on ``AMENT_PREFIX_PATH`` or has no such executable (the message
        lists the ones it has).
    """
    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError:
        raise FileNotFoundError(
            f"package '{package}' not found on AMENT_PREFIX_PATH="
            f"{os.environ.get('AMENT_PREFIX_PATH', '')!r} (build it with colcon and source "
            'install/setup.bash)') from None
    path = prefix / 'lib' / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        have = ', '.join(list_executables(package)) or 'none'
        raise FileNotFoundError(f"no executable '{executable}' in {path.parent} (found: {have})")
    return path
