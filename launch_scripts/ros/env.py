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

The venv's ``fsw_cell_env.pth`` also points numba's on-disk cache at ``<venv>/var/cache/numba``
(``NUMBA_CACHE_DIR``, unless set): reinstalling the package replaces its directory, and with
it a cache kept next to the sources, so the compiled plant kernels would be compiled again
after every install.
"""

from __future__ import annotations

import os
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


def apply_defaults() -> None:
    """Set ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, extend ``AMENT_PREFIX_PATH`` and pin the
    OpenBLAS kernels (:func:`blas_coretype`; see the module docstring).

    Must run before ``rclpy.init`` (the RMW reads the discovery range when a context starts).
    """
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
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
