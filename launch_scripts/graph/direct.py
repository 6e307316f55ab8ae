"""Direct composition: the four cores wired in plain Python, no ROS (DESIGN.md §1, way 1).

One exchange period is computed exactly as the lockstep graph computes it (CONTRIBUTING.md,
"Time and determinism"): the plant integrates with the newest command and wrench it holds and
"publishes" its outputs stamped ``t``; the process answers the pose with a wrench and its
contact linearisation; the controller answers the F/T wrench on RSI-cycle boundaries; the
trajectory generator answers the clock on its cycle boundaries. Every input other than the
trigger is used only if it is stamped strictly before ``t`` — the same rule the nodes follow —
so a direct run and a lockstep run give the same numbers.

Messages are serialised (``launch_scripts.common.cdr``: the bytes rosbags' Jazzy types give)
from the same numbers the nodes put in theirs, and written to the same kind of bag, so the two
runs can be compared topic by topic. Nothing is built for a topic that is not written (no
writer, or a topic left out of it)."""

from __future__ import annotations

from dataclasses import dataclass
import json
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from fsw_force_controller.design import DesignSpec
from fsw_force_controller.law import controller_init, controller_step, ControllerParams
from fsw_force_controller.law import runtime_rst
from fsw_force_controller.loop_model import LoopParams
from fsw_process_model.params import ProcessParams
from fsw_process_model.process import FIRST_STEP_DT, process_init, process_step
from fsw_process_model.process import rot_from_unit_quat
from fsw_process_model.workpiece import compensated_depth, plunge_depth
from fsw_robot_sim.description import load_robot_params, RobotParams
from fsw_robot_sim.plant import JointCommand, plant_init, plant_outputs, plant_step
from fsw_robot_sim.plant import PlantNodeParams, PlantOutputs, PlantParams, ProcessWrench
from fsw_robot_sim.program import load_program, program_path
from fsw_robot_sim.trajectory import check_program, trajectory_init, trajectory_step
from fsw_robot_sim.trajectory import TrajectoryNodeParams, TrajectoryParams, TrajectoryState
from launch_scripts.bags.catalogue import TOPICS, TYPESTORE
from launch_scripts.bags.writer import BagWriter
from launch_scripts.common import cdr
from launch_scripts.common.paramspec import build_many
from launch_scripts.graph.scenario import Scenario

NODE_PARAMS: dict[str, tuple[type, ...]] = {
    'robot_plant': (RobotParams, PlantParams, PlantNodeParams),
    'trajectory_generator': (TrajectoryParams, TrajectoryNodeParams),
    'fsw_process': (ProcessParams,),
    'force_controller': (ControllerParams, DesignSpec, LoopParams),
}
JOINTS = ['a1', 'a2', 'a3', 'a4', 'a5', 'a6']
PLANT_TOPICS = ('/clock', '/joint_states', '/motor_states', '/tcp_pose', '/tcp_pose_nominal',
                '/tcp_twist', '/ft_sensor/wrench')
PROCESS_TOPICS = ('/fsw/wrench', '/fsw/contact_jacobian', '/fsw/plunge_depth',
                  '/fsw/tool_temperature', '/fsw/plunge_depth_nominal',
                  '/fsw/plunge_depth_compensated')
T = TYPESTORE.types


def _time(ns: int) -> Any:
    return T['builtin_interfaces/msg/Time'](sec=int(ns // 1_000_000_000),
                                            nanosec=int(ns % 1_000_000_000))


def _header(ns: int, frame: str) -> Any:
    return T['std_msgs/msg/Header'](stamp=_time(ns), frame_id=frame)


def _vec3(x: Any) -> Any:
    return T['geometry_msgs/msg/Vector3'](x=float(x[0]), y=float(x[1]), z=float(x[2]))


def _f64(values: Any) -> Any:
    return np.asarray(values, dtype=np.float64)


def joint_state(ns: int, q: Any, v: Any, effort: Any | None) -> Any:
    return T['sensor_msgs/msg/JointState'](
        header=_header(ns, ''), name=JOINTS, position=_f64(q), velocity=_f64(v),
        effort=_f64([] if effort is None else effort))


def pose(ns: int, p: Any, quat: Any) -> Any:
    P = T['geometry_msgs/msg/Pose'](
        position=T['geometry_msgs/msg/Point'](x=float(p[0]), y=float(p[1]), z=float(p[2])),
        orientation=T['geometry_msgs/msg/Quaternion'](x=float(quat[0]), y=float(quat[1]),
                                                      z=float(quat[2]), w=float(quat[3])))
    return T['geometry_msgs/msg/PoseStamped'](header=_header(ns, 'world'), pose=P)


def wrench(ns: int, frame: str, F: Any) -> Any:
    W = T['geometry_msgs/msg/Wrench'](force=_vec3(F[:3]), torque=_vec3(F[3:]))
    return T['geometry_msgs/msg/WrenchStamped'](header=_header(ns, frame), wrench=W)


def scalar(msgtype: str, value: Any) -> Any:
    return T[msgtype](data=value)


def _no_write(topic: str, ns: int, raw: bytes) -> None:
    """Writer of a cell without a bag (never called: no topic is recorded)."""


@dataclass
class _Held:
    """A value with the stamp it was published at (the stamp rule's bookkeeping)."""

    ns: int
    value: Any


def _newest_before(items: list[_Held], ns: int) -> Any:
    """Newest value stamped strictly before ``ns``; older ones are dropped from ``items``.

    ``items`` is in stamp order (appended as sim time advances), so the search runs back from
    the end and stops at the first one stamped before ``ns``.
    """
    i = len(items)
    while i and items[i - 1].ns >= ns:
        i -= 1
    if not i:
        return None
    best = items[i - 1]
    j = i - 1
    while j and items[j - 1].ns == best.ns:  # same-stamp entries stay, as before
        j -= 1
    if j:
        del items[:j]
    return best.value


class DirectCell:
    """The whole cell as plain Python objects (see module docstring).

    Parameters
    ----------
    params : dict
        Node name -> resolved parameters (as ``Scenario.params``).
    writer : BagWriter or None
        Where to write the messages (None: keep only the numbers).
    """

    def __init__(self, params: dict[str, dict[str, Any]], writer: BagWriter | None = None
                 ) -> None:
        self.writer = writer
        self.robot, self.pp, self.pnode = build_many(NODE_PARAMS['robot_plant'],
                                                     params['robot_plant'], where='robot_plant')
        self.tp, self.tnode = build_many(NODE_PARAMS['trajectory_generator'],
                                         params['trajectory_generator'],
                                         where='trajectory_generator')
        (self.xp,) = build_many(NODE_PARAMS['fsw_process'], params['fsw_process'],
                                where='fsw_process')
        self.cp, spec, loop = build_many(NODE_PARAMS['force_controller'],
                                         params['force_controller'], where='force_controller')
        self.exchange_ns = int(round(self.pp.exchange_period * 1e9))
        self.rsi_ns = int(round(spec.rsi_period * 1e9))
        # Plant
        self.plant = plant_init(self.robot, self.pp, np.array(self.pp.initial_q))
        self.cmd: tuple[int, JointCommand] | None = None
        self.cmd_used = -1
        self.proc_wrench: tuple[int, Any, Any] | None = None
        self.wrench_used = -1
        # Process
        self.proc = process_init(self.xp)
        self.proc_last: int | None = None
        self.spindle: list[_Held] = []
        self.spindle_speed = 0.0
        self.phase: str | None = None
        self.fault: str | None = None
        self.last_axial_force = 0.0
        self.last_plunge_depth = 0.0
        # Controller
        self.ctrl = controller_init(self.cp, runtime_rst(self.cp, spec, loop))
        self.ctrl_enabled = False
        self.ctrl_done = -1
        self.ctrl_events: dict[str, list[_Held]] = {'ref': [], 'enable': [], 'fault': []}
        # Trajectory generator (the node plans from the motor state, or from q_start)
        self.traj_robot = load_robot_params()
        self.program = load_program(program_path(self.tnode.program, ()))
        self.traj: TrajectoryState | None = None
        if self.tnode.start_from == 'q_start':
            self._plan(np.array(self.tnode.q_start))
        self.corr: list[_Held] = []
        self.motor: list[_Held] = []
        self.t_ns = 0
        self.outputs: PlantOutputs | None = None
        # Topics written by each component, in the order the nodes publish them.
        self._out: Callable[[str, int, bytes], None] = (
            writer.write if writer is not None else _no_write)
        rec = set(writer.counts) if writer is not None else set()
        js, pose_w = cdr.JointStates('', JOINTS), cdr.Stamped('world', 7)
        twist_w, wrench_s = cdr.Stamped('world', 6), cdr.Stamped('ft_sensor', 6)
        self._wrench_t, self._vec3_t = cdr.Stamped('tool', 6), cdr.Stamped('tool', 3)
        self._temp_t, self._js = cdr.Stamped('tool', 2), js
        plant: dict[str, Callable[[int, PlantOutputs], bytes]] = {
            '/clock': lambda ns, o: cdr.clock(ns),
            '/joint_states': lambda ns, o: js.pack(ns, o.q, o.v, o.tau),
            '/motor_states': lambda ns, o: js.pack(ns, o.theta, o.theta_dot, o.tau_m),
            '/tcp_pose': lambda ns, o: pose_w.pack(ns, o.p_WT.tolist() + o.quat_WT.tolist()),
            '/tcp_pose_nominal': lambda ns, o: pose_w.pack(
                ns, o.p_WT_nominal.tolist() + o.quat_WT_nominal.tolist()),
            '/tcp_twist': lambda ns, o: twist_w.pack(ns, o.V_WT.tolist()),
            '/ft_sensor/wrench': lambda ns, o: wrench_s.pack(ns, o.F_S_S.tolist()),
        }
        self._pose_w = pose_w
        self._plant_topics = [(t, plant[t]) for t in PLANT_TOPICS if t in rec]
        self._proc_topics = {t for t in PROCESS_TOPICS if t in rec}
        self._ctrl_topics = {t for t in ('/rsi/correction', '/force_controller/state')
                             if t in rec}
        self._traj_topics = {t for t in ('/joint_command', '/tcp_pose_programmed') if t in rec}

    def _plan(self, q0: Any) -> None:
        planned = check_program(self.traj_robot, self.program, self.tp, q0)
        self.traj = trajectory_init(self.traj_robot, self.tp, planned, q0,
                                    start=self.tnode.autostart)

    def _recorded(self, topic: str) -> bool:
        return self.writer is not None and topic in self.writer.counts

    # --- the four components -------------------------------------------------------------

    def _plant_publish(self, o: PlantOutputs) -> None:
        ns = self.t_ns
        self.outputs = o
        self.motor.append(_Held(ns, o.theta.copy()))
        w = self._out
        for topic, raw in self._plant_topics:
            w(topic, ns, raw(ns, o))

    def _process(self, o: PlantOutputs) -> None:
        ns = self.t_ns
        speed = _newest_before(self.spindle, ns)
        if speed is not None:
            self.spindle_speed = speed
        if self.proc_last is not None and ns <= self.proc_last:
            return
        dt = FIRST_STEP_DT if self.proc_last is None else (ns - self.proc_last) * 1e-9
        self.proc_last = ns
        out, self.proc = process_step(self.xp, self.proc, t=ns * 1e-9, p_WT=o.p_WT,
                                      quat_WT=o.quat_WT, V_WT=o.V_WT,
                                      spindle_speed=self.spindle_speed, dt=dt)
        F = out.F_T_T.copy()
        n = out.n_W.tolist()
        jac = np.array([out.k_d, out.c_d, n[0], n[1], n[2], float(ns)])
        self.proc_wrench = (ns, F, jac)
        self.last_axial_force = -float(F[2])
        self.last_plunge_depth = float(out.plunge_depth)
        if self._proc_topics:
            w = self._out
            rec = self._proc_topics
            if '/fsw/wrench' in rec:
                w('/fsw/wrench', ns, self._wrench_t.pack(ns, F.tolist()))
            if '/fsw/contact_jacobian' in rec:
                w('/fsw/contact_jacobian', ns, cdr.float64_multi_array(jac))
            if '/fsw/plunge_depth' in rec:
                w('/fsw/plunge_depth', ns, cdr.float64(out.plunge_depth))
            if '/fsw/tool_temperature' in rec:
                w('/fsw/tool_temperature', ns,
                  self._temp_t.pack(ns, (out.temperature - 273.15, 0.0)))
            # The three plunge depths of thesis §4.5: true (above), nominal (rigid FK of the
            # motor angles) and nominal corrected by the robot's compliance.
            if '/fsw/plunge_depth_nominal' in rec or '/fsw/plunge_depth_compensated' in rec:
                R = rot_from_unit_quat(o.quat_WT_nominal, '/tcp_pose_nominal')
                depth, grad = plunge_depth(self.xp, o.p_WT_nominal)
                comp = compensated_depth(self.xp, depth, grad, R[:, 2], out.force_axial)
                if '/fsw/plunge_depth_nominal' in rec:
                    w('/fsw/plunge_depth_nominal', ns, cdr.float64(depth))
                if '/fsw/plunge_depth_compensated' in rec:
                    w('/fsw/plunge_depth_compensated', ns, cdr.float64(comp))
        if out.phase != self.phase:
            self.phase = out.phase
            self._write_string('/fsw/phase', ns, out.phase)
        if out.fault is not None and out.fault != self.fault:
            self.fault = out.fault
            self._write_string('/fsw/fault', ns, out.fault)
            self.ctrl_events['fault'].append(_Held(ns, out.fault))

    def _write_string(self, topic: str, ns: int, text: str) -> None:
        if self._recorded(topic):
            self._out(topic, ns, cdr.string(text))

    def _controller(self, o: PlantOutputs) -> None:
        ns = self.t_ns
        if ns % self.rsi_ns != 0 or ns <= self.ctrl_done:
            return
        enable = _newest_before(self.ctrl_events['enable'], ns)
        if enable is not None:
            self.ctrl_enabled = enable
        fault = _newest_before(self.ctrl_events['fault'], ns)
        ref = _newest_before(self.ctrl_events['ref'], ns)
        out, self.ctrl = controller_step(self.cp, self.ctrl, t=ns * 1e-9, F_S_S=o.F_S_S,
                                         force_reference=ref, enabled=self.ctrl_enabled,
                                         process_fault=fault or None,
                                         dt=self.rsi_ns * 1e-9)
        self.ctrl_done = ns
        c = out.correction_T.copy()
        self.corr.append(_Held(ns, c))
        if self._ctrl_topics:
            if '/rsi/correction' in self._ctrl_topics:
                self._out('/rsi/correction', ns, self._vec3_t.pack(ns, c.tolist()))
            if '/force_controller/state' in self._ctrl_topics:
                self._out('/force_controller/state', ns, cdr.string(json.dumps(
                    {'stamp_ns': ns, 'law': self.cp.law, 'enabled': self.ctrl_enabled,
                     **out.to_dict()})))

    def _trajectory(self) -> None:
        ns = self.t_ns
        corr = _newest_before(self.corr, ns)
        q_motor = _newest_before(self.motor, ns)
        if self.traj is None:
            if q_motor is None:
                return
            self._plan(q_motor)
        assert self.traj is not None
        out, self.traj = trajectory_step(self.traj_robot, self.tp, self.traj, t=ns * 1e-9,
                                         correction_T=corr, q_motor=q_motor)
        if out.q_cmd is None or out.v_cmd is None:
            return
        if self._traj_topics:
            if '/joint_command' in self._traj_topics:
                self._out('/joint_command', ns, self._js.pack(ns, out.q_cmd, out.v_cmd, ()))
            if '/tcp_pose_programmed' in self._traj_topics:
                assert out.p_WT_prog is not None and out.quat_WT_prog is not None
                self._out('/tcp_pose_programmed', ns, self._pose_w.pack(
                    ns, out.p_WT_prog.tolist() + out.quat_WT_prog.tolist()))
        if self.cmd is None or ns > self.cmd[0]:
            self.cmd = (ns, JointCommand(t=ns * 1e-9, q=out.q_cmd.copy(), v=out.v_cmd.copy()))
        if out.spindle_speed is not None:
            value = float(out.spindle_speed)
            if self._recorded('/fsw/spindle_speed'):
                self._out('/fsw/spindle_speed', ns, cdr.float64(value))
            self.spindle.append(_Held(ns, value))
        if out.force_reference is not None:
            value = float(out.force_reference)
            if self._recorded('/fsw/force_reference'):
                self._out('/fsw/force_reference', ns, cdr.float64(value))
            self.ctrl_events['ref'].append(_Held(ns, value))
        if out.force_control is not None:
            on = bool(out.force_control)
            if self._recorded('/fsw/force_control_enable'):
                self._out('/fsw/force_control_enable', ns, cdr.boolean(on))
            self.ctrl_events['enable'].append(_Held(ns, on))

    def _react(self, o: PlantOutputs) -> None:
        self._plant_publish(o)
        self._process(o)
        self._controller(o)
        self._trajectory()

    # --- stepping -----------------------------------------------------------------------

    def start(self) -> None:
        """The t = 0 exchange: initial plant state, everyone's first answer."""
        self._react(plant_outputs(self.robot, self.pp, self.plant))

    def step(self) -> PlantOutputs:
        """One exchange period."""
        cmd = None
        if self.cmd is not None and self.cmd[0] != self.cmd_used:
            self.cmd_used, cmd = self.cmd[0], self.cmd[1]
        w = None
        if self.proc_wrench is not None and self.proc_wrench[0] != self.wrench_used:
            ns, F, jac = self.proc_wrench
            self.wrench_used = ns
            w = ProcessWrench(t=ns * 1e-9, F_T_T=F, k_d=float(jac[0]), c_d=float(jac[1]),
                              n_W=jac[2:5])
        out, self.plant = plant_step(self.robot, self.pp, self.plant, command=cmd, wrench=w,
                                     dt=self.pp.exchange_period)
        self.t_ns += self.exchange_ns
        self._react(out)
        return out


def run_direct(sc: Scenario, bag: Path, *, progress: bool = True,
               topics: Sequence[str] | None = None
               ) -> tuple[dict[str, int], dict[str, int], bool, float]:
    """Run a scenario directly and write its bag; returns (published, recorded, interrupted,
    sim time) like the other runners (published == recorded by construction here)."""
    from launch_scripts.graph.progress import Progress
    from launch_scripts.ros.env import StopFlag

    writer = BagWriter(Path(bag), {t: TOPICS[t] for t in (topics or TOPICS)})
    cell = DirectCell(sc.params, writer)
    steps = int(round(sc.duration / cell.pp.exchange_period))
    bar = Progress(sc.duration, enabled=progress, label=f'{sc.name} direct')
    interrupted = False
    sim = 0.0
    try:
        with StopFlag() as stop:
            cell.start()
            for _ in range(steps):
                if stop.stopped:
                    interrupted = True
                    break
                cell.step()
                sim = cell.t_ns * 1e-9
                bar.update(sim)
    finally:
        bar.close(sim)
        writer.close()
    counts = dict(writer.counts)
    return counts, counts, interrupted, sim
