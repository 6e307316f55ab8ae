"""Environment defaults applied by every executable, the test harness and the Makefile.

ROS discovery must never leave loopback on these machines, and the ament index must contain the
prefix this package is installed in. Values already set are left alone.

Numerical reproducibility across machines: OpenBLAS (numpy's and scipy's) picks its kernels by
CPU model at load time, and kernels of different instruction sets (e.g. Haswell AVX2 and
SkylakeX AVX-512) round differently in the last bits; the robust controller design goes through
LAPACK, so a bag would depend on the machine that wrote it. On every x86-64 CPU with AVX2 and FMA
the Haswell kernels are pinned (``OPENBLAS_CORETYPE=Haswell``), which makes runs bit-identical
across such machines. It must be set before numpy loads OpenBLAS: the venv's
``fsw_cell_env.pth`` does it at interpreter start (the same rule, inline; a test compares them);
:func:`apply_defaults` does it for child processes. Set ``OPENBLAS_CORETYPE`` yourself to choose
otherwise.

OpenBLAS runs one thread per process (``OPENBLAS_NUM_THREADS=1``, unless set): the cell's
matrices are 6 x 6 to a few dozen rows, below OpenBLAS's own threading threshold, so its pool
only idles, and a process with no thread but its own may fork its live node processes
(``launch_scripts.runners.forked``). The ``.pth`` file sets it at interpreter start, before
numpy loads OpenBLAS, and :func:`apply_defaults` for child processes.

The venv's ``fsw_cell_env.pth`` also points numba's on-disk cache at ``<venv>/var/cache/numba``
(``NUMBA_CACHE_DIR``, unless set): reinstalling the package replaces its directory, and with
it a cache kept next to the sources, so the compiled plant kernels would be compiled again
after every install.

The ROS graph accepts participants of this host only: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
limits whom a participant announces itself to, not who may join (its UDP sockets would listen on
every address of the machine, and a participant elsewhere that names this host in
``ROS_STATIC_PEERS`` would join). So the Fast DDS profile ``config/dds/localhost_only.xml``
(installed to ``share/fsw_cell/config/dds``) restricts the transports to UDP on 127.0.0.1 (plus
the shared memory rmw_fastrtps adds): :func:`restrict_transports` names it in
``FASTRTPS_DEFAULT_PROFILES_FILE`` and ``FASTDDS_DEFAULT_PROFILES_FILE`` (Fast DDS 2 and 3) for
this process and its children, and the venv's ``fsw_cell_env.pth`` does the same at interpreter
start (the same rule; a test compares them). ``FSW_CELL_ROS_NETWORK=1`` (or ``true``, ``yes``,
``on``) is the switch for a graph on your network: the profile is left out (and removed when a
parent process put it there). A profiles file of your own (either variable set to another file)
is left alone, and its transports are then yours.
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import sys
import threading
from typing import Any


def blas_coretype() -> str | None:
    """The OpenBLAS core type to pin on this machine: ``'Haswell'`` on x86-64 with AVX2 and FMA,
    else None (other CPUs keep OpenBLAS's own choice)."""
    if os.uname().machine != 'x86_64':
        return None
    try:
        with open('/proc/cpuinfo') as f:
            flags = next((line for line in f if line.startswith('flags')), '')
    except OSError:
        return None
    words = set(flags.split())
    return 'Haswell' if {'avx2', 'fma'} <= words else None


#: The switch that puts the ROS graph on the network (the transport restriction left out).
NETWORK_SWITCH = 'FSW_CELL_ROS_NETWORK'
#: The Fast DDS profile of the restriction, relative to the package's ``config/``.
PROFILE = 'dds/localhost_only.xml'
#: Where Fast DDS looks for a profiles file: Fast DDS 2 (ROS 2 Jazzy) and Fast DDS 3.
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
_ON = ('1', 'true', 'yes', 'on')


def network_switch_on() -> bool:
    """Whether ``FSW_CELL_ROS_NETWORK`` asks for the graph on the network."""
    return os.environ.get(NETWORK_SWITCH, '').strip().lower() in _ON


def restrict_transports() -> str | None:
    """Name the loopback-only Fast DDS profile in ``FASTRTPS_DEFAULT_PROFILES_FILE`` and
    ``FASTDDS_DEFAULT_PROFILES_FILE`` (see the module docstring); returns its path, or None when
    the switch is on or a profiles file of the user's own is set.

    Raises
    ------
    RuntimeError
        When the profile is not installed (the graph would be open to the network).
    """
    ours = Path(PROFILE).name
    mine = [v for v in PROFILE_VARIABLES if Path(os.environ.get(v, '')).name == ours]
    if network_switch_on():
        for v in mine:
            del os.environ[v]
        return None
    if any(os.environ.get(v) for v in PROFILE_VARIABLES if v not in mine):
        return None
    if mine:
        path = os.environ[mine[0]]
    else:
        from launch_scripts.common.paramspec import config_file
        try:
            path = str(config_file(PROFILE))
        except FileNotFoundError:
            raise RuntimeError(f'the Fast DDS profile {PROFILE} that keeps the ROS graph on this '
                               f'host is not installed (reinstall the package, or set '
                               f'{NETWORK_SWITCH}=1 for a graph on the network)') from None
    for v in PROFILE_VARIABLES:
        os.environ[v] = path
    return path


def apply_defaults() -> None:
    """Set ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, restrict the DDS transports to this
    host (:func:`restrict_transports`), extend ``AMENT_PREFIX_PATH``, pin the OpenBLAS
    kernels (:func:`blas_coretype`) and its threads to one (see the module docstring).

    Must run before ``rclpy.init`` (the RMW reads the discovery range and Fast DDS its profiles
    file when a context starts).

    Raises
    ------
    RuntimeError
        When the transport profile is not installed.
    """
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
    restrict_transports()
    core = blas_coretype()
    if core is not None:
        os.environ.setdefault('OPENBLAS_CORETYPE', core)
    paths = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if sys.prefix not in paths:
        paths.append(sys.prefix)
    os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join(paths)


PARENT_ENV = 'FSW_CELL_PARENT_PID'


def die_with_parent() -> None:
    """Started by a runner (``FSW_CELL_PARENT_PID`` in the environment): ask the kernel to send
    SIGTERM when the parent dies (Linux ``PR_SET_PDEATHSIG``), so no node process outlives a
    killed ``fsw-cell``; exit at once if the parent is gone already. A no-op elsewhere."""
    want = os.environ.get(PARENT_ENV)
    if not want:
        return
    if sys.platform.startswith('linux'):
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    if str(os.getppid()) != want:
        sys.exit(1)


class StopFlag:
    """SIGINT/SIGTERM set a flag that the run loop polls between steps (a KeyboardInterrupt
    raised inside the executor's C++ code would not be catchable cleanly). Restores the previous
    handlers on exit.

    Python delivers signals to the main thread only, and only there can handlers be installed:
    in another thread (a run executed by a task scheduler's worker thread, e.g. a sweep on Dask)
    no handler is installed and the flag stays down; the process that owns the main thread
    decides what a signal stops."""

    def __init__(self) -> None:
        self.stopped = False
        self._old: dict[int, Any] = {}

    def __enter__(self) -> 'StopFlag':
        if threading.current_thread() is not threading.main_thread():
            return self
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._set)
        return self

    def _set(self, *_: Any) -> None:
        self.stopped = True

    def __exit__(self, *exc: Any) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
