"""Cheap construction and ``replace`` of the frozen state dataclasses the cores return each step.

A frozen dataclass's generated ``__init__`` sets every field with ``object.__setattr__``, and
``dataclasses.replace`` goes through it after collecting the fields: ~5-10 µs for the states
of the trajectory generator and the force controller, which are rebuilt every 4 ms. For a
dataclass without ``__post_init__``, ``InitVar`` or ``init=False`` fields, writing the instance
``__dict__`` directly gives the same object (test_frozen.py compares them field by field).

This module is pure: it imports neither rclpy nor message types.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

_T = TypeVar('_T')
_FIELDS: dict[type, frozenset[str] | None] = {}


def _plain(cls: type) -> frozenset[str] | None:
    """The field names of ``cls`` if it is a dataclass whose ``__init__`` only stores its
    fields (no ``__post_init__``, no ``__slots__``, every field ``init``), else None."""
    if cls in _FIELDS:
        return _FIELDS[cls]
    names = None
    if (dataclasses.is_dataclass(cls) and not hasattr(cls, '__post_init__')
            and not hasattr(cls, '__slots__')
            and all(f.init for f in dataclasses.fields(cls))):
        names = frozenset(f.name for f in dataclasses.fields(cls))
    _FIELDS[cls] = names
    return names


def frozen_new(cls: type[_T], values: dict[str, Any]) -> _T:
    """``cls(**values)`` with every field given (falls back to ``cls(**values)``, which also
    raises the usual ``TypeError`` for a missing or unknown field)."""
    names = _plain(cls)
    if names is None or values.keys() != names:
        return cls(**values)
    obj: _T = object.__new__(cls)
    obj.__dict__.update(values)
    return obj


def frozen_replace(obj: _T, **changes: Any) -> _T:
    """``dataclasses.replace(obj, **changes)`` (falls back to it for other classes)."""
    cls = type(obj)
    if _plain(cls) is None or not changes.keys() <= obj.__dict__.keys():
        return dataclasses.replace(obj, **changes)  # type: ignore[type-var]
    new: _T = object.__new__(cls)
    d = new.__dict__
    d.update(obj.__dict__)
    d.update(changes)
    return new
