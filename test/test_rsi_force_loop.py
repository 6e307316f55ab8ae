"""The force loop over KUKA RSI Ethernet with the cell's own controller as the external system:
the topic path's forces and corrections, and lockstep bags that repeat byte for byte."""

from __future__ import annotations

import json

from bag_helpers import payloads_by_topic
import pytest
from test_rsi_cell import _series, force_loop, profile

from launch_scripts.app.run import run_scenario
from launch_scripts.bags.reader import read_decoded


# --- the cell's force controller as the external system -----------------------------------------


@pytest.mark.slow
def test_the_force_loop_over_udp_gives_the_topic_paths_forces_and_corrections(tmp_path):
    cfg, _ = profile(tmp_path, 'cell_force_control.xml')
    topic = run_scenario('short_weld', mode='direct', duration=11.0, out=tmp_path / 'topic',
                         report=False, progress=False)
    udp = run_scenario('short_weld', mode='direct', duration=11.0, overrides=force_loop(cfg),
                       out=tmp_path / 'udp', report=False, progress=False)
    assert udp.summary['status'] == 'ok', udp.summary['reasons']
    stats = udp.summary['node_stats']['trajectory_generator']
    assert stats['rsi_sent'] == stats['rsi_replies'] == 2750 and stats['rsi_late'] == 0
    f_topic = _series(topic.bag, '/fsw/wrench', lambda m: -m.wrench.force.z)
    f_udp = _series(udp.bag, '/fsw/wrench', lambda m: -m.wrench.force.z)
    assert max(f_topic.values()) > 5000.0   # plunged, then under force control
    assert f_udp.keys() == f_topic.keys()
    worst_f = max(abs(f_udp[t] - f_topic[t]) for t in f_topic)
    c_topic = _series(topic.bag, '/rsi/correction', lambda m: m.vector.z)
    c_udp = _series(udp.bag, '/rsi/correction', lambda m: m.vector.z)
    worst_c = max(abs(c_udp[t] - c_topic[t]) for t in c_udp)
    assert max(map(abs, c_topic.values())) > 1e-4
    print(f'\nUDP vs topic: force {worst_f:.2e} N, correction {worst_c:.2e} m')
    # The reply carries the correction in mm (x 1000, then / 1000 at the robot): the value
    # the robot applies can be 1 ulp off, which the loop carries on as rounding noise.
    assert worst_c < 1e-12 and worst_f < 1e-5
    # What the robot took is what the controller computed from the previous cycle's wrench.
    krc = _series(udp.bag, '/rsi/krc/correction', lambda m: m.vector.z)
    assert all(abs(krc[t + 4_000_000] - c) < 1e-17 + 1e-15 * abs(c)
               for t, c in c_udp.items() if t + 4_000_000 in krc)
    state = [json.loads(m.data) for _, m in read_decoded(udp.bag, ['/rsi/krc/state'])[
        '/rsi/krc/state']]
    assert [s['ipoc'] for s in state[:3]] == [0, 4, 8] and state[-1]['delay'] == 0


@pytest.mark.slow
def test_two_lockstep_runs_over_udp_give_identical_bags_equal_to_the_direct_run(tmp_path):
    cfg, _ = profile(tmp_path, 'cell_force_control.xml')
    runs = [run_scenario('short_weld', mode=mode, duration=2.0, overrides=force_loop(cfg),
                         out=tmp_path / name, report=False, progress=False)
            for name, mode in (('a', 'lockstep'), ('b', 'lockstep'), ('d', 'direct'))]
    assert all(r.summary['status'] == 'ok' for r in runs), [r.summary['reasons'] for r in runs]
    a, b = (next(r.bag.glob('*.mcap')).read_bytes() for r in runs[:2])
    assert a == b
    la, d = payloads_by_topic(runs[0].bag), payloads_by_topic(runs[2].bag)
    assert set(la) == set(d) and '/rsi/krc/state' in d
    for t in d:
        assert la[t] == d[t], t
