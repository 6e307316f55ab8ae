"""The verdict of a run: ``ok``, ``fault``, ``interrupted`` or ``failed``, with the reasons.

A run that went wrong must never look like a success. :func:`verdict` looks at what the run
saw — the errors and faults the nodes' blocks reported (``launch_scripts.common.block``), the
recorder's counts against the publishers', the processes that died, the late plant steps —
and returns the status and one line per reason, with the sim time where there is one:

- ``failed``: a node died or refused to work (e.g. a program refused before any motion), a
  state or a recorded value turned NaN/inf, messages were lost or foreign messages recorded
  (another graph in the same ROS domain), too many late plant steps in a live run (by count
  or by time), a node dropped more than :data:`DROP_BUDGET` of an input, the program asked
  for force control but the controller never closed the loop (or left it open for more than
  :data:`LOOP_OPEN_BUDGET` of that time; a controller of another process, ``--replace``: the
  trajectory generator went without a fresh correction for more than that), a node of a
  live run stalled (no output, or a plant step late, for more than :data:`STALL_PERIODS`
  exchange periods), or the plant of a live run integrated more than
  :data:`HELD_INPUT_BUDGET` of its steps with an input held from an earlier cycle (its producer
  answered late: the loop ran with an extra cycle of delay);
- ``fault``: the process or the controller latched a fault (plunge through, force limit: the
  cell retracted as it should, but the weld is not good), or the filtered force error under
  force control exceeded the scenario's tolerance;
- ``interrupted``: stopped by Ctrl-C/SIGTERM before the end;
- ``ok``: none of these.

``fsw-cell run`` exits with 0 only for ``ok`` (``--allow-fault``: also for ``fault``). Pure.
"""

from __future__ import annotations

from typing import Mapping, Sequence

STATUSES = ('ok', 'fault', 'interrupted', 'failed')
#: Live runs: largest share of late plant steps (and of late time in the paced wall time)
#: that still counts as real time [est: soft real time on a general-purpose kernel, the
#: budget of the loop's other rules (:data:`DROP_BUDGET`, :data:`LOOP_OPEN_BUDGET`); idle runs
#: of this 2-core machine measured 0-3 late steps of 4 250, one in nine 1.8 %; a stall longer
#: than :data:`STALL_PERIODS` fails on its own].
LATE_STEP_BUDGET = 0.01
#: Largest share of one input port's messages a node may drop (by any reason).
DROP_BUDGET = 0.01
#: Largest share of the time force control was requested that the controller may spend out
#: of closed loop (idle, or holding with a stale stream); the switching itself takes a cycle.
LOOP_OPEN_BUDGET = 0.01
#: A node that publishes nothing for more than this many exchange periods of wall time while
#: the graph runs has stalled (live runs; the plant: a step this late).
STALL_PERIODS = 25
#: Live runs: largest share of the plant's paced steps integrated with one input (the joint
#: command, the process wrench) held from an earlier cycle [est: 8 s of short_weld on this
#: 2-core machine held the wrench in 0-13 of 2 000 steps idle, the axial force within 173 N of
#: the direct run's; beside one CPU-burning process in 142-197 (7-10 %), 229-415 N off; beside
#: two in 440-505, up to 888 N off. A wrench held a cycle too long in the stiff contact loop is
#: what grows into the force spikes of loaded live runs].
HELD_INPUT_BUDGET = 0.05


def _loop(stats: Mapping[str, Mapping[str, int]]) -> list[str]:
    """Failures of the force loop: requested but never closed, or open too long."""
    requested = sum(s.get('force_control_requested_ms', 0) for s in stats.values())
    ctrl = [(n, s) for n, s in sorted(stats.items()) if 'force_control_active_ms' in s]
    if not requested:
        return []
    if not ctrl:
        # No controller of ours (``--replace``): the loop as the trajectory generator saw it,
        # a fresh correction at each cycle of force control.
        return [f'{node}: no fresh /rsi/correction for {ms * 1e-3:.3f} s '
                f'({100 * ms / requested:.1f} %) of the {requested * 1e-3:.3f} s force control '
                f'was requested (budget {100 * LOOP_OPEN_BUDGET:.0f} %): the force loop was open'
                for node, s in sorted(stats.items())
                if (ms := s.get('force_control_stale_correction_ms', 0))
                > LOOP_OPEN_BUDGET * requested]
    out = []
    for node, s in ctrl:
        closed = s['force_control_active_ms'] + s.get('force_control_fault_ms', 0)
        if not closed:
            out.append(f'{node}: force control was requested for {requested * 1e-3:.3f} s but '
                       'the controller never closed the loop (never active with fresh force '
                       'samples)')
        elif requested - closed > LOOP_OPEN_BUDGET * requested:
            open_ms = requested - closed
            out.append(f'{node}: out of closed loop for {open_ms * 1e-3:.3f} s '
                       f'({100 * open_ms / requested:.1f} %) of the {requested * 1e-3:.3f} s '
                       f'force control was requested (budget {100 * LOOP_OPEN_BUDGET:.0f} %)')
    return out


def _drops(stats: Mapping[str, Mapping[str, int]]) -> list[str]:
    """Nodes that dropped more than :data:`DROP_BUDGET` of an input port's messages."""
    out = []
    for node, s in sorted(stats.items()):
        reasons = ', '.join(f'{k[8:]} {v}' for k, v in sorted(s.items())
                            if k.startswith('dropped_') and v)
        for key, n in sorted(s.items()):
            if not (key.startswith('in_') and not key.endswith('_dropped')):
                continue
            lost = s.get(f'{key}_dropped', 0)
            if n and lost > DROP_BUDGET * n:
                out.append(f'{node}: dropped {lost} of {n} {key[3:]} inputs '
                           f'({100 * lost / n:.1f} %, budget {100 * DROP_BUDGET:.0f} %; by '
                           f'reason: {reasons})')
    return out


def _stalls(stats: Mapping[str, Mapping[str, int]], period: float) -> list[str]:
    """Live runs: nodes without output, or a plant step late, for more than
    :data:`STALL_PERIODS` exchange periods; late time beyond :data:`LATE_STEP_BUDGET`; held
    inputs beyond :data:`HELD_INPUT_BUDGET`."""
    limit_us = STALL_PERIODS * period * 1e6
    out = []
    for node, s in sorted(stats.items()):
        gap = s.get('output_gap_max_us', 0)
        if gap > limit_us:
            out.append(f'{node}: stalled, no output for {gap * 1e-3:.0f} ms '
                       f'({gap * 1e-6 / period:.0f} exchange periods, limit {STALL_PERIODS}) '
                       f'before {s.get("output_gap_at_ns", 0) * 1e-9:.3f} s')
        late = s.get('max_late_us', 0)
        if late > limit_us:
            out.append(f'{node}: stalled, a step {late * 1e-3:.0f} ms late '
                       f'({late * 1e-6 / period:.0f} exchange periods, limit {STALL_PERIODS}) at '
                       f'{s.get("max_late_at_ns", 0) * 1e-9:.3f} s')
        wall = s.get('paced_wall_us', 0)
        if wall and s.get('late_us', 0) > LATE_STEP_BUDGET * wall:
            out.append(f'{node}: late by {s["late_us"] * 1e-3:.0f} ms in all, '
                       f'{100 * s["late_us"] / wall:.2f} % of the paced wall time (budget '
                       f'{100 * LATE_STEP_BUDGET:.1f} %)')
        steps = s.get('paced_steps', 0)
        for key, held in sorted(s.items()):
            if not (key.startswith('stale_') and key.endswith('_steps')) or not steps:
                continue
            if held > HELD_INPUT_BUDGET * steps:
                out.append(f'{node}: inputs late: the {key[6:-6]} held from an earlier cycle '
                           f'in {held} of {steps} steps ({100 * held / steps:.1f} %, budget '
                           f'{100 * HELD_INPUT_BUDGET:.0f} %): the live loop ran with an '
                           'extra cycle of delay')
    return out


def verdict(*, interrupted: bool, lost: Mapping[str, int],
            node_errors: Mapping[str, Sequence[str]], node_faults: Mapping[str, Sequence[str]],
            late_share: float | None = None, died: Sequence[str] = (),
            node_stats: Mapping[str, Mapping[str, int]] | None = None,
            live: bool = False, exchange_period: float = 0.004,
            force_error: float | None = None, force_error_tolerance: float | None = None
            ) -> tuple[str, list[str]]:
    """Status and reasons of a run.

    Parameters
    ----------
    interrupted : bool
        Stopped by a signal before its duration.
    lost : mapping
        Topic -> published minus recorded (negative: more recorded than published).
    node_errors, node_faults : mapping
        Node -> the errors and the faults it reported (the first of each, with sim time; a
        block reports a state or an output that is not finite as an error).
    late_share : float or None
        Live runs: late plant steps / plant steps.
    died : sequence of str
        Node processes that exited before the end, with why.
    node_stats : mapping, optional
        Node -> its counters (``launch_scripts.common.block.Block.stats`` and the adapter's):
        inputs received and dropped per port, the force loop's requested and closed time,
        output gaps and plant lateness.
    live : bool
        A live run (stalls are judged on wall time).
    exchange_period : float
        [s], the unit of :data:`STALL_PERIODS`.
    force_error, force_error_tolerance : float or None
        The filtered axial force error RMS under force control [N] (the report's
        ``force_error_rms_filtered``) and the scenario's tolerance for it: beyond it, a fault.
    """
    stats = node_stats or {}
    failed: list[str] = list(died)
    for node, errors in sorted(node_errors.items()):
        failed += [f'{node}: {e}' for e in errors]
    gone = {t: n for t, n in lost.items() if n > 0}
    foreign = {t: -n for t, n in lost.items() if n < 0}
    if gone:
        failed.append(f'messages lost: {gone}')
    if foreign:
        failed.append(f'foreign messages recorded (another graph in this ROS domain?): {foreign}')
    if late_share is not None and late_share > LATE_STEP_BUDGET:
        failed.append(f'late plant steps: {100 * late_share:.2f} % of the steps (budget '
                      f'{100 * LATE_STEP_BUDGET:.1f} %): the live run did not hold real time')
    failed += _loop(stats) + _drops(stats)
    if live:
        failed += _stalls(stats, exchange_period)
    faults = [f'{node}: {f}' for node, fs in sorted(node_faults.items()) for f in fs]
    if (force_error is not None and force_error_tolerance is not None
            and force_error > force_error_tolerance):
        faults.append(f'force error {force_error:.1f} N RMS (5 Hz filtered) under force control, '
                      f"beyond the scenario's tolerance of {force_error_tolerance:g} N")
    if failed:
        return 'failed', failed + faults
    if faults:
        return 'fault', faults
    if interrupted:
        return 'interrupted', ['stopped by a signal before the end of the scenario']
    return 'ok', []


def exit_code(status: str, *, allow_fault: bool = False) -> int:
    """Process exit status of a run: 0 ok, 130 interrupted, 3 fault, 1 failed."""
    if status == 'ok' or (status == 'fault' and allow_fault):
        return 0
    return {'interrupted': 130, 'fault': 3}.get(status, 1)
