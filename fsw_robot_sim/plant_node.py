"""robot_plant node: the flexible-joint KR500-2MT plant and sim-time master (DESIGN.md §3-4).

Subscribes ``/joint_command`` (sensor_msgs/JointState: position [rad], velocity [rad/s], a1..a6),
``/fsw/wrench`` (geometry_msgs/WrenchStamped, ``tool``: wrench on the tool [N, N·m]),
``/fsw/contact_jacobian`` (std_msgs/Float64MultiArray ``[k_d, c_d, n_x, n_y, n_z, stamp_ns]``).
Publishes, every exchange period and stamped with the new sim time: ``/clock``,
``/joint_states`` (link side; effort = joint torque [N·m]), ``/motor_states`` (motor side in joint
units; effort = motor torque), ``/tcp_pose``, ``/tcp_pose_nominal`` (PoseStamped, ``world``),
``/tcp_twist`` (TwistStamped, ``world``), ``/ft_sensor/wrench`` (WrenchStamped, ``ft_sensor``).
Inputs are held by newest stamp (never by arrival order); a bad message is dropped and counted.
QoS: ``launch_scripts.qos.SENSOR`` on every stream, also ``/clock`` (reliable, so the lockstep
harness can count it; best-effort subscribers such as rclpy's TimeSource still match).
"""

from __future__ import annotations

import time

from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
import numpy as np
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from fsw_robot_sim.description import RobotParams
from fsw_robot_sim.plant import (JointCommand, plant_init, plant_outputs, plant_step,
                                 PlantNodeParams, PlantParams, ProcessWrench)
from launch_scripts.common import cdr
from launch_scripts.ros import msgconv, qos
from launch_scripts.ros.node import CountingNode, run_node
from launch_scripts.ros.params import declare_params


class PlantNode(CountingNode):
    """Time master wrapping ``fsw_robot_sim.plant``; ``advance()`` runs one exchange period."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__('robot_plant', **node_kwargs)
        self.robot, self.params, self.node_params = declare_params(
            self, RobotParams, PlantParams, PlantNodeParams)
        self.state = plant_init(self.robot, self.params, np.array(self.params.initial_q))
        self.exchange_ns = int(round(self.params.exchange_period * 1e9))
        self.t_ns = 0
        self.bad_messages = self.clamped_commands = self.late_steps = self.paced_steps = 0
        self.max_late_us = 0                     # largest lateness of a late step [µs]
        self._paced_first: float | None = None   # wall time of the first / last paced step
        self._paced_last = 0.0
        self._cmd: tuple[int, JointCommand] | None = None
        self._cmd_used = -1
        self._wrench: tuple[int, np.ndarray] | None = None
        self._wrench_used = -1
        self._jac: dict[int, np.ndarray] = {}
        types = {'/clock': ClockMsg, '/joint_states': JointState, '/motor_states': JointState,
                 '/tcp_pose': PoseStamped, '/tcp_pose_nominal': PoseStamped,
                 '/tcp_twist': TwistStamped, '/ft_sensor/wrench': WrenchStamped}
        self.pub = {k: self.create_publisher(types[k], k, qos.SENSOR)
                    for k in msgconv.PLANT_OUTPUTS}
        self.create_subscription(JointState, '/joint_command', self._on_command, qos.SENSOR)
        self.create_subscription(WrenchStamped, '/fsw/wrench', self._on_wrench, qos.SENSOR)
        self.create_subscription(Float64MultiArray, '/fsw/contact_jacobian', self._on_jac,
                                 qos.SENSOR)
        self._started = self.node_params.lockstep or (self.node_params.wait_for_subscribers == 0
                                                      and self.node_params.wait_for_matches == 0)
        self._matched_at: float | None = None
        if self._started:
            self.publish_initial()
        if not self.node_params.lockstep:
            period = self.params.exchange_period / self.node_params.real_time_factor
            self._deadline: float | None = None  # anchored by the first timer call
            self._period = period
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(period, self._on_timer, clock=steady)

    def _bad(self, exc: Exception) -> None:
        self.bad_messages += 1
        self.get_logger().warning(f'dropped: {exc}', throttle_duration_sec=1.0)

    def _on_command(self, msg: JointState) -> None:
        try:
            vec = msgconv.joint_vectors(msg.name, {'position': msg.position,
                                                   'velocity': msg.velocity},
                                        what='/joint_command', required=('position',))
        except msgconv.BadMessage as exc:
            return self._bad(exc)
        ns = msgconv.msg_to_ns(msg.header.stamp)
        if self._cmd is None or ns > self._cmd[0]:
            v = vec.get('velocity', np.zeros(6))
            self._cmd = (ns, JointCommand(t=ns * 1e-9, q=vec['position'], v=v))

    def _on_wrench(self, msg: WrenchStamped) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        try:
            F = msgconv.finite_array([f.x, f.y, f.z, t.x, t.y, t.z], what='/fsw/wrench')
        except msgconv.BadMessage as exc:
            return self._bad(exc)
        ns = msgconv.msg_to_ns(msg.header.stamp)
        if self._wrench is None or ns > self._wrench[0]:
            self._wrench = (ns, F)

    def _on_jac(self, msg: Float64MultiArray) -> None:
        try:
            d = msgconv.finite_array(msg.data, what='/fsw/contact_jacobian', n=6)
        except msgconv.BadMessage as exc:
            return self._bad(exc)
        self._jac[int(d[5])] = d[:5]
        for k in sorted(self._jac)[:-8]:
            del self._jac[k]

    def advance(self) -> None:
        """Integrate one exchange period with the newest inputs, then publish at the new time."""
        cmd = None
        if self._cmd is not None and self._cmd[0] != self._cmd_used:
            self._cmd_used, cmd = self._cmd[0], self._cmd[1]
        wrench = None
        if self._wrench is not None and self._wrench[0] != self._wrench_used:
            ns, F = self._wrench
            self._wrench_used = ns
            jac = self._jac.get(ns)
            wrench = ProcessWrench(t=ns * 1e-9, F_T_T=F) if jac is None else ProcessWrench(
                t=ns * 1e-9, F_T_T=F, k_d=float(jac[0]), c_d=float(jac[1]), n_W=jac[2:5])
        out, self.state = plant_step(self.robot, self.params, self.state, command=cmd,
                                     wrench=wrench, dt=self.params.exchange_period)
        if out.clamped:
            self.clamped_commands += 1
            self.get_logger().warning('joint command beyond the joint limits: clamped',
                                      throttle_duration_sec=1.0)
        self.t_ns += self.exchange_ns
        self._publish(out)

    def publish_initial(self) -> None:
        """Publish the t = 0 state (and /clock = 0)."""
        self._publish(plant_outputs(self.robot, self.params, self.state))

    def _on_timer(self) -> None:
        if not self._started:
            # Live start: wait until the graph has matched our outputs, then publish t = 0.
            n = self.node_params.wait_for_subscribers
            counts = [p.get_subscription_count() for p in self.pub.values()]
            if min(counts) < n or sum(counts) < self.node_params.wait_for_matches:
                self._matched_at = None
                return
            # A topic with several readers passes at its first match: give the others a moment
            # (endpoint discovery reaches every participant at about the same time).
            now = time.monotonic()
            if self._matched_at is None:
                self._matched_at = now
            if now - self._matched_at < 1.0:
                return
            self._started = True
            self.publish_initial()
            return
        stop_ns = int(round(self.node_params.stop_at * 1e9))
        if stop_ns and self.t_ns >= stop_ns:
            return
        # Late: more than one period after its slot. rclpy timers do not catch up, so after a
        # late step the slots are re-anchored (sim time falls behind instead of bursting).
        now = time.monotonic()
        if self._deadline is None:
            self._deadline = now
        elif now > self._deadline + self._period:
            self.late_steps += 1
            self.max_late_us = max(self.max_late_us, int((now - self._deadline) * 1e6))
            self._deadline = now
        self._deadline += self._period
        if self._paced_first is None:
            self._paced_first = now
        self._paced_last = now
        self.paced_steps += 1
        self.advance()

    @property
    def paced_wall_us(self) -> int:
        """Wall time [µs] from the first to the last paced (live) step: ``(paced_steps - 1)``
        exchange periods of sim time went by in it."""
        if self._paced_first is None:
            return 0
        return int(round((self._paced_last - self._paced_first) * 1e6))

    def _publish(self, o) -> None:
        # Serialised here (launch_scripts.common.cdr: the same CDR as rclpy's, zero padding) and
        # published as bytes: no message objects, ~30 us less per message than publish(msg).
        ns, pub = self.t_ns, self.pub
        pub['/clock'].publish(cdr.clock(ns))
        pub['/joint_states'].publish(cdr.joint_state(ns, '', msgconv.JOINT_NAMES, o.q, o.v,
                                                     o.tau))
        pub['/motor_states'].publish(cdr.joint_state(ns, '', msgconv.JOINT_NAMES, o.theta,
                                                     o.theta_dot, o.tau_m))
        pub['/tcp_pose'].publish(cdr.pose_stamped(ns, 'world', o.p_WT, o.quat_WT))
        pub['/tcp_pose_nominal'].publish(cdr.pose_stamped(ns, 'world', o.p_WT_nominal,
                                                          o.quat_WT_nominal))
        pub['/tcp_twist'].publish(cdr.twist_stamped(ns, 'world', o.V_WT))
        pub['/ft_sensor/wrench'].publish(cdr.wrench_stamped(ns, 'ft_sensor', o.F_S_S))


def main(args=None) -> None:
    run_node(PlantNode, args)  # EventsExecutor: its wall-clock timer paces live runs
