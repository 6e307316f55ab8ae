"""Block of the ``robot_plant`` node: the flexible-joint plant as the cell's time master.

Ports (topics in ``launch_scripts.graph.description``):

- in ``command`` (JointState: IPO setpoint position [rad], velocity [rad/s]), ``wrench``
  (wrench on the tool, tool frame [N, N·m]), ``contact_jacobian`` (``[k_d, c_d, n_x, n_y, n_z,
  stamp_ns]``): all held; :meth:`PlantBlock.advance` integrates one exchange period with the
  newest of each stamped strictly before the end of the period, each used once — the newest
  wrench whose linearisation has arrived (a late Jacobian never leaves the plant integrating
  the contact against a wrench without its operating point);
- out, every exchange and stamped with the new sim time: ``clock``, ``joint_states`` (link
  side), ``motor_states`` (motor side), ``tcp_pose``, ``tcp_pose_nominal``, ``tcp_twist``,
  ``ft_wrench`` (F/T sensor, ft_sensor frame); every ``tf_period``: ``tf`` (base_link ->
  link1..link6 -> flange from the link-side angles, ``fsw_robot_sim.tf_tree``); once, at t = 0:
  ``robot_description`` (the URDF of ``fsw_robot_sim.urdf``) and ``tf_static`` (world ->
  base_link, flange -> ft_sensor -> tool).

A process wrench is paired with the linearisation stamped like it (between process messages
the plant extrapolates the axial force with it: ``fsw_robot_sim.plant``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from fsw_robot_sim.description import RobotParams
from fsw_robot_sim.plant import plant_init, plant_outputs, plant_step
from fsw_robot_sim.plant_types import JointCommand, PlantNodeParams, PlantOutputs, PlantParams
from fsw_robot_sim.plant_types import ProcessWrench
from fsw_robot_sim.structure import StructureParams
from fsw_robot_sim.tf_tree import DYNAMIC_FRAMES, dynamic_transforms, tf_tree
from fsw_robot_sim.urdf import urdf_xml
from launch_scripts.common import cdr
from launch_scripts.common.block import Block, finite, Held, Out, within

_JAC_KEPT = 8   # linearisations kept by stamp, waiting for their wrench
# A setpoint beyond the joint limits is clamped (and counted); this far beyond, it is no setpoint.
_Q_SLACK = 0.5   # [rad]
_V_SLACK = 10.0  # [1] times v_max
_K_MAX = 1.0e12  # [N/m, N*s/m] bound of a contact stiffness or damping (a steel block ~1e10)


class PlantBlock(Block):
    """Wraps ``fsw_robot_sim.plant`` (see the module docstring)."""

    inputs = ('command', 'wrench', 'contact_jacobian')
    outputs = ('clock', 'joint_states', 'motor_states', 'tcp_pose', 'tcp_pose_nominal',
               'tcp_twist', 'ft_wrench', 'robot_description', 'tf_static', 'tf')

    def __init__(self, robot: RobotParams, params: PlantParams, node_params: PlantNodeParams,
                 structure: StructureParams) -> None:
        super().__init__()
        self.robot, self.params, self.node_params = robot, params, node_params
        self.structure = structure
        self.state = plant_init(robot, params, np.array(params.initial_q), structure=structure)
        self.exchange_ns = int(round(params.exchange_period * 1e9))
        self.t_ns = 0
        self.clamped_commands = 0
        # Steps integrated without a new command, or without a new process wrench, once the
        # stream has begun (held inputs: a producer that fell behind, the loop open meanwhile).
        self.stale_command_steps = self.stale_wrench_steps = 0
        self.last: PlantOutputs | None = None
        self._cmd: Held[JointCommand] = Held()
        self._wrench: Held[Any] = Held()
        self._jac: dict[int, Any] = {}
        # The TF tree of the robot's own frames (the workpiece pose is the process's).
        self._tree = tf_tree(robot, np.eye(4))
        self._tf = cdr.TfMessage(DYNAMIC_FRAMES)
        self._q_lo = [x - _Q_SLACK for x in robot.q_min]
        self._q_hi = [x + _Q_SLACK for x in robot.q_max]
        self._v_hi = [_V_SLACK * x for x in robot.v_max]
        self._v_lo = [-x for x in self._v_hi]
        n = int(round(node_params.tf_period / params.exchange_period))
        self._tf_every = max(n, 1) * self.exchange_ns if node_params.tf_period > 0 else 0

    def on_input(self, port: str, ns: int, value: Any) -> list[Out]:
        if port == 'command':
            q, v, _ = value
            if not finite(q, 6) or (len(v) and not finite(v, 6)):
                self.drop('nan', f'/joint_command: position {np.asarray(q).tolist()} velocity '
                          f'{np.asarray(v).tolist()} must be 6 finite values')
                return []
            if not within(q.tolist(), self._q_lo, self._q_hi) or (
                    len(v) and not within(v.tolist(), self._v_lo, self._v_hi)):
                self.drop('range', f'/joint_command: position {np.asarray(q).tolist()} or '
                          f'velocity {np.asarray(v).tolist()} far beyond the joint limits (more '
                          f'than {_Q_SLACK} rad, {_V_SLACK}x v_max)')
                return []
            self._cmd.put(ns, JointCommand(t=ns * 1e-9, q=q, v=v if len(v) else np.zeros(6)))
        elif port == 'wrench':
            if not finite(value, 6):
                self.drop('nan', f'/fsw/wrench: {np.asarray(value).tolist()} is not finite')
                return []
            w = value.tolist()
            f, m = math.hypot(w[0], w[1], w[2]), math.hypot(w[3], w[4], w[5])
            if f > self.params.input_force_max or m > self.params.input_torque_max:
                self.drop('range', f'/fsw/wrench: |force| {f:.4g} N, |torque| {m:.4g} N*m beyond '
                          f'input_force_max {self.params.input_force_max:g} N / '
                          f'input_torque_max {self.params.input_torque_max:g} N*m')
                return []
            self._wrench.put(ns, value)
        elif port == 'contact_jacobian':
            if not finite(value, 6):
                self.drop('nan', f'/fsw/contact_jacobian: {np.asarray(value).tolist()} must be '
                          '6 finite values')
                return []
            d = value.tolist()
            n = math.hypot(d[2], d[3], d[4])
            if not (0.0 <= d[0] <= _K_MAX and 0.0 <= d[1] <= _K_MAX and abs(n - 1.0) < 1e-3):
                self.drop('range', f'/fsw/contact_jacobian: k_d {d[0]:.4g} N/m and c_d '
                          f'{d[1]:.4g} N*s/m must lie in [0, {_K_MAX:g}], |n| = {n:.6g} '
                          'must be 1')
                return []
            self._jac[int(d[5])] = value[:5]
            for k in sorted(self._jac)[:-_JAC_KEPT]:
                del self._jac[k]
        return []

    def start(self) -> list[Out]:
        outs = self._outputs(plant_outputs(self.robot, self.params, self.state,
                                           structure=self.structure))
        static = [(0, parent, child, v) for parent, child, v in self._tree.static
                  if child != 'workpiece']
        return outs + [('robot_description', 0, urdf_xml(self.robot)),
                       ('tf_static', 0, cdr.tf_message(static))]

    def advance(self) -> list[Out]:
        """Integrate one exchange period with the newest inputs, then the outputs at the new
        time."""
        end = self.t_ns + self.exchange_ns
        hit = self._cmd.take_new(end)
        cmd = None if hit is None else hit[1]
        wrench = None
        # Never a process wrench without its linearisation (the plant extrapolates the contact
        # with it): the newest wrench whose contact Jacobian has arrived, once one ever has.
        jacs = self._jac
        got = self._wrench.take_new(end, jacs.__contains__ if jacs else None)
        if got is not None:
            ns, F = got
            jac = jacs.get(ns)
            wrench = ProcessWrench(t=ns * 1e-9, F_T_T=F) if jac is None else ProcessWrench(
                t=ns * 1e-9, F_T_T=F, k_d=float(jac[0]), c_d=float(jac[1]), n_W=jac[2:5])
        if cmd is None and self._cmd.taken >= 0:
            self.stale_command_steps += 1
        if got is None and self._wrench.taken >= 0:
            self.stale_wrench_steps += 1
        out, self.state = plant_step(self.robot, self.params, self.state, command=cmd,
                                     wrench=wrench, dt=self.params.exchange_period,
                                     structure=self.structure)
        if out.clamped:
            self.clamped_commands += 1
            self.note('warning', 'joint command beyond the joint limits: clamped')
        self.t_ns = end
        if not math.isfinite(float(out.q.sum() + out.v.sum() + out.theta.sum()
                                   + out.F_S_S.sum())):
            self.fail('state', f'plant state is not finite at {end * 1e-9:.3f} s (q = '
                      f'{out.q.tolist()})')
        return self._outputs(out)

    def _outputs(self, o: PlantOutputs) -> list[Out]:
        self.last = o
        ns = self.t_ns
        return [('clock', ns, None), ('joint_states', ns, (o.q, o.v, o.tau)),
                ('motor_states', ns, (o.theta, o.theta_dot, o.tau_m)),
                ('tcp_pose', ns, (o.p_WT, o.quat_WT)),
                ('tcp_pose_nominal', ns, (o.p_WT_nominal, o.quat_WT_nominal)),
                ('tcp_twist', ns, o.V_WT), ('ft_wrench', ns, o.F_S_S)] + (
                    [('tf', ns, self._tf.pack(ns, dynamic_transforms(self._tree, o.q)))]
                    if self._tf_every and ns % self._tf_every == 0 else [])

    def stats(self) -> dict[str, int]:
        out = super().stats()
        out.update(clamped_commands=self.clamped_commands,
                   stale_command_steps=self.stale_command_steps,
                   stale_wrench_steps=self.stale_wrench_steps)
        return out
