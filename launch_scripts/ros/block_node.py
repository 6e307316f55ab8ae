"""The one rclpy node of the cell: a thin adapter around a block, built from its NodeSpec.

For the node's :class:`~launch_scripts.graph.description.NodeSpec` the adapter declares the
parameters of its params dataclasses (read-only, with ranges: ``launch_scripts.ros.params``),
builds the block, subscribes every input topic *raw* (the CDR bytes), decodes them with the
topic's codec (``launch_scripts.graph.description.codec``: type, frame, joint names checked),
passes ``(port, stamp, value)`` to the block, and publishes what the block returns as CDR bytes
(no message objects). A message of a type without a stamp (std_msgs) is stamped with the node's
sim time at receipt. A message
the codec refuses is dropped and counted by reason in the block; the block's notes are logged
(throttled to one a second per level). Services call the block methods the NodeSpec names. An
optional output (a stream for an optional node) is published as ``output.optional`` says: the
topics a runner's graph consumes, or (``auto``, a node started alone) while something
subscribes it.

QoS (``launch_scripts.ros.qos``): publishers offer the topic's kind (``sensor``: reliable depth
100, ``event``: transient local, ``clock``: best effort); subscriptions use the same, except
where the catalogue says otherwise (``/clock`` is subscribed best effort so that both the
plant's reliable clock and a bag player's best-effort clock match).

:class:`TimeMasterNode` adds what the time master needs: :meth:`~TimeMasterNode.advance` for the
lockstep harness, and in live mode a wall-clock timer that paces it, started once the graph
has matched its outputs.
"""

from __future__ import annotations

import inspect
import os
from pathlib import Path
import sys
import time
from typing import Any, Callable, ClassVar

from rclpy.clock import Clock, ClockType

from launch_scripts.common.errors import BadMessage
from launch_scripts.common.paramspec import as_dict
from launch_scripts.graph.description import CELL, codec, Graph, NodeSpec
from launch_scripts.ros import qos
from launch_scripts.ros.msgconv import msg_class
from launch_scripts.ros.node import CountingNode
from launch_scripts.ros.params import declare_params, topic_counts

#: Out-of-horizon trigger stamps in a row, following each other, that make a jump of sim time.
JUMP_CONFIRM = 3
_QOS = {'sensor': qos.SENSOR, 'event': qos.EVENT, 'clock': qos.CLOCK}
#: [ns] outputs stamped up to here (two exchanges of 4 ms) answer the graph's first exchange
#: in a live run: a gap before them is the start-up, not a stall.
WARM_UP_NS = 8_000_000
_SUB_QOS = {'sensor': qos.SENSOR, 'event': qos.EVENT_SUB, 'clock': qos.CLOCK_STEPS}


class BlockNode(CountingNode):
    """A node of ``graph`` named :attr:`node_name` (or ``spec``) around its block.

    Parameters
    ----------
    spec : NodeSpec, optional
        The node; default ``graph.node(node_name)``.
    graph : Graph
        Where the topics are described (default the cell).
    tap : callable, optional
        ``tap(topic, stamp_ns, cdr)`` gets every output's bytes (the lockstep runner's
        in-process recorder).
    dds_topics : set of str, optional
        The outputs published over DDS (default all); the others go to ``tap`` only.
    sim_clock : callable, optional
        Sim time [ns] that stamps a type without a stamp at receipt (default: the node's ROS
        clock, ``use_sim_time``); the lockstep runner passes the time master's.
    **node_kwargs
        Passed to ``rclpy.node.Node`` (``context``, ``parameter_overrides``, ...).
    """

    node_name: ClassVar[str] = ''

    def __init__(self, spec: NodeSpec | None = None, *, graph: Graph = CELL,
                 tap: Callable[[str, int, bytes], None] | None = None,
                 dds_topics: set[str] | None = None,
                 sim_clock: Callable[[], int] | None = None, **node_kwargs: Any) -> None:
        spec = spec or graph.node(self.node_name)
        super().__init__(spec.name, **node_kwargs)
        classes = spec.param_classes()
        params = declare_params(self, *classes)
        # The ports the parameters call for (e.g. RSI Ethernet's with rsi.transport: udp).
        spec = spec.configured({prefix + k: v for (_, prefix), p in zip(classes, params)
                                for k, v in as_dict(p).items()})
        self.spec = spec
        self.block = spec.new_block(params)
        inputs, outputs = params[-2:]
        self.horizon_ns = int(round(inputs.stamp_horizon * 1e9))
        self._t_trigger: int | None = None   # newest trigger stamp taken: the node's own time
        self._t_seen = 0   # newest stamp of any stamped input taken [ns]
        self._jump: list[int] = []            # triggers in a row out of the horizon
        catalogue = graph.catalogue
        self._tap = tap
        self._sim_clock = sim_clock
        # port -> (publisher or None, encode, topic)
        self._pub: dict[str, tuple[Any, Callable[[int, Any], bytes], str]] = {}
        self._optional: set[str] = set()   # optional ports published while subscribed
        auto = 'auto' in outputs.optional
        for out in spec.outputs:
            if out.optional and not auto and out.topic not in outputs.optional:
                continue   # not consumed in this run: never published
            t = catalogue[out.topic]
            pub = None
            if dds_topics is None or out.topic in dds_topics:
                pub = self.create_publisher(msg_class(t.msgtype), out.topic, _QOS[t.qos])
            self._pub[out.port] = (pub, codec(t).encode, out.topic)
            if out.optional and auto:
                self._optional.add(out.port)
        self._subs: dict[str, Any] = {}
        for inp in spec.inputs:
            t = catalogue[inp.topic]
            self._subs[inp.topic] = self.create_subscription(
                msg_class(t.msgtype), inp.topic,
                self._callback(inp.port, codec(t).decode, not t.stamped, inp.role == 'trigger'),
                _SUB_QOS[t.sub_qos or t.qos], raw=True)
        for srv in spec.services:
            self._service(srv.name, srv.srvtype, getattr(self.block, srv.method))
        # Live runs: report ready once every publisher has the readers the graph needs and
        # every subscription the publishers it needs (both sides of each match: a reliable
        # message sent before the reader has matched its writer is not delivered).
        self._readers = topic_counts(outputs.readers)
        unknown = sorted(set(self._readers) - {o.topic for o in spec.outputs}
                         - set(self._subs))
        if unknown:
            raise ValueError(f"{spec.name}: parameter 'output.readers' names {unknown}, "
                             'neither outputs nor inputs of the node')
        if self._readers and os.environ.get('FSW_CELL_COUNTS_DIR'):
            self._ready_timer = self.create_timer(
                0.01, self._check_ready, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._out_last: float | None = None   # wall time of the last publication
        self._gap_max = 0.0                    # longest wall gap between two [s]
        self._gap_at_ns = 0                    # stamp of the first output after it
        self._log_next: dict[str, float] = {}   # level -> when the next note may be logged
        self._log_left: dict[str, int] = {}     # level -> notes not logged since
        # rclpy's logger finds its caller with inspect.getframeinfo, whose first call maps
        # every loaded module to its file (~20-40 ms): done here, not in the first callback
        # that has something to say.
        inspect.getmodule(sys._getframe())
        self._log_notes()

    def _callback(self, port: str, decode: Callable[[bytes], tuple[int, Any]],
                  at_receipt: bool, trigger: bool) -> Callable[[bytes], None]:
        block = self.block

        def on_message(raw: bytes) -> None:
            try:
                ns, value = decode(raw)
            except BadMessage as exc:
                block.refuse(port, exc.reason, str(exc))
                self._log_notes()
                return
            if at_receipt:
                # A type without a stamp: the node's sim time stamps it, or the newest stamp
                # the node has taken when its clock lags (live: /clock(t) taken after an event
                # that followed it, the event still belongs after t).
                ns = max(self.sim_time_ns(), self._t_seen)
            else:
                why = self._screen(ns, trigger)
                if why is not None:
                    block.refuse(port, why, f'{port}: stamp {ns * 1e-9:.6f} s is {why} (node '
                                 f'time {self.own_time_ns() * 1e-9:.6f} s, horizon '
                                 f'{self.horizon_ns * 1e-9:g} s)')
                    self._log_notes()
                    return
            if not at_receipt and ns > self._t_seen:
                self._t_seen = ns
            try:
                outs = block.take(port, ns, value)
            except Exception as exc:  # no input may crash the node
                block.refuse(port, 'exception', f'{port}: {type(exc).__name__}: {exc}',
                             taken=True)
                self._log_notes()
                return
            self.publish_outputs(outs)
        return on_message

    def _check_ready(self) -> None:
        """Write ``<counts dir>/<node>.ready`` once each output has matched its readers and
        each input its writers."""
        pubs = {topic: pub for pub, _, topic in self._pub.values() if pub is not None}
        if any(pubs[t].get_subscription_count() < n if t in pubs else
               t in self._subs and self._subs[t].get_publisher_count() < n
               for t, n in self._readers.items()):
            return
        folder = Path(os.environ['FSW_CELL_COUNTS_DIR'])
        (folder / f'{self.get_name()}.ready').write_text('ready\n')
        self.destroy_timer(self._ready_timer)

    def sim_time_ns(self) -> int:
        """Sim time [ns]: ``sim_clock`` when given, else the node's ROS clock."""
        if self._sim_clock is not None:
            return int(self._sim_clock())
        return int(self.get_clock().now().nanoseconds)

    def own_time_ns(self) -> int:
        """The node's own time [ns]: its newest trigger stamp, else its sim clock."""
        if self._t_trigger is not None:
            return self._t_trigger
        return self.sim_time_ns()

    def _screen(self, ns: int, trigger: bool) -> str | None:
        """Why a stamp is refused (``future``, ``past``), or None.

        A stamp more than ``input.stamp_horizon`` ahead of the node's own time, or behind it,
        is refused. For triggers, :data:`JUMP_CONFIRM` such stamps in a row that follow each
        other (non-decreasing, within the horizon) are a jump of sim time — a bag replayed in
        a loop, a restarted simulation: the node takes the new time and clears its held inputs
        (as ROS nodes do on a time jump). One stray message can never move the node's time.
        """
        h = self.horizon_ns
        last = self._t_trigger
        if last is None:
            ref = self.sim_time_ns()
            out = ref and (ns > ref + h or ns < ref - h)
        else:
            ref = last
            out = ns > last + h or ns < last - h
        if not trigger:
            ref = self.own_time_ns()
            return 'future' if ns > ref + h else 'past' if ns < ref - h else None
        if not out:
            self._jump.clear()
            self._t_trigger = ns if last is None else max(last, ns)
            return None
        run = self._jump
        if run and not (run[-1] <= ns <= run[-1] + h):
            run.clear()
        run.append(ns)
        if len(run) < JUMP_CONFIRM:
            return 'future' if ns > ref else 'past'
        run.clear()
        self.block.reset_inputs()
        self.get_logger().warning(f'sim time jumped from {ref * 1e-9:.3f} s to '
                                  f'{ns * 1e-9:.3f} s: held inputs cleared')
        self._t_trigger = ns
        return None

    def _service(self, name: str, srvtype: str, method: Callable[..., tuple[bool, str]]
                 ) -> None:
        cls = msg_class(srvtype)
        takes_data = srvtype.endswith('/SetBool')

        def on_request(request: Any, response: Any) -> Any:
            ok, text = method(bool(request.data)) if takes_data else method()
            response.success, response.message = ok, text
            self._log_notes()
            return response
        self.create_service(cls, name, on_request)

    def publish_outputs(self, outs: list[tuple[str, int, Any]]) -> None:
        """Publish the block's outputs (CDR bytes) and log its notes. Outside the lockstep
        harness the longest wall-clock gap between two publications is kept (a stall)."""
        pubs, optional, tap = self._pub, self._optional, self._tap
        if outs and tap is None:
            now = time.monotonic()
            # Up to the second exchange the live plant waits for the graph's first answers
            # (TimeMasterNode.FIRST_ANSWER_WAIT): a start, not a stall.
            if self._out_last is not None and now - self._out_last > self._gap_max and \
                    outs[0][1] > WARM_UP_NS:
                self._gap_max = now - self._out_last
                self._gap_at_ns = outs[0][1]
            self._out_last = now
        for port, ns, value in outs:
            entry = pubs.get(port)
            if entry is None:  # an optional output this run does not publish: dropped
                continue
            pub, encode, topic = entry
            if tap is not None:
                raw = encode(ns, value)
                tap(topic, ns, raw)
                if pub is not None:
                    pub.publish(raw)
                continue
            if port in optional and not pub.get_subscription_count():
                continue  # an optional output nobody subscribes (its node does not run)
            pub.publish(encode(ns, value))
        if self.block.notes:
            self._log_notes()

    def _log_notes(self) -> None:
        """Log the block's notes: infos as they come, warnings and errors at most one a second
        per level (the next one says how many were left out). rclpy's own throttle is not
        used: every rclpy log call inspects the caller's frame, throttled or not, which a 4 ms
        cycle cannot afford."""
        notes = self.block.notes
        if not notes:
            return
        log = self.get_logger()
        now = time.monotonic()
        for level, text in notes:
            if level == 'info':
                log.info(text)
                continue
            if now < self._log_next.get(level, 0.0):
                self._log_left[level] = self._log_left.get(level, 0) + 1
                continue
            self._log_next[level] = now + 1.0
            left = self._log_left.pop(level, 0)
            if left:
                text = f'{text} ({left} more {level}s in the last second not shown)'
            (log.error if level == 'error' else log.warning)(text)
        notes.clear()

    def destroy_node(self) -> None:
        """Close what the block holds open (sockets, threads), then destroy the node."""
        self.block.close()
        super().destroy_node()

    @property
    def bad_messages(self) -> int:
        return int(self.block.bad_messages)

    def failed(self) -> bool:
        """The block reported an error: the node stops (``run_node``)."""
        return bool(self.block.errors)

    def reports(self) -> dict[str, list[str]]:
        return {'errors': list(self.block.errors.values()),
                'faults': list(self.block.faults.values())}

    def stats(self) -> dict[str, int]:
        out: dict[str, int] = self.block.stats()
        out.update(super().stats())
        if self._out_last is not None:
            out.update(output_gap_max_us=int(self._gap_max * 1e6),
                       output_gap_at_ns=self._gap_at_ns)
        return out


class TimeMasterNode(BlockNode):
    """The time master's node: :meth:`advance` for lockstep, a paced timer in live mode.

    Live mode (``lockstep: false``): once every output topic has ``wait_for_subscribers``
    matched subscriptions and all together ``wait_for_matches`` (the live runner counts them in
    the graph) and, behind the start gate, every subscription its graph shows (a replacement's;
    at most :attr:`DISCOVERED_MATCH_WAIT` seconds), the node publishes t = 0 and a steady-clock
    timer advances one exchange period every ``exchange_period / real_time_factor`` of wall
    time until ``stop_at``. A step more than one period after its slot is *late*: counted, and
    the slots re-anchored (sim time falls behind instead of bursting). Behind the start gate (a
    whole graph started by the live runner) the second step waits until every input of the
    node has brought its answer to the first (at most :attr:`FIRST_ANSWER_WAIT` seconds), and
    pacing is anchored there: the graph's first exchange is where each node's first
    computation loads what it computes with, and a paced plant would hold its first command
    meanwhile (measured: 0.32 s of it, the robot then rushing after its program into the
    plate).
    """

    #: [s] wall time the second step waits for the answers to the first.
    FIRST_ANSWER_WAIT = 10.0
    #: [s] behind the start gate, longest wait for the outputs to match every subscription the
    #: graph shows (a node of another process, ``--replace``, whose readers the runner does not
    #: count; an incompatible reader would never match).
    DISCOVERED_MATCH_WAIT = 3.0

    def __init__(self, spec: NodeSpec | None = None, **kwargs: Any) -> None:
        super().__init__(spec, **kwargs)
        npar = self.block.node_params
        self.late_steps = self.paced_steps = 0
        self.late_us = self.max_late_us = 0   # summed and largest lateness [us]
        self.max_late_at_ns = 0               # sim time of the largest
        self._paced_first: float | None = None
        self._paced_last = 0.0
        self._gate_open = npar.lockstep or not getattr(npar, 'start_gate', False)
        self._started = npar.lockstep or (npar.wait_for_subscribers == 0
                                          and npar.wait_for_matches == 0 and self._gate_open)
        self._matched_at: float | None = None
        self._gate_at = time.monotonic()      # wall time the gate opened
        self._initial_at = time.monotonic()   # wall time t = 0 was published
        # In lockstep the harness publishes t = 0 once the graph has matched (a transient-local
        # output published before would reach a late subscriber twice).
        if self._started and not npar.lockstep:
            self.publish_initial()
        if not npar.lockstep:
            self._period = self.block.params.exchange_period / npar.real_time_factor
            self._deadline: float | None = None  # anchored by the first paced step
            self.create_timer(self._period, self._on_timer,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
            if not self._gate_open:
                self.create_service(msg_class('std_srvs/srv/Trigger'), '~/start',
                                    self._on_start)

    def _unmatched(self) -> list[str]:
        """Behind the start gate: output topics with fewer matched subscriptions than this
        node's graph shows (discovered, not yet matched by the writer)."""
        if not getattr(self.block.node_params, 'start_gate', False):
            return []
        return [topic for pub, _, topic in self._pub.values() if pub is not None
                and pub.get_subscription_count() < self.count_subscribers(topic)]

    def _on_start(self, request: Any, response: Any) -> Any:
        """The start gate (``start_gate``): t = 0 once the outputs have matched."""
        self._gate_open = True
        self._gate_at = time.monotonic()
        response.success = True
        response.message = 'started' if self._started else 'starting once the outputs match'
        return response

    @property
    def t_ns(self) -> int:
        return int(self.block.t_ns)

    def own_time_ns(self) -> int:
        return int(self.block.t_ns)

    def advance(self) -> None:
        """One exchange period (the lockstep harness's step)."""
        self.publish_outputs(self.block.advance())

    def publish_initial(self) -> None:
        """Publish the t = 0 state (and /clock = 0)."""
        self.publish_outputs(self.block.start())

    def _on_timer(self) -> None:
        npar = self.block.node_params
        if not self._started:
            if not self._gate_open:
                return
            counts = [p.get_subscription_count() for p, _, _ in self._pub.values()
                      if p is not None]
            if min(counts) < npar.wait_for_subscribers or sum(counts) < npar.wait_for_matches:
                self._matched_at = None
                return
            if self._unmatched() and time.monotonic() - self._gate_at < \
                    self.DISCOVERED_MATCH_WAIT:
                # A replacement's subscriptions (its F/T input) are not in the runner's counts:
                # the first samples must not go out before they matched (a --replace run's
                # PI controller missed 0.85 s of them in CI, and its corrections with them).
                self._matched_at = None
                return
            # A topic with several readers passes at its first match: give the others a moment
            # (endpoint discovery reaches every participant at about the same time). Behind
            # the start gate the runner has seen every subscription of the graph already, but
            # a best-effort reader (the recorder's /clock) can still miss what is sent right
            # after the match: without these 0.1 s a live run lost its first 20 /clock
            # messages in the recorder (a fresh-clone CI run).
            now = time.monotonic()
            if self._matched_at is None:
                self._matched_at = now
            if now - self._matched_at < (0.1 if getattr(npar, 'start_gate', False) else 1.0):
                return
            self._started = True
            self.publish_initial()
            self._initial_at = time.monotonic()
            return
        if self.paced_steps == 1 and getattr(npar, 'start_gate', False) and \
                time.monotonic() - self._initial_at < self.FIRST_ANSWER_WAIT:
            got = self.block.received
            if not all(got.get(i.port, 0) for i in self.spec.inputs):
                self._deadline = None   # the slots are anchored once the answers are in
                return
        stop_ns = int(round(npar.stop_at * 1e9))
        if stop_ns and self.t_ns >= stop_ns:
            return
        now = time.monotonic()
        if self._deadline is None:
            self._deadline = now
        elif now > self._deadline + self._period:
            late_us = int((now - self._deadline) * 1e6)
            self.late_steps += 1
            self.late_us += late_us
            if late_us > self.max_late_us:
                self.max_late_us, self.max_late_at_ns = late_us, self.t_ns
            self._deadline = now
        self._deadline += self._period
        if self._paced_first is None:
            self._paced_first = now
        self._paced_last = now
        self.paced_steps += 1
        self.advance()

    @property
    def paced_wall_us(self) -> int:
        """Wall time [µs] from the first to the last paced step (``paced_steps - 1`` exchange
        periods of sim time went by in it)."""
        if self._paced_first is None:
            return 0
        return int(round((self._paced_last - self._paced_first) * 1e6))

    def stats(self) -> dict[str, int]:
        out = super().stats()
        out.update(late_steps=self.late_steps, paced_steps=self.paced_steps,
                   paced_wall_us=self.paced_wall_us, late_us=self.late_us,
                   max_late_us=self.max_late_us, max_late_at_ns=self.max_late_at_ns)
        return out


def node_class(spec: NodeSpec) -> type[BlockNode]:
    """The adapter class for ``spec`` (the time master's or the plain one)."""
    return TimeMasterNode if spec.time_master else BlockNode


__all__ = ['BlockNode', 'node_class', 'TimeMasterNode']
