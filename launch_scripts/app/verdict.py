"""The verdict of a run: ``ok``, ``fault``, ``interrupted`` or ``failed``, with the reasons.

A run that went wrong must never look like a success. :func:`verdict` looks at what the run
saw — the errors and faults the nodes' blocks reported (``launch_scripts.common.block``), the
recorder's counts against the publishers', the processes that died, the late plant steps —
and returns the status and one line per reason, with the sim time where there is one:

- ``failed``: a node died or refused to work (e.g. a program refused before any motion), a
  state or a recorded value turned NaN/inf, messages were lost or foreign messages recorded
  (another graph in the same ROS domain), too many late plant steps in a live run;
- ``fault``: the process or the controller latched a fault (plunge through, force limit: the
  cell retracted as it should, but the weld is not good);
- ``interrupted``: stopped by Ctrl-C/SIGTERM before the end;
- ``ok``: none of these.

``fsw-cell run`` exits with 0 only for ``ok`` (``--allow-fault``: also for ``fault``). Pure.
"""

from __future__ import annotations

from typing import Mapping, Sequence

STATUSES = ('ok', 'fault', 'interrupted', 'failed')
#: Live runs: largest share of late plant steps that still counts as real time.
LATE_STEP_BUDGET = 0.001


def verdict(*, interrupted: bool, lost: Mapping[str, int],
            node_errors: Mapping[str, Sequence[str]], node_faults: Mapping[str, Sequence[str]],
            late_share: float | None = None, died: Sequence[str] = ()) -> tuple[str, list[str]]:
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
    """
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
    faults = [f'{node}: {f}' for node, fs in sorted(node_faults.items()) for f in fs]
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
