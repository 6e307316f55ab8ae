"""Block of the ``deflection_compensator`` node: online compensation of the TCP deflection.

Ports (topics in ``launch_scripts.graph.description``):

- in ``ft_wrench`` (F/T sensor, ft_sensor frame [N, N·m]), ``joint_states`` and
  ``motor_states`` (link and motor side [rad]): triggers, paired by stamp: the compensator
  computes at ``t`` once all three stamped ``t`` have arrived (``fsw_robot_sim.deflection``);
  ``tcp_pose_programmed`` (world) and ``offset`` (the pre-deformation the program applies,
  tool x-y [m]): held, the newest stamped strictly before ``t`` (the programmed travel in the
  tool frame is the difference of the two newest programmed poses);
- out at ``t``: ``correction`` (tool frame [m], x-y; z = 0: the force controller owns the tool
  axis), which the trajectory generator adds to the RSI correction with its own bounds, rate
  limits and hold-then-zero rule.

An input the core refuses (NaN, beyond the force, torque or joint-deflection limits) is dropped
and counted; the compensator then holds, and zeroes after ``hold_time``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from fsw_robot_sim import frames
from fsw_robot_sim.deflection import compensator_init, compensator_step, CompensatorParams
from fsw_robot_sim.description import RobotParams
from launch_scripts.common.block import Block, Held, Out

_FIRST_DT = 0.004   # [s] dt of the first cycle (no previous one)
_Q_SLACK = 0.5      # [rad] a joint angle this far beyond its limit is not a real reading
_POSITION_MAX = 10.0    # [m] a programmed TCP this far from the cell origin is no pose of it
_OFFSET_MAX = 0.1       # [m] a programmed pre-deformation this large is no deflection
_TRAVEL_DT_NS = 500_000  # [ns] programmed poses at least this far apart give the travel


class DeflectionBlock(Block):
    """Wraps ``fsw_robot_sim.deflection`` (see the module docstring)."""

    inputs = ('ft_wrench', 'joint_states', 'motor_states', 'tcp_pose_programmed', 'offset')
    outputs = ('correction',)

    def __init__(self, robot: RobotParams, params: CompensatorParams) -> None:
        super().__init__()
        self.robot, self.params = robot, params
        self._q_lo = np.array(robot.q_min) - _Q_SLACK
        self._q_hi = np.array(robot.q_max) + _Q_SLACK
        self.state = compensator_init(robot, params)
        self.last_ns: int | None = None
        self._now: dict[str, dict[int, Any]] = {'ft_wrench': {}, 'joint_states': {},
                                                'motor_states': {}}
        self._prog: Held[Any] = Held()
        self._offset: Held[Any] = Held()

    def on_input(self, port: str, ns: int, value: Any) -> list[Out]:
        if port in self._now:
            v = np.asarray(value if port == 'ft_wrench' else value[0], dtype=np.float64)
            why = self._refused(port, v)
            if why is not None:
                self.drop(*why)
                return []
            self._now[port][ns] = v
            return self._try(ns)
        if port == 'tcp_pose_programmed':
            p, quat = value
            if not (np.isfinite(p).all() and np.isfinite(quat).all()):
                self.drop('nan', f'tcp_pose_programmed: {p.tolist()} {quat.tolist()} not finite')
                return []
            if float(p @ p) > _POSITION_MAX ** 2 or abs(
                    math.sqrt(float(quat @ quat)) - 1.0) > 1e-6:
                self.drop('range', f'tcp_pose_programmed: |p| {np.linalg.norm(p):.4g} m (at '
                          f'most {_POSITION_MAX} m), |quat| {np.linalg.norm(quat):.9g} (1)')
                return []
            self._prog.put(ns, value)
        elif port == 'offset':
            if not np.all(np.isfinite(value)):
                self.drop('nan', f'offset: {value.tolist()} is not finite')
                return []
            if float(np.abs(value).max()) > _OFFSET_MAX:
                self.drop('range', f'offset: {value.tolist()} m beyond {_OFFSET_MAX} m')
                return []
            self._offset.put(ns, value)
        return []

    def _refused(self, port: str, v: Any) -> tuple[str, str] | None:
        """(reason, text) when a trigger input is not a sample of the real robot."""
        if v.shape != (6,) or not np.isfinite(v).all():
            return 'nan', f'{port}: {v.tolist()} must be 6 finite values'
        if port == 'ft_wrench':
            if float(np.abs(v[:3]).max()) > self.params.force_max or float(
                    np.abs(v[3:]).max()) > self.params.torque_max:
                return 'range', (f'ft_wrench: {v.tolist()} beyond force_max '
                                 f'{self.params.force_max:g} N / torque_max '
                                 f'{self.params.torque_max:g} N*m')
        elif (v < self._q_lo).any() or (v > self._q_hi).any():
            return 'range', f'{port}: {v.tolist()} beyond the joint limits by > {_Q_SLACK} rad'
        return None

    def _travel(self, ns: int) -> Any:
        """Programmed TCP velocity in the tool frame [m/s] from the two newest programmed
        poses stamped before ``ns`` (None with fewer than two)."""
        newest = self._prog.newest_before(ns)
        if newest is None:
            return None
        older = self._prog.newest_before(newest[0] - _TRAVEL_DT_NS)
        if older is None:
            return None
        (t1, (p1, quat1)), (t0, (p0, _)) = newest, older
        R = frames.rot_from_quat(quat1)
        return R.T @ ((p1 - p0) / ((t1 - t0) * 1e-9))

    def _try(self, ns: int) -> list[Out]:
        now = self._now
        if any(ns not in d for d in now.values()):
            return []
        F, q, q_motor = (now[k].pop(ns) for k in ('ft_wrench', 'joint_states', 'motor_states'))
        for port, d in now.items():
            for k in [k for k in d if k <= ns]:
                del d[k]
                self.drop('unpaired', f'{port} stamped {k * 1e-9:.6f} s never got its pair')
        if self.last_ns is not None and ns <= self.last_ns:
            return []
        dt = _FIRST_DT if self.last_ns is None else (ns - self.last_ns) * 1e-9
        offset = self._offset.before(ns)
        travel = self._travel(ns)
        try:
            out, self.state = compensator_step(
                self.params, self.state, t=ns * 1e-9, F_S_S=F, q=q, q_motor=q_motor,
                offset_T=None if offset is None else np.asarray(offset)[:2], travel_T=travel,
                dt=dt)
        except ValueError as exc:
            self.drop('range', str(exc))
            out, self.state = compensator_step(self.params, self.state, t=ns * 1e-9, dt=dt)
        self.last_ns = ns
        return [('correction', ns, out.correction_T)]
