"""trajectory_generator node: KUKA-style weld program execution with RSI correction.

Wraps ``fsw_robot_sim.trajectory``. Acts on ``/clock`` (rosgraph_msgs/Clock, sim time; no
timers): at each command-cycle boundary ``t`` it publishes, stamped ``t``,

- ``/joint_command`` (sensor_msgs/JointState a1..a6: position [rad], velocity [rad/s]);
- ``/tcp_pose_programmed`` (geometry_msgs/PoseStamped, ``world``): the programmed TCP pose
  without the RSI correction, so the path deviation can be computed after the run;
- on program events (``launch_scripts.qos.EVENT``): ``/fsw/spindle_speed`` (std_msgs/Float64,
  rad/s), ``/fsw/force_reference`` (std_msgs/Float64, N), ``/fsw/force_control_enable``
  (std_msgs/Bool).

Subscribes ``/rsi/correction`` (geometry_msgs/Vector3Stamped, ``tool`` frame, absolute offset
[m]) and ``/motor_states`` (sensor_msgs/JointState); by the stamp rule only messages stamped
strictly before ``t`` are used (the newest such one). NaN/inf, wrong names or lengths are
dropped, counted and logged; a correction clamped in value or rate is logged (throttled) and
counted in ``state.n_saturated``. Service ``/trajectory_generator/start`` (std_srvs/Trigger) starts
the program when ``autostart`` is false. The program (parameter ``program``) is checked
before any motion; with ``start_from: motor_states`` at the first cycle that has a motor state,
and a refused program (segment and reason logged) never moves. Streams use ``qos.SENSOR``;
``/clock`` uses ``qos.CLOCK`` (best effort, depth 1) so that it matches both robot_plant's
reliable and a bag player's best-effort clock; a skipped clock only delays the next cycle.
"""

from __future__ import annotations

from pathlib import Path

from geometry_msgs.msg import PoseStamped, Vector3Stamped
import numpy as np
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64
from std_srvs.srv import Trigger

from fsw_robot_sim.description import load_robot_params
from fsw_robot_sim.program import load_program, program_path
from fsw_robot_sim.trajectory import (check_program, trajectory_init, trajectory_start,
                                      trajectory_step, TrajectoryNodeParams, TrajectoryParams)
from launch_scripts.common import cdr
from launch_scripts.ros import msgconv, qos
from launch_scripts.ros.node import CountingNode, run_node
from launch_scripts.ros.params import declare_params


def _share_dirs() -> tuple[Path, ...]:
    try:
        from ament_index_python.packages import get_package_share_directory
        return (Path(get_package_share_directory('fsw_cell')),)
    except (ImportError, LookupError, ValueError):
        return ()


class TrajectoryGeneratorNode(CountingNode):
    """Thin node around the trajectory core (see module docstring)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__('trajectory_generator', **node_kwargs)
        self.params, self.node_params = declare_params(self, TrajectoryParams,
                                                       TrajectoryNodeParams)
        self.robot = load_robot_params()
        self.program = load_program(program_path(self.node_params.program, _share_dirs()))
        self.state = None
        self.refused: str | None = None
        self.bad_messages = 0
        self._run = self.node_params.autostart
        self._inputs: dict[str, list[tuple[int, np.ndarray]]] = {'corr': [], 'motor': []}
        self.pub_cmd = self.create_publisher(JointState, '/joint_command', qos.SENSOR)
        self.pub_prog = self.create_publisher(PoseStamped, '/tcp_pose_programmed', qos.SENSOR)
        self.pub_ev = {'spindle_speed': self.create_publisher(Float64, '/fsw/spindle_speed',
                                                              qos.EVENT),
                       'force_reference': self.create_publisher(
                           Float64, '/fsw/force_reference', qos.EVENT),
                       'force_control': self.create_publisher(
                           Bool, '/fsw/force_control_enable', qos.EVENT)}
        self.create_subscription(Clock, '/clock', self._on_clock, qos.CLOCK)
        self.create_subscription(Vector3Stamped, '/rsi/correction', self._on_corr, qos.SENSOR)
        self.create_subscription(JointState, '/motor_states', self._on_motor, qos.SENSOR)
        self.create_service(Trigger, '/trajectory_generator/start', self._on_start)
        if self.node_params.start_from == 'q_start':
            self._plan(np.array(self.node_params.q_start), raise_errors=True)

    def _plan(self, q0: np.ndarray, raise_errors: bool = False) -> None:
        try:
            planned = check_program(self.robot, self.program, self.params, q0)
        except ValueError as exc:
            if raise_errors:
                raise
            self.refused = f'program {self.program.source} refused: {exc}'
            self.get_logger().error(self.refused)
            return
        self.state = trajectory_init(self.robot, self.params, planned, q0, start=self._run)
        self.get_logger().info(f'program {self.program.name!r} checked: '
                               f'{planned.duration:.2f} s, {len(planned.segments)} segments')

    def _bad(self, exc: Exception) -> None:
        self.bad_messages += 1
        self.get_logger().warning(f'dropped: {exc}', throttle_duration_sec=1.0)

    def _on_corr(self, msg: Vector3Stamped) -> None:
        v = msg.vector
        try:
            if msg.header.frame_id not in ('tool', ''):
                raise msgconv.BadMessage(f'/rsi/correction: frame {msg.header.frame_id!r} is '
                                         "not 'tool'")
            c = msgconv.finite_array([v.x, v.y, v.z], what='/rsi/correction')
        except msgconv.BadMessage as exc:
            return self._bad(exc)
        self._inputs['corr'].append((msgconv.msg_to_ns(msg.header.stamp), c))

    def _on_motor(self, msg: JointState) -> None:
        try:
            q = msgconv.joint_vectors(msg.name, {'position': msg.position}, what='/motor_states',
                                      required=('position',))['position']
        except msgconv.BadMessage as exc:
            return self._bad(exc)
        self._inputs['motor'].append((msgconv.msg_to_ns(msg.header.stamp), q))

    def _newest_before(self, key: str, t_ns: int) -> np.ndarray | None:
        """Newest value stamped < t_ns (the stamp rule); older entries are discarded."""
        older = [e for e in self._inputs[key] if e[0] < t_ns]
        if not older:
            return None
        best = max(older, key=lambda e: e[0])
        self._inputs[key] = [e for e in self._inputs[key] if e[0] >= best[0]]
        return best[1]

    def _on_start(self, request, response):
        self._run = True
        if self.state is not None:
            self.state = trajectory_start(self.state)
        response.success = self.refused is None
        response.message = self.refused or 'started'
        return response

    def _on_clock(self, msg: Clock) -> None:
        t_ns = msgconv.msg_to_ns(msg.clock)
        corr = self._newest_before('corr', t_ns)
        q_motor = self._newest_before('motor', t_ns)
        if self.state is None:
            if q_motor is None or self.refused is not None:
                return
            self._plan(q_motor)
            if self.state is None:
                return
        out, self.state = trajectory_step(self.robot, self.params, self.state, t=t_ns * 1e-9,
                                          correction_T=corr, q_motor=q_motor)
        if out.q_cmd is None:
            return
        if out.correction_saturated:
            self.get_logger().warning(f'RSI correction saturated ({self.state.n_saturated} '
                                      'cycles so far)', throttle_duration_sec=1.0)
        # CDR bytes (launch_scripts.common.cdr): the command streams without message objects.
        self.pub_cmd.publish(cdr.joint_state(t_ns, '', msgconv.JOINT_NAMES, out.q_cmd,
                                             out.v_cmd, ()))
        self.pub_prog.publish(cdr.pose_stamped(t_ns, 'world', out.p_WT_prog,
                                               out.quat_WT_prog))
        for key, pub in self.pub_ev.items():
            value = getattr(out, key)
            if value is not None:
                pub.publish(Bool(data=value) if key == 'force_control' else
                            Float64(data=float(value)))


def main(args=None) -> None:
    run_node(TrajectoryGeneratorNode, args)
