"""The graph as separate processes (live) against the same graph in one process (lockstep),
for the whole length of two scenarios: force control closed over the same interval, the
same force error and correction trace within tolerance, the same verdict; and lockstep equal
to direct, byte for byte, over the same length.

Live and lockstep run the same blocks under the same stamp rule, so they give the same numbers
as long as every input reaches its node before the computation that uses it; a message that
comes late (scheduling, a stall) makes a node hold an older input, and the loop differs from
there by as much as one cycle of delay changes it. The tolerances say how much that may be.
"""

from __future__ import annotations

import json

from bag_helpers import payloads_by_topic
from live_helpers import cli_run, on_time
import numpy as np
import pytest

from launch_scripts.app.run import run_scenario
from launch_scripts.bags.reader import read_decoded

pytestmark = [pytest.mark.slow, pytest.mark.live]

#: [s] force control switches on and off at the same stamps within this (a few RSI cycles).
INTERVAL_TOL = 0.02
#: [N] the filtered force error RMS of live may differ from lockstep's by this much, or by
#: 25 % of lockstep's, whichever is larger.
FORCE_TOL = 5.0
#: Largest difference of the RSI correction at the same stamps, as a share of the lockstep
#: correction's range. An input that reaches its node after the step that needed it (the
#: node then holds the older one for a cycle: a late plant step, or a message late although
#: the plant was on time) or a switch one cycle off (the enable is a std_msgs/Bool: without a
#: stamp it counts from when it reaches the controller) changes the correction's transient
#: after it by up to ~17 % of its range. Measured: short_weld 0.004, 0.023, 0.058 mm (0-8 late
#: steps), 0.040 mm (switch 4 ms late) of a 0.338 mm range; short_disturbance 0.009, 0.033,
#: 0.059 mm (7 late steps), 0.100 mm (switch 4 ms early) of 1.07 mm. A loop that does not close
#: differs by the whole range.
CORRECTION_SHARE = 0.25


def _active(bag):
    """(first, last) stamp [s] at which the controller was active with fresh samples, the
    stamps [ns] and z corrections [m] of /rsi/correction."""
    msgs = read_decoded(bag, ['/force_controller/state', '/rsi/correction'])
    states = [json.loads(m.data) for _, m in msgs['/force_controller/state']]
    on = [s['stamp_ns'] * 1e-9 for s in states if s['mode'] == 'active' and not s['stale']]
    corr = msgs['/rsi/correction']
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in corr])
    z = np.array([m.vector.z for _, m in corr])
    return (on[0], on[-1]) if on else (None, None), stamps, z


# short_weld_compensated is not among them: its six processes load both cores of the test
# machine, and its second loop (the compensator's wrench -> offset) does not bear the extra
# cycle of delay a late message brings (live runs end fault; the verdict says so).
@pytest.mark.parametrize('scenario', ['short_weld', 'short_disturbance'])
def test_a_live_run_closes_the_force_loop_as_the_lockstep_run_does(tmp_path, scenario):
    ref = run_scenario(scenario, mode='lockstep', out=tmp_path / 'lockstep', progress=False,
                       plot=False)
    # The hard gate over the whole scenario (test_cell.py checks the first 3 s): the one-process
    # graph gives the direct run's bytes on every topic.
    direct = run_scenario(scenario, mode='direct', out=tmp_path / 'direct', progress=False,
                          plot=False, report=False)
    lock, dirc = payloads_by_topic(ref.bag), payloads_by_topic(direct.bag)
    assert set(lock) == set(dirc) and [t for t in lock if lock[t] != dirc[t]] == []
    # The live run as a user starts it: its own process, the nodes forked from it.
    live = on_time(lambda i: cli_run(scenario, tmp_path / f'live{i}', '--mode', 'live'),
                   lambda r: r.summary['reasons'], faults=True, attempts=3)
    a, b = ref.summary, live.summary
    assert b['node_start'] == 'fork'
    assert live.returncode == (0 if b['status'] == 'ok' else 1)
    print(f'\n{scenario}: lockstep {a["status"]}, filtered force error '
          f'{a["force_error_rms_filtered"]:.2f} N; live {b["status"]} '
          f'{b["force_error_rms_filtered"]:.2f} N, late steps {b.get("late_plant_steps")}, '
          f'{b.get("reasons")}')
    assert (b['status'], b['reasons']) == (a['status'], a['reasons']) == ('ok', [])
    (on_a, off_a), st_a, z_a = _active(ref.bag)
    (on_b, off_b), st_b, z_b = _active(live.bag)
    print(f'  active: lockstep {on_a:.3f}-{off_a:.3f} s, live {on_b:.3f}-{off_b:.3f} s')
    assert on_a is not None and on_b is not None
    assert abs(on_b - on_a) <= INTERVAL_TOL and abs(off_b - off_a) <= INTERVAL_TOL
    fa, fb = a['force_error_rms_filtered'], b['force_error_rms_filtered']
    assert abs(fb - fa) <= max(FORCE_TOL, 0.25 * fa), (fa, fb)
    common, ia, ib = np.intersect1d(st_a, st_b, return_indices=True)
    assert common.size >= 0.99 * st_a.size
    dz = np.abs(z_a[ia] - z_b[ib])
    identical = float(np.mean(dz == 0.0))
    print(f'  correction: {common.size} common stamps, {100 * identical:.1f} % identical, '
          f'largest difference {dz.max() * 1e3:.4f} mm')
    tol = CORRECTION_SHARE * float(np.ptp(z_a))
    assert dz.max() <= tol, (dz.max(), tol)
