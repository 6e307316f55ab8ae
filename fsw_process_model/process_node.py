"""fsw_process node: the FSW process core (``fsw_process_model.process``) on topics.

Subscribes (``launch_scripts.qos.SENSOR`` unless noted): ``/tcp_pose``, ``/tcp_pose_nominal``
(geometry_msgs/PoseStamped, ``world``, tool tip [m], unit quaternion), ``/tcp_twist``
(geometry_msgs/TwistStamped, ``world`` [m/s, rad/s]), ``/fsw/spindle_speed`` (std_msgs/Float64
[rad/s], EVENT QoS). The process computes at sim time t once ``/tcp_pose`` and ``/tcp_twist``
stamped t have both arrived, with ``dt`` = t minus the previous computation from integer
nanoseconds (``FIRST_STEP_DT`` = 0.004 s the first time). Float64 has no stamp: the spindle
speed used at t is the newest value received before that trigger (a change published in the
same lockstep step may apply one period later).

Publishes at t: ``/fsw/wrench`` (geometry_msgs/WrenchStamped, ``tool``, stamp t: wrench on the
tool about the pin tip [N, N·m]), ``/fsw/contact_jacobian`` (std_msgs/Float64MultiArray
``[k_d N/m, c_d N·s/m, n_x, n_y, n_z, stamp_ns]``), ``/fsw/plunge_depth`` (std_msgs/Float64 [m],
true depth), ``/fsw/tool_temperature`` (sensor_msgs/Temperature [°C], ``tool``), and on change
(EVENT QoS) ``/fsw/phase`` and ``/fsw/fault`` (std_msgs/String, the latched fault text, e.g.
``plunge through: ...``). When ``/tcp_pose_nominal`` stamped t and the force at t are both known
(either arrival order), ``/fsw/plunge_depth_nominal`` and ``/fsw/plunge_depth_compensated``
(std_msgs/Float64 [m]) are published (thesis §4.5 methods 2 and 3).

A pose or twist with NaN/inf or a non-unit quaternion is dropped, counted (``bad_messages``) and
logged once per second; no output is computed for its stamp.
"""

from __future__ import annotations

from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from sensor_msgs.msg import Temperature
from std_msgs.msg import Float64, Float64MultiArray, String

from fsw_process_model.params import ProcessParams
from fsw_process_model.process import FIRST_STEP_DT, process_init, process_step
from fsw_process_model.process import rot_from_unit_quat
from fsw_process_model.workpiece import compensated_depth, plunge_depth
from launch_scripts.common import cdr
from launch_scripts.ros import msgconv, qos
from launch_scripts.ros.node import CountingNode, run_node
from launch_scripts.ros.params import declare_params


class FswProcessNode(CountingNode):
    """Thin wrapper: pairs pose and twist by stamp, steps the core, publishes."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__('fsw_process', **node_kwargs)
        (self.params,) = declare_params(self, ProcessParams)
        self.state = process_init(self.params)
        self.bad_messages = 0
        self.spindle_speed = 0.0
        self._pose: dict[int, tuple] = {}
        self._twist: dict[int, list] = {}
        self._nominal: dict[int, tuple] = {}
        self._force: dict[int, float] = {}
        self._last_ns: int | None = None
        self._phase: str | None = None
        self._fault: str | None = None
        names = {'/fsw/wrench': WrenchStamped, '/fsw/contact_jacobian': Float64MultiArray,
                 '/fsw/plunge_depth': Float64, '/fsw/tool_temperature': Temperature,
                 '/fsw/plunge_depth_nominal': Float64, '/fsw/plunge_depth_compensated': Float64}
        self.pub = {k: self.create_publisher(t, k, qos.SENSOR) for k, t in names.items()}
        self.pub.update({k: self.create_publisher(String, k, qos.EVENT)
                         for k in ('/fsw/phase', '/fsw/fault')})
        self.create_subscription(PoseStamped, '/tcp_pose', self._on_pose, qos.SENSOR)
        self.create_subscription(PoseStamped, '/tcp_pose_nominal', self._on_nominal, qos.SENSOR)
        self.create_subscription(TwistStamped, '/tcp_twist', self._on_twist, qos.SENSOR)
        self.create_subscription(Float64, '/fsw/spindle_speed', self._on_spindle, qos.EVENT)

    def _bad(self, exc: Exception) -> None:
        self.bad_messages += 1
        self.get_logger().warning(f'dropped: {exc}', throttle_duration_sec=1.0)

    def _pose_of(self, msg: PoseStamped, what: str) -> tuple | None:
        p, o = msg.pose.position, msg.pose.orientation
        try:
            pos = msgconv.finite_array([p.x, p.y, p.z], what=what)
            q = [o.x, o.y, o.z, o.w]
            R = rot_from_unit_quat(q, f'{what} orientation')
        except ValueError as exc:  # BadMessage is a ValueError too
            self._bad(exc)
            return None
        return pos, q, R

    def _on_pose(self, msg: PoseStamped) -> None:
        pose = self._pose_of(msg, '/tcp_pose')
        if pose is not None:
            self._pose[msgconv.msg_to_ns(msg.header.stamp)] = pose
            self._try(msgconv.msg_to_ns(msg.header.stamp))

    def _on_twist(self, msg: TwistStamped) -> None:
        v, w = msg.twist.linear, msg.twist.angular
        try:
            V = msgconv.finite_array([v.x, v.y, v.z, w.x, w.y, w.z], what='/tcp_twist')
        except msgconv.BadMessage as exc:
            return self._bad(exc)
        self._twist[msgconv.msg_to_ns(msg.header.stamp)] = V
        self._try(msgconv.msg_to_ns(msg.header.stamp))

    def _on_nominal(self, msg: PoseStamped) -> None:
        pose = self._pose_of(msg, '/tcp_pose_nominal')
        if pose is not None:
            self._nominal[msgconv.msg_to_ns(msg.header.stamp)] = pose
            self._try_nominal(msgconv.msg_to_ns(msg.header.stamp))

    def _on_spindle(self, msg: Float64) -> None:
        try:
            self.spindle_speed = float(msgconv.finite_array([msg.data], what='spindle')[0])
        except msgconv.BadMessage as exc:
            self._bad(exc)

    def _try(self, ns: int) -> None:
        if ns not in self._pose or ns not in self._twist:
            return
        (p, q, _), V = self._pose.pop(ns), self._twist.pop(ns)
        for d in (self._pose, self._twist):
            for k in [k for k in d if k <= ns]:
                del d[k]
        if self._last_ns is not None and ns <= self._last_ns:
            return
        dt = FIRST_STEP_DT if self._last_ns is None else (ns - self._last_ns) * 1e-9
        self._last_ns = ns
        out, self.state = process_step(self.params, self.state, t=ns * 1e-9, p_WT=p, quat_WT=q,
                                       V_WT=V, spindle_speed=self.spindle_speed, dt=dt)
        # The 4 ms streams go out as CDR bytes (launch_scripts.common.cdr, as the plant's).
        self.pub['/fsw/wrench'].publish(cdr.wrench_stamped(ns, 'tool', out.F_T_T))
        n = out.n_W
        self.pub['/fsw/contact_jacobian'].publish(cdr.float64_multi_array(
            [out.k_d, out.c_d, float(n[0]), float(n[1]), float(n[2]), float(ns)]))
        self.pub['/fsw/plunge_depth'].publish(cdr.float64(out.plunge_depth))
        self.pub['/fsw/tool_temperature'].publish(cdr.temperature(
            ns, 'tool', out.temperature - 273.15, 0.0))
        if out.phase != self._phase:
            self._phase = out.phase
            self.pub['/fsw/phase'].publish(String(data=out.phase))
        if out.fault is not None and out.fault != self._fault:
            self._fault = out.fault
            self.get_logger().error(f'process fault: {out.fault}')
            self.pub['/fsw/fault'].publish(String(data=out.fault))
        self._force = {ns: out.force_axial}
        self._try_nominal(ns)

    def _try_nominal(self, ns: int) -> None:
        if ns not in self._nominal or ns not in self._force:
            return
        pos, _, R = self._nominal.pop(ns)
        for k in [k for k in self._nominal if k < ns]:
            del self._nominal[k]
        depth, grad = plunge_depth(self.params, pos)
        comp = compensated_depth(self.params, depth, grad, R[:, 2], self._force[ns])
        self.pub['/fsw/plunge_depth_nominal'].publish(cdr.float64(depth))
        self.pub['/fsw/plunge_depth_compensated'].publish(cdr.float64(comp))


def main(args=None) -> None:
    run_node(FswProcessNode, args)
