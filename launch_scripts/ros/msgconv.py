"""Small message <-> number conversions shared by the nodes (no physics here).

Stamps travel as integer nanoseconds of sim time (``_ns``); cores receive ``t = ns * 1e-9``.
Validation follows DESIGN.md §9: a bad message raises :class:`BadMessage` naming what was
wrong; the node drops it, counts it and logs with a throttle.
"""

from __future__ import annotations

from typing import Sequence

from builtin_interfaces.msg import Time
import numpy as np
from numpy.typing import NDArray

JOINT_NAMES = ('a1', 'a2', 'a3', 'a4', 'a5', 'a6')
# What robot_plant publishes (its node builds its publishers from this; the live runner counts
# their subscriptions before it starts the plant).
PLANT_OUTPUTS = ('/clock', '/joint_states', '/motor_states', '/tcp_pose', '/tcp_pose_nominal',
                 '/tcp_twist', '/ft_sensor/wrench')


class BadMessage(ValueError):
    """A received message was refused (NaN/inf, wrong names, wrong length, ...)."""


def ns_to_msg(ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time."""
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def msg_to_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def finite_array(values: Sequence[float], *, what: str, n: int | None = None
                 ) -> NDArray[np.float64]:
    """Return ``values`` as a float64 array, refusing NaN/inf and (optionally) a wrong length."""
    arr = np.asarray(values, dtype=np.float64)
    if n is not None and arr.shape != (n,):
        raise BadMessage(f'{what}: expected {n} values, got {arr.size}')
    if not np.all(np.isfinite(arr)):
        raise BadMessage(f'{what}: contains NaN or inf: {arr.tolist()}')
    return arr


def joint_vectors(names: Sequence[str], fields: dict[str, Sequence[float]], *, what: str,
                  required: Sequence[str]) -> dict[str, NDArray[np.float64]]:
    """Check a JointState-like message (names a1..a6 in order) and return its vectors.

    Parameters
    ----------
    names : sequence of str
        The message's joint names; must be exactly ``a1`` ... ``a6``.
    fields : dict
        Field name -> values (``position``, ``velocity``, ``effort``).
    what : str
        Topic name for the error text.
    required : sequence of str
        Fields that must hold six finite values; others may be empty.
    """
    if tuple(names) != JOINT_NAMES:
        raise BadMessage(f'{what}: joint names {list(names)} are not {list(JOINT_NAMES)}')
    out = {}
    for key, values in fields.items():
        if key in required or len(values):
            out[key] = finite_array(values, what=f'{what}.{key}', n=len(JOINT_NAMES))
    return out


def msg_class(msgtype: str) -> type:
    """Message class of a ROS type name such as ``sensor_msgs/msg/JointState``."""
    import importlib
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
