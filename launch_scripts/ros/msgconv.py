"""Small rclpy message helpers: stamps as integer nanoseconds, message classes by type name.

Stamps travel as integer nanoseconds of sim time (``_ns``); cores receive ``t = ns * 1e-9``.
The cell's nodes do not build message objects (``launch_scripts.common.codec``); these
helpers are for tools and tests that do.
"""

from __future__ import annotations

import importlib

from builtin_interfaces.msg import Time


def ns_to_msg(ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time."""
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def msg_to_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def msg_class(msgtype: str) -> type:
    """Message (or service) class of a ROS type name such as ``sensor_msgs/msg/JointState``."""
    pkg, kind, name = msgtype.split('/')
    found: type = getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    return found
