"""The cell over KUKA RSI Ethernet with a scripted client of the test's own (frames, axis
corrections, the 4 / 12 ms cycles, the robot state in the telegram, Stop), a deaf peer (an RSI
fault, exit 3, a readable bag) and the node's ports; the helpers the other RSI tests share.
The force loop with the cell's own controller: ``test_rsi_force_loop.py``; a third-party
client: ``test_rsi_rsipi.py``."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
import re
import socket
import subprocess
import sys
import threading
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from fsw_robot_sim import frames
from fsw_robot_sim import kinematics as kin
from launch_scripts.app.run import run_scenario
from launch_scripts.bags.reader import read_decoded

REPO = Path(__file__).resolve().parents[1]
RSI = REPO / 'config' / 'rsi'


def free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(('127.0.0.1', 0))
    port = int(s.getsockname()[1])
    s.close()
    return port


def profile(tmp: Path, name: str, port: int | None = None) -> tuple[Path, int]:
    """A copy of a shipped profile on a free port (the test's own: runs in parallel never
    share a port)."""
    port = port or free_port()
    text = re.sub(r'<PORT>\d+</PORT>', f'<PORT>{port}</PORT>', (RSI / name).read_text())
    path = tmp / f'{port}_{name}'
    path.write_text(text)
    return path, port


def profile_overrides(name: str, cfg: Path) -> list[str]:
    """The parameters of the shipped profile ``config/rsi/<name>.yaml`` as ``-p`` overrides,
    on the configuration ``cfg``."""
    from launch_scripts.common.paramspec import load_params_file, nodes_in_params_file
    out = []
    for node in nodes_in_params_file(RSI / f'{name}.yaml'):
        for k, v in load_params_file(RSI / f'{name}.yaml', node).items():
            out.append(f'{node}.{k}:={cfg if k == "rsi.config" else v}')
    return out


def force_loop(cfg: Path) -> list[str]:
    """The overrides of config/rsi/cell_force_control.yaml, on ``cfg``."""
    return profile_overrides('cell_force_control', cfg)


def _series(bag: Path, topic: str, f) -> dict[int, float]:
    return {ts: f(m) for ts, m in read_decoded(bag, [topic])[topic]}


# --- a scripted client of the test's own ---------------------------------------------------------


class Client(threading.Thread):
    """A minimal external system written here with ElementTree and f-strings (independent of
    the cell's telegram code): answers every telegram with the fixed ``reply`` elements and
    keeps the telegrams it got."""

    def __init__(self, port: int, reply: str, sentype: str = 'ImFree') -> None:
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', port))
        self.sock.settimeout(0.05)
        self.reply, self.sentype = reply, sentype
        self.got: list[ET.Element] = []
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
            except socket.timeout:
                continue
            root = ET.fromstring(data)
            self.got.append(root)
            ipoc = root.find('IPOC').text
            self.sock.sendto(f'<Sen Type="{self.sentype}">{self.reply}<IPOC>{ipoc}</IPOC></Sen>'
                             .encode(), addr)

    def close(self) -> None:
        self.stop.set()
        self.join(2.0)
        self.sock.close()


def _at_rest(tmp: Path, name: str, cfg: Path, reply: str, extra: list[str], duration: float,
             sentype: str = 'ImFree'):
    """The robot holding its start configuration (autostart off) under ``reply``."""
    port = int(re.search(r'<PORT>(\d+)</PORT>', cfg.read_text()).group(1))
    client = Client(port, reply, sentype)
    client.start()
    try:
        run = run_scenario('short_weld', mode='direct', duration=duration, out=tmp / name,
                           report=False, progress=False,
                           overrides=['trajectory_generator.autostart:=false',
                                      'trajectory_generator.rsi.transport:=udp',
                                      f'trajectory_generator.rsi.config:={cfg}'] + extra)
    finally:
        client.close()
    return run, client


def _km():
    from fsw_robot_sim.description import RobotParams
    from fsw_robot_sim.program import load_program, program_path
    from launch_scripts.graph.scenario import load_scenario
    sc = load_scenario('short_weld')
    robot = sc.build('trajectory_generator')[0]
    assert isinstance(robot, RobotParams)
    return kin.kinematic_model(robot, X_FT=load_program(program_path('short_weld.yaml')).X_FT)


@pytest.mark.slow
@pytest.mark.parametrize('frame', ['tool', 'world'])
def test_an_absolute_rkorr_moves_the_commanded_tcp_by_it_in_the_configured_frame(tmp_path,
                                                                                 frame):
    cfg, _ = profile(tmp_path, 'rsipi_basic.xml')
    reply = '<RKorr X="1.0" Y="-2.0" Z="1.5" A="0.0" B="0.0" C="0.0" />'
    run, client = _at_rest(tmp_path, frame, cfg, reply,
                           [f'trajectory_generator.rsi.correction_frame:={frame}',
                            'trajectory_generator.rsi.mode:=absolute'], 1.0)
    assert run.summary['status'] == 'ok', run.summary['reasons']
    km = _km()
    start = read_decoded(run.bag, ['/motor_states'])['/motor_states'][0][1]
    X0 = kin.fk(km, np.array(start.position))   # the start configuration, held
    cmd = read_decoded(run.bag, ['/joint_command'])['/joint_command']
    X1 = kin.fk(km, np.array(cmd[-1][1].position))
    c = np.array([1.0, -2.0, 1.5]) / 1000.0
    want = X0[:3, :3] @ c if frame == 'tool' else c
    assert np.allclose(X1[:3, 3] - X0[:3, 3], want, atol=1e-9), (X1[:3, 3] - X0[:3, 3], want)
    assert np.allclose(X1[:3, :3], X0[:3, :3], atol=1e-9)   # orientation unchanged
    nominal = read_decoded(run.bag, ['/tcp_pose_nominal'])['/tcp_pose_nominal']
    p0 = np.array([getattr(nominal[0][1].pose.position, a) for a in 'xyz'])
    p1 = np.array([getattr(nominal[-1][1].pose.position, a) for a in 'xyz'])
    assert np.allclose(p1 - p0, want, atol=5e-5)   # the robot followed (servo lag)
    assert len(client.got) == 250


@pytest.mark.slow
def test_the_telegram_carries_the_robot_state_at_its_ipoc(tmp_path):
    cfg, _ = profile(tmp_path, 'kuka_rsi_hw_interface.xml')
    run, client = _at_rest(tmp_path, 'state', cfg, '<AK A1="0.5" A2="0" A3="0" A4="0" A5="0" '
                           'A6="-0.25" />', ['trajectory_generator.rsi.precision:=-1'], 0.4)
    assert run.summary['status'] == 'ok', run.summary['reasons']
    km = _km()
    nominal = {ts: m for ts, m in read_decoded(run.bag, ['/tcp_pose_nominal'])[
        '/tcp_pose_nominal']}
    motors = {ts: m for ts, m in read_decoded(run.bag, ['/motor_states'])['/motor_states']}
    cmds = {ts: m for ts, m in read_decoded(run.bag, ['/joint_command'])['/joint_command']}
    assert len(client.got) == 100
    for tel in client.got:
        ns = int(tel.find('IPOC').text) * 1_000_000
        pose = nominal[ns].pose
        R = frames.rot_from_quat(np.array([pose.orientation.x, pose.orientation.y,
                                           pose.orientation.z, pose.orientation.w]))
        rist = [float(tel.find('RIst').get(a)) for a in 'XYZABC']
        want = [1000.0 * pose.position.x, 1000.0 * pose.position.y, 1000.0 * pose.position.z,
                *np.degrees(frames.abc_from_rot(R)).tolist()]
        assert np.allclose(rist, want, atol=1e-9), (ns, rist, want)
        aipos = [float(tel.find('AIPos').get(f'A{i}')) for i in range(1, 7)]
        assert np.allclose(aipos, np.degrees(kin.kuka_axes(km, np.array(motors[ns].position))),
                           atol=1e-12)
        # ASPos: the command of the cycle at IPOC (axis corrections included).
        if ns in cmds:
            aspos = [float(tel.find('ASPos').get(f'A{i}')) for i in range(1, 7)]
            assert np.allclose(aspos, np.degrees(kin.kuka_axes(km, np.array(
                cmds[ns].position))), atol=1e-12)
    # AK moves the axes by the correction (KUKA axis signs), held by HOLDON.
    first = np.array(read_decoded(run.bag, ['/motor_states'])['/motor_states'][0][1].position)
    last = np.array(list(cmds.values())[-1].position)
    delta = np.degrees(kin.kuka_axes(km, last) - kin.kuka_axes(km, first))
    assert np.allclose(delta, [0.5, 0, 0, 0, 0, -0.25], atol=1e-6), delta
    assert [int(t.find('Delay').get('D')) for t in client.got[-3:]] == [0, 0, 0]


@pytest.mark.parametrize('cycle, period', [('IPO_FAST', 4), ('IPO', 12)])
def test_the_robot_sends_one_telegram_per_rsi_cycle_ipoc_advancing_by_it(tmp_path, cycle,
                                                                         period):
    cfg, _ = profile(tmp_path, 'kuka_rsi_hw_interface.xml')
    run, client = _at_rest(tmp_path, cycle, cfg, '', [f'trajectory_generator.rsi.cycle:={cycle}'],
                           0.6)
    ipocs = [int(t.find('IPOC').text) for t in client.got]
    assert len(ipocs) == 600 // period
    assert set(np.diff(ipocs).tolist()) == {period}
    states = read_decoded(run.bag, ['/rsi/krc/state'])['/rsi/krc/state']
    assert len(states) == len(ipocs) and json.loads(states[-1][1].data)['replies'] == len(ipocs)


def test_a_stop_from_the_client_is_an_rsi_fault_and_the_robot_holds(tmp_path):
    cfg, _ = profile(tmp_path, 'cell_force_control.xml')
    run, client = _at_rest(tmp_path, 'stop', cfg, '<RKorr X="0" Y="0" Z="0.5" A="0" B="0" C="0" />'
                           '<MoveStop>1</MoveStop>', [], 0.3, sentype='FswForce')
    assert run.summary['status'] == 'fault'
    assert any('RSI stopped by the external system: MoveStop rising edge' in r
               for r in run.summary['reasons']), run.summary['reasons']
    assert len(client.got) == 1   # nothing is sent after the stop
    cmd = read_decoded(run.bag, ['/joint_command'])['/joint_command']
    assert len({tuple(m.position) for _, m in cmd}) == 1 and not any(
        any(m.velocity) for _, m in cmd)


# --- a deaf peer -----------------------------------------------------------------------------


@pytest.mark.slow
def test_a_deaf_peer_ends_the_run_as_an_rsi_fault_with_exit_3_and_a_readable_bag(tmp_path):
    cfg, _ = profile(tmp_path, 'cell_force_control.xml')   # nothing listens on its port
    out = tmp_path / 'run'
    proc = subprocess.run(
        [sys.executable, '-m', 'launch_scripts.app.cli', 'run', 'short_weld', '--mode',
         'direct', '--duration', '1.0', '--out', str(out), '-q', '--no-report',
         '-p', 'trajectory_generator.rsi.transport:=udp',
         '-p', f'trajectory_generator.rsi.config:={cfg}',
         '-p', 'trajectory_generator.rsi.timeout:=5',
         '-p', 'trajectory_generator.rsi.reply_wait:=0.02'],
        capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert proc.returncode == 3, proc.stdout + proc.stderr
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['status'] == 'fault'
    assert any(r.startswith('trajectory_generator: RSI timeout: 6 late replies in a row at '
                            'IPOC 20') for r in summary['reasons']), summary['reasons']
    assert 'RSI timeout' in proc.stdout + proc.stderr
    states = [json.loads(m.data) for _, m in read_decoded(out / 'bag', ['/rsi/krc/state'])[
        '/rsi/krc/state']]
    assert states[-1]['stopped'].startswith('RSI timeout') and states[-1]['delay'] == 6
    assert summary['node_stats']['trajectory_generator']['rsi_sent'] == 6
    cmd = read_decoded(out / 'bag', ['/joint_command'])['/joint_command']
    assert len(cmd) == 250 and math.isclose(cmd[-1][0] * 1e-9, 1.0)


# --- the node ----------------------------------------------------------------------------------


def test_the_node_has_the_rsi_ports_only_with_rsi_transport_udp(ros_context, tmp_path):
    from rclpy.parameter import Parameter

    from launch_scripts.ros.nodes.trajectory_node import TrajectoryGeneratorNode
    cfg, _ = profile(tmp_path, 'cell_force_control.xml')
    ports = {}
    for transport in ('topic', 'udp'):
        node = TrajectoryGeneratorNode(context=ros_context, parameter_overrides=[
            Parameter('rsi.transport', value=transport), Parameter('rsi.config', value=str(cfg))])
        try:
            ports[transport] = ({s.topic_name for s in node.subscriptions},
                                {p.topic_name for p in node.publishers})
        finally:
            node.destroy_node()
    sub_t, pub_t = ports['topic']
    sub_u, pub_u = ports['udp']
    assert '/rsi/correction' in sub_t and '/ft_sensor/wrench' not in sub_t
    assert {'/ft_sensor/wrench', '/tcp_pose_nominal'} <= sub_u and '/rsi/correction' not in sub_u
    assert {'/rsi/krc/correction', '/rsi/krc/state'} <= pub_u
    assert not {'/rsi/krc/correction', '/rsi/krc/state'} & pub_t
