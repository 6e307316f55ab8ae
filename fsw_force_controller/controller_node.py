"""Node ``force_controller``: the robust force law on the RSI cycle (thin wrapper of ``law``).

Subscribes
    ``/ft_sensor/wrench`` (geometry_msgs/WrenchStamped, ``ft_sensor``, N / N·m, SENSOR QoS): the
    trigger; computed when its stamp is an RSI-cycle boundary.
    ``/fsw/force_reference`` (std_msgs/Float64, N), ``/fsw/force_control_enable``
    (std_msgs/Bool), ``/fsw/fault`` (std_msgs/String, empty = none), all EVENT QoS. They carry
    no stamp: each counts as stamped with the sim time at which it was received and is used at
    the first trigger stamped strictly later (CONTRIBUTING.md stamp rule).
    ``/clock``: detects a stale force stream (no wrench for more than ``stale_cycles`` cycles):
    the correction is held, republished and a warning logged.
Publishes
    ``/rsi/correction`` (geometry_msgs/Vector3Stamped, ``tool``, m, stamp = trigger stamp).
    ``/force_controller/state`` (std_msgs/String, JSON: mode, fault, saturated, stale,
    counters).
Service
    ``/force_controller/enable`` (std_srvs/SetBool): true enables (refused while a fault is
    latched), false disables and acknowledges (resets) a latched fault.
"""

from __future__ import annotations

import json
from typing import Any

from geometry_msgs.msg import Vector3Stamped, WrenchStamped
import numpy as np
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool, Float64, String
from std_srvs.srv import SetBool

from fsw_force_controller.design import DesignSpec
from fsw_force_controller.law import (
    controller_init, controller_reset, controller_step, ControllerParams, runtime_rst)
from fsw_force_controller.loop_model import LoopParams
from launch_scripts.common import cdr
from launch_scripts.ros import qos
from launch_scripts.ros.msgconv import msg_to_ns
from launch_scripts.ros.node import CountingNode, run_node
from launch_scripts.ros.params import declare_params


class ForceControllerNode(CountingNode):

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__('force_controller', **node_kwargs)
        self.params, spec, loop = declare_params(self, ControllerParams, DesignSpec, LoopParams)
        self.period_ns = int(round(spec.rsi_period * 1e9))
        self.dt = self.period_ns * 1e-9
        self.state = controller_init(self.params, runtime_rst(self.params, spec, loop))
        self.enabled = False
        self.events: dict[str, list[tuple[int, Any]]] = {'ref': [], 'enable': [], 'fault': []}
        self.last_ns: int | None = None  # newest wrench stamp seen
        self.done_ns = -1  # newest stamp computed
        self.pub_corr = self.create_publisher(Vector3Stamped, '/rsi/correction', qos.SENSOR)
        self.pub_state = self.create_publisher(String, '/force_controller/state', qos.SENSOR)
        self.create_subscription(WrenchStamped, '/ft_sensor/wrench', self._on_wrench, qos.SENSOR)
        self.create_subscription(Float64, '/fsw/force_reference',
                                 lambda m: self._event('ref', float(m.data)), qos.EVENT)
        self.create_subscription(Bool, '/fsw/force_control_enable',
                                 lambda m: self._event('enable', bool(m.data)), qos.EVENT)
        self.create_subscription(String, '/fsw/fault',
                                 lambda m: self._event('fault', str(m.data)), qos.EVENT)
        self.create_subscription(Clock, '/clock', self._on_clock, qos.CLOCK)
        self.create_service(SetBool, '/force_controller/enable', self._on_enable)

    def _event(self, key: str, value: Any) -> None:
        self.events[key].append((self.get_clock().now().nanoseconds, value))

    def _take(self, key: str, ns: int) -> Any:
        """Newest event received strictly before ``ns`` (None if none); consumes older ones."""
        ready = [v for t, v in self.events[key] if t < ns]
        self.events[key] = [(t, v) for t, v in self.events[key] if t >= ns]
        return ready[-1] if ready else None

    def _on_enable(self, req: SetBool.Request, resp: SetBool.Response) -> SetBool.Response:
        if req.data and self.state.fault:
            resp.success = False
            resp.message = f'fault latched ({self.state.fault}); call enable false to reset'
            return resp
        if not req.data and self.state.fault:
            self.state = controller_reset(self.state)
        self.enabled = bool(req.data)
        resp.success = True
        resp.message = 'enabled' if req.data else 'disabled'
        return resp

    def _on_clock(self, msg: Clock) -> None:
        ns = msg_to_ns(msg.clock)
        if (self.last_ns is not None and ns % self.period_ns == 0 and ns > self.last_ns
                and ns - self.last_ns > self.params.stale_cycles * self.period_ns):
            self._compute(ns, None)

    def _on_wrench(self, msg: WrenchStamped) -> None:
        ns = msg_to_ns(msg.header.stamp)
        if ns % self.period_ns != 0 or ns <= self.done_ns:
            return
        f, m = msg.wrench.force, msg.wrench.torque
        F = np.array([f.x, f.y, f.z, m.x, m.y, m.z], dtype=np.float64)
        if not np.all(np.isfinite(F)):
            self.get_logger().warn(f'/ft_sensor/wrench: NaN/inf sample {F.tolist()} ignored',
                                   throttle_duration_sec=1.0)
        self._compute(ns, F)

    def _compute(self, ns: int, F: np.ndarray | None) -> None:
        enable = self._take('enable', ns)
        if enable is not None:
            self.enabled = enable
        fault = self._take('fault', ns)
        out, self.state = controller_step(
            self.params, self.state, t=ns * 1e-9, F_S_S=F, force_reference=self._take('ref', ns),
            enabled=self.enabled, process_fault=fault or None, dt=self.dt)
        self.done_ns = ns
        if F is not None:
            self.last_ns = ns
        if out.stale and self.enabled:
            self.get_logger().warn('force stream stale: correction held',
                                   throttle_duration_sec=1.0)
        if out.fault:
            self.get_logger().error(f'fault latched: {out.fault}', throttle_duration_sec=1.0)
        # CDR bytes (launch_scripts.common.cdr): the RSI-cycle streams without message objects.
        self.pub_corr.publish(cdr.vector3_stamped(ns, 'tool', out.correction_T))
        self.pub_state.publish(cdr.string(json.dumps(
            {'stamp_ns': ns, 'law': self.params.law, 'enabled': self.enabled,
             **out.to_dict()})))


def main(args: list[str] | None = None) -> None:
    run_node(ForceControllerNode, args)
