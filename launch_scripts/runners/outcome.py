"""What a run of the graph returns, whatever the mode (pure data)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable


@dataclass
class RunOutcome:
    """Counts and reports of one run.

    Attributes
    ----------
    published, recorded : dict
        Topic -> messages the nodes published / the bag holds.
    interrupted : bool
        Stopped by SIGINT/SIGTERM before its duration.
    sim_time : float
        Sim time reached [s].
    node_stats : dict
        Node -> its integer counters (``bad_messages``, ``dropped_<reason>``, ``late_steps``, ...).
    errors, faults : dict
        Node -> the errors and faults its block reported (``launch_scripts.common.block``).
    died : list of str
        What ended the run as failed outside the blocks: node processes that exited before the
        end, with why (live mode), another graph found in the domain during the run.
    loop_wall_time : float
        Wall time [s] of the exchanges alone, from t = 0 to the last one (start-up and shutdown
        excluded; 0 where not measured).
    replaced : dict
        Node of the graph -> what took its place (``--replace``).
    startup_wall_time : float
        Live runs: wall time [s] from the command's start to the first ``/clock`` (t = 0, the
        first ``/joint_states``); 0 where not measured.
    startup_steps : dict
        Live runs: wall time [s] from the command's start at which the node processes were
        started, all were ready (matched), the start gate opened; empty elsewhere.
    node_start : str
        Live runs: how the node processes were started, ``fork`` (from the warmed runner) or
        ``exec`` (each executable), and why not forked; '' elsewhere.
    """

    published: dict[str, int]
    recorded: dict[str, int]
    interrupted: bool
    sim_time: float
    node_stats: dict[str, dict[str, int]] = field(default_factory=dict)
    errors: dict[str, list[str]] = field(default_factory=dict)
    faults: dict[str, list[str]] = field(default_factory=dict)
    died: list[str] = field(default_factory=list)
    loop_wall_time: float = 0.0
    replaced: dict[str, str] = field(default_factory=dict)
    startup_wall_time: float = 0.0
    node_start: str = ''
    startup_steps: dict[str, float] = field(default_factory=dict)


Reports = tuple[dict[str, dict[str, int]], dict[str, list[str]], dict[str, list[str]]]


def block_reports(blocks: Iterable[tuple[str, Any]]) -> Reports:
    """``(node_stats, errors, faults)`` of ``(node name, block)`` pairs."""
    stats: dict[str, dict[str, int]] = {}
    errors: dict[str, list[str]] = {}
    faults: dict[str, list[str]] = {}
    for name, blk in blocks:
        stats[name] = blk.stats()
        if blk.errors:
            errors[name] = list(blk.errors.values())
        if blk.faults:
            faults[name] = list(blk.faults.values())
    return stats, errors, faults
