"""tf2_msgs built from source (make install): rclpy publishes and receives TFMessage over
rmw_fastrtps_cpp in one process, and rosbags' Jazzy typestore reads the same bytes."""

from __future__ import annotations

import time

from geometry_msgs.msg import TransformStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from tf2_msgs.msg import TFMessage

from fsw_process_model.params import ProcessParams
from fsw_process_model.workpiece import X_WP
from fsw_robot_sim import tf_tree as tft
from fsw_robot_sim.description import load_robot_params, WELD_POSTURE_Q
from launch_scripts.bags.catalogue import TYPESTORE
from launch_scripts.common import cdr
from launch_scripts.ros import qos


def _spin_until(executor, done, timeout=10.0):
    end = time.monotonic() + timeout  # a bound on waiting, not a speed assertion
    while not done() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    return done()


def _tree():
    return tft.tf_tree(load_robot_params(), X_WP(ProcessParams()))


def test_rclpy_publishes_tfmessage_another_node_receives_it_and_rosbags_reads_the_bytes(
        ros_context):
    pub_node = Node('tf_source', context=ros_context)
    sub_node = Node('tf_sink', context=ros_context)
    got: list[bytes] = []
    sub_node.create_subscription(TFMessage, '/tf', got.append, qos.SENSOR, raw=True)
    pub = pub_node.create_publisher(TFMessage, '/tf', qos.SENSOR)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(pub_node)
    executor.add_node(sub_node)
    assert _spin_until(executor, lambda: pub.get_subscription_count() == 1)
    # A message object, serialised by rclpy's type support ...
    msg = TFMessage()
    for k, (parent, child) in enumerate(tft.DYNAMIC_FRAMES[:3]):
        t = TransformStamped()
        t.header.stamp.sec, t.header.stamp.nanosec = 3, 4_000_000 * k
        t.header.frame_id, t.child_frame_id = parent, child
        t.transform.translation.z = 0.1 * k
        t.transform.rotation.w = 1.0
        msg.transforms.append(t)
    pub.publish(msg)
    # ... and the CDR bytes of our encoder, published as they are.
    raw = cdr.TfMessage(tft.DYNAMIC_FRAMES).pack(
        7_004_000_000, tft.dynamic_transforms(_tree(), WELD_POSTURE_Q))
    pub.publish(raw)
    assert _spin_until(executor, lambda: len(got) == 2), f'received {len(got)} of 2'
    first = TYPESTORE.deserialize_cdr(got[0], 'tf2_msgs/msg/TFMessage')
    assert [(t.header.frame_id, t.child_frame_id) for t in first.transforms] == list(
        tft.DYNAMIC_FRAMES[:3])
    assert [t.header.stamp.nanosec for t in first.transforms] == [0, 4_000_000, 8_000_000]
    assert first.transforms[2].transform.translation.z == 0.2
    assert deserialize_message(got[0], TFMessage) == msg
    assert got[1] == raw  # delivered unchanged
    second = deserialize_message(got[1], TFMessage)
    assert [t.child_frame_id for t in second.transforms] == [c for _, c in tft.DYNAMIC_FRAMES]
    # rclpy's own serialisation of the decoded message holds the same values (compared after
    # rosbags re-serialises it: rclpy leaves padding bytes uninitialised).
    assert bytes(TYPESTORE.serialize_cdr(TYPESTORE.deserialize_cdr(
        serialize_message(second), 'tf2_msgs/msg/TFMessage'), 'tf2_msgs/msg/TFMessage')) == raw
    # The type hash rclpy advertises is the standard tf2_msgs/msg/TFMessage's.
    info = sub_node.get_publishers_info_by_topic('/tf')
    assert [i.topic_type for i in info] == ['tf2_msgs/msg/TFMessage']
    assert str(info[0].topic_type_hash) == TYPESTORE.hash_rihs01('tf2_msgs/msg/TFMessage')
    executor.shutdown()


def test_a_late_subscriber_gets_the_static_tree_from_a_transient_local_publisher(ros_context):
    pub_node = Node('tf_static_source', context=ros_context)
    pub = pub_node.create_publisher(TFMessage, '/tf_static', qos.EVENT)
    raw = cdr.tf_message([(0, p, c, v) for p, c, v in tft.static_transforms(_tree())])
    pub.publish(raw)
    sub_node = Node('tf_static_sink', context=ros_context)
    got: list[bytes] = []
    sub_node.create_subscription(TFMessage, '/tf_static', got.append, qos.EVENT, raw=True)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(pub_node)
    executor.add_node(sub_node)
    assert _spin_until(executor, lambda: len(got) == 1)
    msg = TYPESTORE.deserialize_cdr(got[0], 'tf2_msgs/msg/TFMessage')
    assert [(t.header.frame_id, t.child_frame_id) for t in msg.transforms] == list(
        tft.STATIC_FRAMES)
    executor.shutdown()
