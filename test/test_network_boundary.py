"""Nobody joins the cell from another host unless the user asks for it.

"Another host on the LAN" is a network namespace of this machine with its own veth pair
(``outside_host.OutsideHost``: addresses from 198.51.100.0/24, a private ``/dev/shm``, removed
at the end even after a failure); CI runs as root, which this needs.

- The endpoint checks work: from the namespace, a TCP or UDP socket of this host bound to every
  address answers and one bound to 127.0.0.1 does not; a sweep's local Dask scheduler is not
  reachable.
- The ROS graph: the installed ``force_controller`` runs on this host; a participant in the
  namespace (default Fast DDS transports, ``ROS_STATIC_PEERS`` = this host's veth address, same
  domain) tries to list it, to send it 100 clock ticks and wrenches and to get its
  ``/rsi/correction`` answers. By default it sees no node and no topic of the cell and nothing
  reaches the controller (which published no correction); with ``FSW_CELL_ROS_NETWORK=1`` on
  the controller it sees both, and the controller answers.
- Shared memory still carries the data between two processes of this host (counted in a
  namespace of their own: 500 messages of 32 kB move less than 4 MB through its network stack,
  its discovery included; over UDP alone, more than their 16 MB).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import signal
import socket
import subprocess
import sys
import time

from outside_host import OutsideHost, shm_mount_of_this_host
import pytest
from rclpy.node import Node


HERE = Path(__file__).resolve().parent
BIN = Path(sys.executable).parent
DOMAIN = os.environ['ROS_DOMAIN_ID']  # conftest: this pytest process's domain


@pytest.fixture(scope='module')
def outside():
    """The namespace standing for another host (removed at the end, also on failure)."""
    assert os.geteuid() == 0, 'the network-boundary tests create network namespaces (root)'
    shm = shm_mount_of_this_host()
    host = OutsideHost()
    with host:
        yield host
    assert not host.exists()
    assert shm_mount_of_this_host() == shm


def _listener(kind: int, address: str) -> socket.socket:
    s = socket.socket(socket.AF_INET, kind)
    s.bind((address, 0))
    if kind == socket.SOCK_STREAM:
        s.listen()
    return s


@pytest.mark.slow
def test_the_outside_host_reaches_only_sockets_bound_beyond_loopback(outside):
    import threading

    tcp_any, tcp_lo = _listener(socket.SOCK_STREAM, '0.0.0.0'), _listener(
        socket.SOCK_STREAM, '127.0.0.1')
    udp_any, udp_lo = _listener(socket.SOCK_DGRAM, '0.0.0.0'), _listener(
        socket.SOCK_DGRAM, '127.0.0.1')

    def echo(s: socket.socket) -> None:
        s.settimeout(10.0)
        try:
            data, peer = s.recvfrom(100)
            s.sendto(b'echo ' + data, peer)
        except OSError:
            pass

    try:
        threads = [threading.Thread(target=echo, args=(s,), daemon=True)
                   for s in (udp_any, udp_lo)]
        for t in threads:
            t.start()
        assert outside.tcp_connects(tcp_any.getsockname()[1])
        assert not outside.tcp_connects(tcp_lo.getsockname()[1])
        assert outside.udp_exchange(udp_any.getsockname()[1], b'ping') == b'echo ping'
        assert outside.udp_exchange(udp_lo.getsockname()[1], b'ping', timeout=1.0) is None
    finally:
        for s in (tcp_any, tcp_lo, udp_any, udp_lo):
            s.close()

    from launch_scripts.app.sweep_dask import start_client
    client, cluster = start_client(workers=1)
    try:
        port = int(client.scheduler.address.rsplit(':', 1)[1])
        assert client.scheduler.address.startswith('tcp://127.0.0.1:')
        assert not outside.tcp_connects(port)
    finally:
        client.close()
        cluster.close()


def _start_controller(tmp_path: Path, env: dict[str, str]) -> subprocess.Popen[bytes]:
    counts = tmp_path / 'counts'
    counts.mkdir()
    env = {**env, 'ROS_DOMAIN_ID': DOMAIN, 'FSW_CELL_COUNTS_DIR': str(counts)}
    log = open(tmp_path / 'force_controller.log', 'wb')
    return subprocess.Popen([str(BIN / 'force_controller'), '--ros-args', '-p',
                             'use_sim_time:=true'], env=env, stdout=log,
                            stderr=subprocess.STDOUT)


def _wait_for_node(ctx, name: str, proc: subprocess.Popen[bytes], timeout: float) -> None:
    """Spin a node of this host until ``name`` is in the graph (the controller is up)."""
    import rclpy
    watcher = Node('boundary_watcher', context=ctx)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(watcher)
    try:
        deadline = time.monotonic() + timeout
        while name not in watcher.get_node_names():
            assert proc.poll() is None, f'{name} exited ({proc.returncode})'
            assert time.monotonic() < deadline, f'{name} did not start within {timeout} s'
            ex.spin_once(timeout_sec=0.05)
    finally:
        ex.remove_node(watcher)
        watcher.destroy_node()


def _outside_env(outside: OutsideHost) -> dict[str, str]:
    """Another host's environment: default Fast DDS transports (no profile of this project),
    multicast discovery on its own network plus this host as a static peer."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(('ROS_', 'FASTRTPS_', 'FASTDDS_', 'FSW_CELL_'))}
    env.update(ROS_DOMAIN_ID=DOMAIN, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
               ROS_STATIC_PEERS=outside.host_ip, FSW_CELL_ROS_NETWORK='1')
    return env


def _probe_from_outside(outside: OutsideHost, ctx, tmp_path: Path, host_env: dict[str, str],
                        *, wait: float) -> tuple[dict, dict]:
    """Run the controller on this host and the outside participant against it: what the
    outside saw, and the controller's published counts."""
    proc = _start_controller(tmp_path, host_env)
    try:
        _wait_for_node(ctx, 'force_controller', proc, timeout=60.0)
        done = outside.run([sys.executable, str(HERE / 'outside_participant.py'), '--wait',
                            str(wait), '--count', '100'], env=_outside_env(outside),
                           timeout=wait + 60.0)
        assert done.returncode == 0, done.stderr[-3000:]
        seen = json.loads(done.stdout.strip().splitlines()[-1])
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    counts = json.loads((tmp_path / 'counts' / 'force_controller.json').read_text())
    return seen, counts


def _host_env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env.pop('FSW_CELL_ROS_NETWORK', None)
    env.update(extra)
    return env


@pytest.mark.slow
def test_an_outside_participant_sees_nothing_and_reaches_nothing_by_default(
        outside, ros_context, tmp_path):
    seen, counts = _probe_from_outside(outside, ros_context, tmp_path, _host_env(), wait=10.0)
    print('outside participant, default:', json.dumps(seen), json.dumps(counts['published']))
    assert seen['nodes'] == [] and seen['foreign_topics'] == [], seen
    assert seen['matched'] == {'wrench_subscribers': 0, 'clock_subscribers': 0,
                               'correction_publishers': 0}
    assert seen['answers'] == 0
    # Nothing injected reached the controller: it computed and published no correction.
    assert counts['published'].get('/rsi/correction', 0) == 0


@pytest.mark.slow
def test_an_outside_participant_joins_the_graph_with_the_network_switch_on(
        outside, ros_context, tmp_path):
    seen, counts = _probe_from_outside(outside, ros_context, tmp_path,
                                       _host_env(FSW_CELL_ROS_NETWORK='1'), wait=30.0)
    print('outside participant, FSW_CELL_ROS_NETWORK=1:', json.dumps(seen),
          json.dumps(counts['published']))
    assert 'force_controller' in seen['nodes']
    assert {'/force_controller/state', '/fsw/force_control_enable'} <= set(seen['topics'])
    assert seen['matched']['wrench_subscribers'] >= 1
    assert seen['matched']['correction_publishers'] >= 1
    # The ticks and wrenches reached the controller, and its answers came back.
    assert counts['published'].get('/rsi/correction', 0) >= 90
    assert seen['answers'] >= 90


def _pair(outside: OutsideHost, env: dict[str, str]) -> dict:
    done = outside.run([sys.executable, str(HERE / 'shm_pair.py'), '--count', '500'], env=env,
                       timeout=180.0)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_processes_of_this_host_still_exchange_their_data_over_shared_memory(outside):
    # Two processes in a namespace of their own (the traffic of its interfaces, loopback
    # included, is theirs alone), with the project's defaults: 500 messages of 32 kB arrive,
    # and less than a quarter of their 16 MB went through the network stack (discovery, ~1 MB).
    env = {k: v for k, v in os.environ.items() if k != 'FSW_CELL_ROS_NETWORK'}
    shm = _pair(outside, env)
    print('shared memory, default:', json.dumps(shm))
    assert shm['received'] == 500
    assert shm['network_bytes'] < 4_000_000
    # The counter sees data that goes over UDP: the same pair with UDP only.
    udp = _pair(outside, {**_outside_env(outside), 'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4',
                          'ROS_STATIC_PEERS': ''})
    print('UDP only:', json.dumps(udp))
    assert udp['received'] == 500
    assert udp['network_bytes'] > 16_000_000


@pytest.mark.slow
def test_the_rsi_sockets_and_the_foxglove_server_are_reached_only_when_asked(outside):
    """The cell's other endpoints, as the cell opens them: the force controller's RSI server at
    its default profile's address (``config/rsi/cell_force_control.xml``), the simulated KRC's
    socket at the default ``rsi.bind_address`` and the live view at the default ``--foxglove``
    address. From the namespace a datagram to a socket bound to loopback is never received
    (the server counts what arrives from a foreign host, the robot's socket reads it), and no
    TCP connection to the live view opens; the same sockets bound to every address, as a user
    can ask for, are reached (the positive control of each)."""
    from dataclasses import fields

    from fsw_robot_sim.rsi import RsiParams
    from launch_scripts.bags.catalogue import TOPICS
    from launch_scripts.bags.live_view import LiveView, parse_address
    from launch_scripts.common.rsi.config import load_config
    from launch_scripts.common.rsi.udp import RobotSocket, ServerSocket

    config = load_config('cell_force_control.xml')
    bind = next(f.default for f in fields(RsiParams) if f.name == 'bind_address')
    assert (config.ip, bind) == ('127.0.0.1', '127.0.0.1')
    seen = {}
    for host in (config.ip, '0.0.0.0'):
        server = ServerSocket((host, 0), lambda data, addr: b'reply', accept_host='127.0.0.1',
                              cap=4096)
        port = server.address[1]
        robot = RobotSocket(bind if host == config.ip else host, ('127.0.0.1', port), 4096)
        view = LiveView({'/clock': TOPICS['/clock']}, address=parse_address(
            '0' if host == config.ip else f'{host}:0'))
        try:
            answer = outside.udp_exchange(port, b'<Rob Type="KUKA"/>', timeout=1.0)
            outside.udp_exchange(robot.address[1], b'<Sen Type="ImFree"/>', timeout=0.2)
            deadline = time.monotonic() + 2.0
            got = robot.recv(0.5)
            while server.foreign == 0 and time.monotonic() < deadline:
                time.sleep(0.02)  # the server's thread counts what it received
            seen[host] = (answer, server.foreign, got is not None,
                          outside.tcp_connects(view.port))
        finally:
            view.close()
            robot.close()
            server.close()
    print(f'\nfrom the outside host (reply to the RSI server, datagrams it received, the '
          f'robot socket received, the live view connects): {seen}')
    assert seen[config.ip] == (None, 0, False, False)
    assert seen['0.0.0.0'] == (None, 1, True, True)
