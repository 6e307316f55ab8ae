"""The bag side of the topic catalogue: types, offered QoS, stamps, the Jazzy typestore.

Which topics exist (type, QoS kind) is the graph description's; this module turns a QoS kind
into the offered QoS profile a rosbag2 bag stores, reads the stamp at the start of a CDR
payload, and holds the rosbags typestore of ROS 2 Jazzy. It does not import rclpy.
"""

from __future__ import annotations

import struct

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime
from rosbags.typesys import get_typestore, Stores

from launch_scripts.common.errors import BagError

# Topic -> (type, QoS kind): the recorder records these by default; the player and the tests
# use the same table.
TOPICS: dict[str, tuple[str, str]] = {
    '/clock': ('rosgraph_msgs/msg/Clock', 'sensor'),  # robot_plant offers it reliable
    '/joint_command': ('sensor_msgs/msg/JointState', 'sensor'),
    '/joint_states': ('sensor_msgs/msg/JointState', 'sensor'),
    '/motor_states': ('sensor_msgs/msg/JointState', 'sensor'),
    '/tcp_pose': ('geometry_msgs/msg/PoseStamped', 'sensor'),
    '/tcp_twist': ('geometry_msgs/msg/TwistStamped', 'sensor'),
    '/tcp_pose_nominal': ('geometry_msgs/msg/PoseStamped', 'sensor'),
    '/tcp_pose_programmed': ('geometry_msgs/msg/PoseStamped', 'sensor'),
    '/fsw/wrench': ('geometry_msgs/msg/WrenchStamped', 'sensor'),
    '/fsw/contact_jacobian': ('std_msgs/msg/Float64MultiArray', 'sensor'),
    '/fsw/plunge_depth': ('std_msgs/msg/Float64', 'sensor'),
    '/fsw/plunge_depth_nominal': ('std_msgs/msg/Float64', 'sensor'),
    '/fsw/plunge_depth_compensated': ('std_msgs/msg/Float64', 'sensor'),
    '/fsw/phase': ('std_msgs/msg/String', 'event'),
    '/fsw/fault': ('std_msgs/msg/String', 'event'),
    '/fsw/tool_temperature': ('sensor_msgs/msg/Temperature', 'sensor'),
    '/fsw/spindle_speed': ('std_msgs/msg/Float64', 'event'),
    '/fsw/force_control_enable': ('std_msgs/msg/Bool', 'event'),
    '/ft_sensor/wrench': ('geometry_msgs/msg/WrenchStamped', 'sensor'),
    '/fsw/force_reference': ('std_msgs/msg/Float64', 'event'),
    '/rsi/correction': ('geometry_msgs/msg/Vector3Stamped', 'sensor'),
    '/force_controller/state': ('std_msgs/msg/String', 'sensor'),
    # Visualisation: the URDF once (reliable, transient local), the static TF tree once (all
    # static transforms in one message: depth 1), the link-side TF tree and the cell markers.
    '/robot_description': ('std_msgs/msg/String', 'event'),
    '/tf_static': ('tf2_msgs/msg/TFMessage', 'event'),
    '/tf': ('tf2_msgs/msg/TFMessage', 'sensor'),
    '/cell/markers': ('visualization_msgs/msg/MarkerArray', 'sensor'),
}

# Types whose CDR payload starts with a std_msgs/Header or a builtin Time (sec, nanosec).
STAMPED_TYPES = frozenset({
    'rosgraph_msgs/msg/Clock', 'sensor_msgs/msg/JointState', 'geometry_msgs/msg/PoseStamped',
    'geometry_msgs/msg/TwistStamped', 'geometry_msgs/msg/WrenchStamped',
    'geometry_msgs/msg/Vector3Stamped', 'sensor_msgs/msg/Temperature',
})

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
