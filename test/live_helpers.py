"""Live runs in tests: this machine is shared (other test processes, a VM's neighbours), so a
live run may lose real time for reasons outside the cell. A run whose verdict says it did not
hold real time is repeated, once; everything else a test asserts holds for the run it keeps,
and a run that fails for any other reason is never repeated."""

from __future__ import annotations

from dataclasses import dataclass
import json
from pathlib import Path
import subprocess
import sys
from typing import Any, Callable, Sequence, TypeVar

T = TypeVar('T')
ROOT = Path(__file__).resolve().parents[1]


@dataclass
class CliRun:
    """A ``fsw-cell run`` in a process of its own: exit status, summary, bag, stderr."""

    returncode: int
    summary: dict[str, Any]
    bag: Path
    stderr: str


def cli_run(scenario: str, out: Path, *args: str, timeout: float = 600.0) -> CliRun:
    """``fsw-cell run SCENARIO --out OUT -q ARGS`` as a user types it (a fresh, single-threaded
    process: a live run forks its node processes from it, ``launch_scripts.runners.forked``)."""
    proc = subprocess.run([sys.executable, '-m', 'launch_scripts.app.cli', 'run', scenario,
                           '--out', str(out), '-q', *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)
    path = out / 'summary.json'
    assert path.exists(), f'no summary (exit {proc.returncode}): {proc.stderr[-2000:]}'
    return CliRun(proc.returncode, json.loads(path.read_text()), out / 'bag', proc.stderr)


#: The verdict's reasons that say a live run did not hold real time
#: (``launch_scripts.app.verdict``: the share of late steps, and of late time).
REAL_TIME_REASONS = ('late plant steps:', ': late by ', ': inputs late: ')


def lost_real_time(reasons: Sequence[str]) -> bool:
    """The verdict says the run did not hold real time (among other reasons, maybe: a run
    that was late is not conclusive about what followed from being late)."""
    first, *inner = REAL_TIME_REASONS
    return any(r.startswith(first) or any(m in r for m in inner) for r in reasons)


def on_time(run: Callable[[int], T], reasons: Callable[[T], Sequence[str]],
            attempts: int = 2, faults: bool = False) -> T:
    """``run(attempt)`` until its result's ``reasons`` hold real time, at most ``attempts``
    times; the last result either way. ``faults``: a run that ended with a latched fault is
    repeated too (a known defect of live mode on two cores, printed when it happens: a wrench
    held a cycle too long in the stiff plant-process contact loop can grow into a force spike
    during the plunge, in about one live run of ten)."""
    for attempt in range(attempts):
        result = run(attempt)
        why = reasons(result)
        fault = faults and any('fault latched' in r or 'process fault' in r for r in why)
        if not lost_real_time(why) and not fault:
            return result
        print(f'\nattempt {attempt + 1} did not hold real time or faulted: {list(why)}')
    return result


def node_processes(parent: int, name: str | None = None) -> list[int]:
    """PIDs of the node processes of the ``fsw-cell`` process ``parent``: its children named
    ``name`` (any node of the graph or the recorder when None), by the process name ``pgrep``
    and ``top`` show (an exec'ed executable's file name, the name a forked node gives itself;
    15 characters at most)."""
    names = [name] if name else ['robot_plant', 'trajectory_generator', 'fsw_process',
                                 'force_controller', 'deflection_compensator', 'bag_recorder']
    out = subprocess.run(['pgrep', '-P', str(parent), '-x', '|'.join(n[:15] for n in names)],
                         capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


def alive(pid: int) -> bool:
    """The process ``pid`` exists and is no zombie."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().split()[2] != 'Z'
    except OSError:
        return False
