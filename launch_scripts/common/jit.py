"""The compiled kernels' decorator, their shared cache, and parameter records for them (numba).

Every compiled function of the cell is decorated with :func:`kernel`: ``numba.njit`` with
``cache=True``, ``error_model='numpy'`` and never ``fastmath`` (IEEE operations in the order
written, no contraction into fused multiply-adds). With ``NUMBA_DISABLE_JIT=1`` the same
functions run as plain Python.

**The cache is keyed on the content of every kernel module.** numba's own cache checks the
file a function is defined in, not the files of the functions it calls: a kernel that calls a
helper of another module would keep its stale machine code when only the helper changes. Here
every kernel function is cached under ``<numba cache dir>/fsw_cell/<digest>``, ``digest`` the
SHA-256 of the content of every kernel module (the files named ``*_kernel.py`` in the
project's packages, and this file): an edit to any of them recompiles every kernel that is
called afterwards, and the path depends on the content only, not on where the files are, so
the source tree and an install of the same sources share one compiled cache (a fresh clone
compiles once). numba selects the locator through its ``CACHE_LOCATOR_CLASSES`` setting
(:class:`KernelCacheLocator` first, numba's own locators after it for any other function).

A kernel module imports numpy, numba, ``math``, this module and other kernel modules only:
nothing of the project's Python, so no import circle can close through a kernel. Kernels read
their parameters by name from records (``launch_scripts.common.paramspec.record``).

This module is pure: numba.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path
from typing import Any, Callable, cast, TypeVar

import numba
from numba.core import config as _numba_config
import numpy as np

_F = TypeVar('_F', bound=Callable[..., Any])
# numba's settings (module attributes it sets from the environment at import).
numba_config: Any = _numba_config

#: The project's root (the source tree, or the site-packages of an install).
ROOT = Path(__file__).resolve().parents[2]
#: The packages whose ``*_kernel.py`` files are kernel modules.
KERNEL_PACKAGES = ('fsw_robot_sim', 'fsw_process_model', 'fsw_force_controller', 'launch_scripts')
_LOCATOR = f'{__name__}.KernelCacheLocator'
# numba's own locators, in numba's order, for every function that is not a kernel's.
_NUMBA_LOCATORS = ('UserProvidedCacheLocator', 'InTreeCacheLocator', 'UserWideCacheLocator',
                   'IPythonCacheLocator', 'ZipCacheLocator')


@functools.cache
def kernel_files() -> tuple[Path, ...]:
    """The kernel modules (``*_kernel.py`` of :data:`KERNEL_PACKAGES`, and this file), sorted."""
    found = {Path(__file__).resolve()}
    for pkg in KERNEL_PACKAGES:
        found.update(p.resolve() for p in (ROOT / pkg).rglob('*_kernel.py'))
    return tuple(sorted(found))


@functools.cache
def content_digest() -> str:
    """SHA-256 (hex) over the relative path and content of every kernel module."""
    h = hashlib.sha256()
    for path in kernel_files():
        h.update(path.relative_to(ROOT).as_posix().encode() + b'\0')
        h.update(path.read_bytes() + b'\0')
    return h.hexdigest()


def cache_dir() -> Path:
    """Where the kernels are cached: ``<numba cache dir>/fsw_cell/<digest, 16 hex digits>``
    (numba's ``NUMBA_CACHE_DIR``, else ``__pycache__`` beside this module)."""
    base = Path(numba_config.CACHE_DIR) if numba_config.CACHE_DIR else (
        Path(__file__).resolve().parent / '__pycache__')
    return base / 'fsw_cell' / content_digest()[:16]


class KernelCacheLocator:
    """numba cache locator of the kernel functions (see the module docstring).

    numba calls :meth:`from_function` for every cached function; it answers None for a
    function that is not in a kernel module, so numba's next locator takes it.
    """

    def __init__(self, py_func: Any) -> None:
        self._lineno = py_func.__code__.co_firstlineno
        self._path = cache_dir()

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> KernelCacheLocator | None:
        """The locator of ``py_func`` when ``py_file`` is a kernel module, else None."""
        try:
            path = Path(py_file).resolve()
        except OSError:
            return None
        if path not in kernel_files():
            return None
        self = cls(py_func)
        try:
            self.ensure_cache_path()
        except OSError:
            return None
        return self

    def ensure_cache_path(self) -> None:
        """Create the cache directory (numba's check that it is writable included)."""
        self._path.mkdir(parents=True, exist_ok=True)
        if not os.access(self._path, os.W_OK):
            raise OSError(f'{self._path} is not writable')

    def get_cache_path(self) -> str:
        """The cache directory."""
        return str(self._path)

    def get_source_stamp(self) -> str:
        """The content digest of every kernel module (any edit makes the cache stale)."""
        return content_digest()

    def get_disambiguator(self) -> str:
        """The function's first line (as numba's own locators)."""
        return str(self._lineno)


def _use_kernel_locator() -> None:
    current = numba_config.CACHE_LOCATOR_CLASSES
    if _LOCATOR not in current.split(','):
        rest = current.split(',') if current else list(_NUMBA_LOCATORS)
        numba_config.CACHE_LOCATOR_CLASSES = ','.join([_LOCATOR] + rest)


def kernel(f: _F) -> _F:
    """``numba.njit(cache=True, error_model='numpy')`` cached by :class:`KernelCacheLocator`."""
    _use_kernel_locator()   # read by numba when it creates the function's cache, just below
    return cast(_F, numba.njit(cache=True, error_model='numpy')(f))


if numba_config.DISABLE_JIT:
    def new_record(dtype: Any) -> Any:
        """A one-element array of the structured ``dtype`` for a kernel to fill (zeros, the
        recarray view as :func:`records` gives it)."""
        return np.zeros(1, dtype).view(np.recarray)
else:
    @kernel
    def new_record(dtype: Any) -> Any:
        """A one-element array of the structured ``dtype`` for a kernel to fill (allocated
        by the kernel, cheaper than numpy's allocation of a structured array from Python)."""
        return np.empty(1, dtype)


def field_slices(dtype: Any) -> dict[str, slice]:
    """Name → slice of each float64 field of a structured, aligned ``dtype`` in its record's
    float64 view (``rec.view(np.float64)[slices['q']]``: one view of the record, then a slice
    per field, the fastest way to hand a record's fields to Python)."""
    out = {}
    for name in dtype.names:
        sub, offset = dtype.fields[name][:2]
        if sub.base == np.float64 and offset % 8 == 0:
            n = int(np.prod(sub.shape)) if sub.shape else 1
            out[name] = slice(offset // 8, offset // 8 + n)
    return out


def records(a: Any) -> Any:
    """A structured array as the kernels take it: itself, or with ``NUMBA_DISABLE_JIT=1`` its
    ``numpy.recarray`` view (plain Python reads ``P[0].pin_force`` from a recarray only;
    compiled code reads it from the array, and takes a plain array faster)."""
    return a.view(np.recarray) if numba_config.DISABLE_JIT else a
