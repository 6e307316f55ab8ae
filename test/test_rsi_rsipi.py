"""A real third-party RSI client against the simulated controller: RSIPI 0.3.0 (a client used
on KRC4 robots, written by others; a test-only dependency).

RSIPI and the cell load the same ``RSI_EthernetConfig.xml`` (the shipped ``rsipi_basic.xml``
field set, on a free port). RSIPI binds ``IP_NUMBER:PORT`` of it, answers every telegram from
its own process, and logs each cycle (what the robot sent, what it answered) to a CSV file.
"""

from __future__ import annotations

import csv
import socket
import threading
import time

import numpy as np
import pytest
from test_rsi_cell import _km, profile, profile_overrides

from fsw_robot_sim import frames
from fsw_robot_sim import kinematics as kin
from launch_scripts.app.run import run_scenario
from launch_scripts.bags.reader import read_decoded


def _bound(port: int) -> bool:
    """Whether something holds UDP ``127.0.0.1:port`` (RSIPI's socket)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(('127.0.0.1', port))
        return False
    except OSError:
        return True
    finally:
        s.close()


def _rsipi(cfg, port: int, log=None):
    from RSIPI import RSIAPI
    api = RSIAPI(str(cfg), rsi_mode='absolute')
    if log is not None:
        api.client.start_logging(str(log))
    api.start()
    deadline = time.monotonic() + 30.0
    while not _bound(port):   # RSIPI's network process binds after its start signal
        assert time.monotonic() < deadline, 'RSIPI did not bind its port'
        time.sleep(0.01)
    return api


def _overrides(cfg) -> list[str]:
    """The shipped rsipi_basic profile; absolute mode (RSIPI's rsi_mode here), 4 decimals, the
    robot at rest (autostart off)."""
    return profile_overrides('rsipi_basic', cfg) + [
        'trajectory_generator.autostart:=false', 'trajectory_generator.rsi.mode:=absolute',
        'trajectory_generator.rsi.precision:=4']


@pytest.mark.slow
def test_rsipi_commands_an_absolute_rkorr_the_tcp_moves_by_it_and_rist_is_the_measured_pose(
        tmp_path):
    cfg, port = profile(tmp_path, 'rsipi_basic.xml')
    log = tmp_path / 'rsipi.csv'
    api = _rsipi(cfg, port, log)
    try:
        api.motion.update_cartesian(X=1.0, Y=-2.0, Z=1.5)
        run = run_scenario('short_weld', mode='direct', duration=1.0, out=tmp_path / 'run',
                           overrides=_overrides(cfg), report=False, progress=False)
    finally:
        api.stop()
    assert run.summary['status'] == 'ok', run.summary['reasons']
    stats = run.summary['node_stats']['trajectory_generator']
    assert stats['rsi_sent'] == stats['rsi_replies'] == 250
    # The TCP moves by the correction in the profile's frame (base: base_link, here at the
    # world's orientation); the orientation stays.
    km = _km()
    start = read_decoded(run.bag, ['/motor_states'])['/motor_states'][0][1]
    X0 = kin.fk(km, np.array(start.position))
    cmd = read_decoded(run.bag, ['/joint_command'])['/joint_command']
    X1 = kin.fk(km, np.array(cmd[-1][1].position))
    assert np.allclose(X1[:3, 3] - X0[:3, 3], [0.001, -0.002, 0.0015], atol=1e-9)
    assert np.allclose(X1[:3, :3], X0[:3, :3], atol=1e-9)
    # RSIPI's log: one row per cycle; RIst at each IPOC is the pose from the motor encoders
    # (/tcp_pose_nominal stamped at the IPOC) to the telegram's 4 decimals.
    with open(log, newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) >= 240
    nominal = {ts: m.pose for ts, m in read_decoded(run.bag, ['/tcp_pose_nominal'])[
        '/tcp_pose_nominal']}
    for row in rows:
        pose = nominal[int(row['Send.IPOC']) * 1_000_000]
        R = frames.rot_from_quat(np.array([pose.orientation.x, pose.orientation.y,
                                           pose.orientation.z, pose.orientation.w]))
        want = np.array([pose.position.x, pose.position.y, pose.position.z]) * 1000.0
        got = np.array([float(row[f'Send.RIst.{a}']) for a in 'XYZ'])
        assert np.all(np.abs(got - want) <= 0.5e-4 + 1e-9), (row['Send.IPOC'], got, want)
        abc = np.degrees(frames.abc_from_rot(R))
        got_abc = np.array([float(row[f'Send.RIst.{a}']) for a in 'ABC'])
        assert np.all(np.abs((got_abc - abc + 180.0) % 360.0 - 180.0) <= 0.5e-4 + 1e-9)
        assert float(row['Send.Delay.D']) == 0.0 and float(row['Receive.RKorr.Y']) == -2.0
    # RSIPI saw the robot move under its correction (its logger thread may drop the last rows
    # when it stops; the rows it wrote are each checked above).
    ipocs = [int(r['Send.IPOC']) for r in rows]
    assert len(set(ipocs)) == len(ipocs)
    z = [float(r['Send.RIst.Z']) for r in rows]
    assert max(z) - z[0] > 0.5


@pytest.mark.slow
def test_rsipi_stopping_makes_the_cell_stop_with_the_rsi_timeout_fault(tmp_path):
    cfg, port = profile(tmp_path, 'rsipi_basic.xml')
    api = _rsipi(cfg, port)
    stopped: list[int] = []

    def stop_after_400_ms() -> None:
        deadline = time.monotonic() + 120.0
        while api.client.current_ipoc() < 400 and time.monotonic() < deadline:
            time.sleep(0.002)   # watching RSIPI's shared counter; the robot waits for replies
        stopped.append(api.client.current_ipoc())
        api.stop()

    watcher = threading.Thread(target=stop_after_400_ms, daemon=True)
    watcher.start()
    try:
        run = run_scenario('short_weld', mode='direct', duration=2.0, out=tmp_path / 'run',
                           overrides=_overrides(cfg) + ['trajectory_generator.rsi.timeout:=10',
                                                        'trajectory_generator.rsi.reply_wait:='
                                                        '0.05'],
                           report=False, progress=False)
    finally:
        watcher.join(30.0)
        if not stopped:
            api.stop()
    assert stopped and stopped[0] >= 400
    assert run.summary['status'] == 'fault'
    reasons = run.summary['reasons']
    assert len(reasons) == 1 and reasons[0].startswith(
        'trajectory_generator: RSI timeout: 11 late replies in a row'), reasons
    stats = run.summary['node_stats']['trajectory_generator']
    assert stats['rsi_replies'] >= 100 and stats['rsi_late_in_row_max'] == 11
    assert stats['rsi_sent'] == stats['rsi_replies'] + stats['rsi_late']
