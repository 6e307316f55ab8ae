"""The bag side of the topic catalogue: types, offered QoS, stamps, the Jazzy typestore.

Which topics exist (type, QoS kind) is the graph description's
(``launch_scripts.graph.description``); this module turns a QoS kind
into the offered QoS profile a rosbag2 bag stores, reads the stamp at the start of a CDR
payload, and holds the rosbags typestore of ROS 2 Jazzy. It does not import rclpy.
"""

from __future__ import annotations

import struct

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime
from rosbags.typesys import get_typestore, Stores

from launch_scripts.common.errors import BagError
from launch_scripts.graph.description import CELL, Graph, STAMPED_TYPES


def topics_of(graph: Graph) -> dict[str, tuple[str, str]]:
    """Topic -> (type, QoS kind) of every topic of ``graph``, in catalogue order."""
    return {t.name: (t.msgtype, t.qos) for t in graph.topics}


#: The cell's topics: the recorder records these by default; the player and the tests use them.
TOPICS: dict[str, tuple[str, str]] = topics_of(CELL)

_ZERO = QosTime(sec=0, nsec=0)
_INFINITE = QosTime(sec=2147483647, nsec=4294967295)


def qos_of(kind: str) -> Qos:
    """rosbags Qos equal to ``launch_scripts.ros.qos`` of that kind (offered QoS in metadata)."""
    reliable = QosReliability.BEST_EFFORT if kind == 'clock' else QosReliability.RELIABLE
    durable = QosDurability.TRANSIENT_LOCAL if kind == 'event' else QosDurability.VOLATILE
    depth = 100 if kind == 'sensor' else 1
    return Qos(history=QosHistory.KEEP_LAST, depth=depth, reliability=reliable,
               durability=durable, deadline=_INFINITE, lifespan=_INFINITE,
               liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=_INFINITE,
               avoid_ros_namespace_conventions=False)


def header_stamp_ns(raw: bytes) -> int:
    """Stamp [ns] of a CDR message whose first field is a Header or a Time."""
    if len(raw) < 12:
        raise BagError('<message>', 0, 'too short to hold a stamp')
    little = raw[1] == 1  # encapsulation id 0x0001 = CDR little endian
    sec, nsec = struct.unpack_from('<iI' if little else '>iI', raw, 4)
    return int(sec) * 1_000_000_000 + int(nsec)


TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


__all__ = ['header_stamp_ns', 'qos_of', 'STAMPED_TYPES', 'topics_of', 'TOPICS', 'TYPESTORE']
