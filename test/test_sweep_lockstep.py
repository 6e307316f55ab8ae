"""Lockstep runs in a sweep: every worker process runs its ROS nodes with loopback-only
discovery in a ROS domain of its own (two workers, four 1 s lockstep runs of short_weld)."""

from __future__ import annotations

import os

import pytest

from launch_scripts.app import sweep_expand, sweep_spec
from launch_scripts.app.sweep_dask import run_sweep, start_client


def _ros_env() -> tuple[str | None, str | None]:
    return os.environ.get('ROS_DOMAIN_ID'), os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')


@pytest.mark.slow
def test_lockstep_workers_run_in_distinct_ros_domains_on_loopback(tmp_path):
    spec = sweep_spec.spec_from_mapping({
        'scenario': 'short_weld', 'duration': 1.0, 'mode': 'lockstep', 'record': 'summary',
        'grid': {'fsw_process.nl_damping': [1.0e5, 2.0e5, 1.5e5, 1.2e5]},
        'metrics': ['sim_time', 'messages_published', 'messages_lost', 'mode']})
    client, cluster = start_client(workers=2)
    try:
        outcome = run_sweep(spec, sweep_expand.expand(spec), client=client, out=tmp_path,
                            progress=False)
        env = client.run(_ros_env)
    finally:
        client.close()
        cluster.close()
    assert len(outcome.rows) == 4
    for row in outcome.rows:
        assert row['status'] != 'failed' and row['error'] is None, row
        assert row['mode'] == 'lockstep' and row['sim_time'] == 1.0
        assert row['messages_published'] > 0 and row['messages_lost'] == {}
    domains = [int(d) for d, _ in env.values()]
    assert len(env) == 2 and len(set(domains)) == 2
    assert all(1 <= d <= 101 for d in domains)
    assert {r for _, r in env.values()} == {'LOCALHOST'}
