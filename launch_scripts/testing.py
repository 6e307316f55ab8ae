"""Test your own node against the cell, in-process, with pytest: :class:`Cell`.

The cell of a scenario — plant, process, trajectory generator, force controller, and the
optional nodes the scenario runs — built in *your test's* rclpy Context, with any node but the
plant replaced by a node of yours, and stepped deterministically the way the lockstep runner
steps it: each exchange period of 4 ms completes (every message published in it processed by
every subscriber, yours included) before the next. Two runs give identical messages.

Your node is a plain ``rclpy.node.Node`` — no project base class. It must publish what the rest
of the graph consumes from the node it replaces (for ``force_controller``: ``/rsi/correction``,
``geometry_msgs/Vector3Stamped`` in frame ``tool``, stamped with the F/T sample's stamp; its
``/force_controller/state`` is optional), run on sim time (``use_sim_time``), and meet the one
requirement of the lockstep harness: it publishes from subscription callbacks, not timers
(``launch_scripts.runners.lockstep.instrument`` refuses a node with a timer)::

    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from launch_scripts.testing import Cell

    def test_my_controller_holds_7_kN(tmp_path):
        ctx = Context()
        rclpy.init(context=ctx)
        try:
            mine = MyController(context=ctx,
                                parameter_overrides=[Parameter('use_sim_time', value=True)])
            with Cell('short_weld', context=ctx, replace={'force_controller': mine},
                      keep=['/fsw/wrench'], bag=tmp_path / 'bag') as cell:
                cell.run_until(17.0)
                forces = [-m.wrench.force.z for _, m in cell.messages('/fsw/wrench')]
        finally:
            mine.destroy_node()
            rclpy.try_shutdown(context=ctx)

What each replaceable node must publish: :func:`required_topics`. The messages of every topic
are those the cell publishes (the same bytes a bag records); :meth:`Cell.latest` and
:meth:`Cell.messages` give them as rclpy message objects.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from rclpy.context import Context
from rclpy.node import Node

from launch_scripts.graph.description import CELL
from launch_scripts.graph.scenario import Scenario
from launch_scripts.runners.lockstep import LockstepCell


def required_topics(node: str, scenario: str | Scenario = 'short_weld') -> list[str]:
    """The topics a replacement of ``node`` must publish in ``scenario``'s graph: what the rest
    of the graph consumes from it."""
    from launch_scripts.app.run import resolve
    sc = scenario if isinstance(scenario, Scenario) else resolve(scenario)
    return sc.graph.required_outputs(node)


class Cell:
    """A scenario's cell in a test's rclpy Context, with nodes replaced, stepped in lockstep.

    Parameters
    ----------
    scenario : str or Scenario
        A shipped scenario's name, a scenario file's path, or a resolved Scenario.
    context : rclpy.context.Context
        The test's initialised context; the cell's nodes are created in it and destroyed by
        :meth:`close` (yours stay yours).
    replace : mapping, optional
        Node name -> your node taking its place (see the module docstring).
    overrides : sequence of str
        ``node.param:=value`` as on the command line.
    duration : float, optional
        [s] of sim time instead of the scenario's (:meth:`run_until` stops there).
    bag : path, optional
        Record the cell's topics into a rosbag2 MCAP bag there (must not exist).
    keep : iterable of str
        Topics whose every message :meth:`messages` returns (the others keep their latest).
    """

    def __init__(self, scenario: str | Scenario, *, context: Context,
                 replace: Mapping[str, Node] | None = None, overrides: Sequence[str] = (),
                 duration: float | None = None, bag: str | Path | None = None,
                 keep: Iterable[str] = ()) -> None:
        from launch_scripts.app.run import resolve
        from launch_scripts.bags.catalogue import topics_of
        from launch_scripts.bags.writer import BagWriter, ChunkPolicy

        self.scenario = (scenario.with_overrides(overrides) if isinstance(scenario, Scenario)
                         else resolve(str(scenario), overrides, duration))
        if duration is not None and isinstance(scenario, Scenario):
            self.scenario = self.scenario.replace(duration=float(duration))
        catalogue = topics_of(self.scenario.graph)
        kept = list(keep)
        unknown = [t for t in kept if t not in catalogue]
        if unknown:
            raise ValueError(f'keep: {unknown} are not topics of the graph; topics: '
                             f'{list(catalogue)}')
        self._latest: dict[str, tuple[int, bytes]] = {}
        self._kept: dict[str, list[tuple[int, bytes]]] = {t: [] for t in kept}
        self._writer = None if bag is None else BagWriter(
            Path(bag), dict(catalogue), chunking=ChunkPolicy(period=0.0))
        latest, kept_lists, writer = self._latest, self._kept, self._writer

        def tap(topic: str, ns: int, raw: bytes) -> None:
            latest[topic] = (ns, raw)
            lst = kept_lists.get(topic)
            if lst is not None:
                lst.append((ns, raw))
            if writer is not None and topic in catalogue:
                writer.write(topic, ns, raw)

        try:
            self._cell = LockstepCell(self.scenario, context, tap=tap, replace=replace,
                                      check_foreign=False)
            self._cell.start()
        except BaseException:
            if self._writer is not None:
                self._writer.close()
            raise

    # --- stepping ------------------------------------------------------------------------------

    @property
    def t(self) -> float:
        """Sim time [s]."""
        return self._cell.t_ns * 1e-9

    def step(self, n: int = 1) -> None:
        """``n`` exchange periods (4 ms each by default), each complete before the next."""
        self._cell.step(n)

    def run_until(self, t: float) -> None:
        """Step until sim time ``t`` [s] (at most the scenario's duration), or until a node of
        the cell reports an error (a refused program, a state gone NaN)."""
        end = min(float(t), self.scenario.duration)
        period = self._cell.period
        while self.t + 0.5 * period < end and not self._cell.failed:
            self.step()

    # --- what the cell published -----------------------------------------------------------

    def latest(self, topic: str) -> tuple[int, Any] | None:
        """``(stamp_ns, message)`` of the newest message on ``topic`` (an rclpy message
        object), or None."""
        hit = self._latest.get(topic)
        return None if hit is None else (hit[0], self._decode(topic, hit[1]))

    def messages(self, topic: str) -> list[tuple[int, Any]]:
        """Every ``(stamp_ns, message)`` of a topic named in ``keep``, in publication order."""
        if topic not in self._kept:
            raise KeyError(f'{topic!r} was not kept; pass keep=[{topic!r}, ...] to Cell')
        return [(ns, self._decode(topic, raw)) for ns, raw in self._kept[topic]]

    def raw(self, topic: str) -> list[tuple[int, bytes]]:
        """Every ``(stamp_ns, cdr)`` of a kept topic: the bytes a bag records."""
        return list(self._kept[topic])

    def _decode(self, topic: str, raw: bytes) -> Any:
        from rclpy.serialization import deserialize_message

        from launch_scripts.ros.msgconv import msg_class
        return deserialize_message(raw, msg_class(self.scenario.graph.topic(topic).msgtype))

    def reports(self) -> tuple[dict[str, dict[str, int]], dict[str, list[str]],
                               dict[str, list[str]]]:
        """``(node_stats, errors, faults)`` of the cell's nodes (a replacement's stats: the
        messages it published per topic)."""
        return self._cell.reports()

    # --- the end -------------------------------------------------------------------------------

    def close(self) -> None:
        """Close the bag and destroy the cell's own nodes (idempotent)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        self._cell.close()

    def __enter__(self) -> Cell:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ['Cell', 'CELL', 'required_topics']
