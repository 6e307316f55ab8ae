"""The live view (``--foxglove``): Foxglove's own client (``test/ts_readers/ws_client.mjs`` on
@foxglove/ws-protocol, decoding with @foxglove/rosmsg2-serialization) connects to the server
of a run or a replay, sees every topic with its ros2msg schema, subscribes, decodes, and gets
the bytes the bag records for the same stamps; a viewer that joins late still gets
``/robot_description`` and ``/tf_static``; a stalled or reconnecting viewer changes nothing in
the run (a direct bag is byte-identical with and without them).

The client is installed by ``make ts-readers`` (Node.js >= 18); this test never skips.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
import socket
import subprocess

from live_helpers import lost_real_time
import pytest

from launch_scripts.app.run import play_bag, run_scenario
from launch_scripts.bags.catalogue import TOPICS
from launch_scripts.bags.live_view import LiveView, parse_address, schema_text, ViewAddress
from launch_scripts.bags.live_view import ViewRequest
from launch_scripts.bags.reader import bag_info, read_decoded, read_raw

READERS = Path(__file__).resolve().parent / 'ts_readers'
CLIENT = READERS / 'ws_client.mjs'


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


def _client(port: int, *args: str) -> subprocess.Popen:
    assert (READERS / 'node_modules' / '@foxglove' / 'ws-protocol').is_dir(), \
        'run `make ts-readers` (npm ci of test/ts_readers) first'
    return subprocess.Popen(['node', str(CLIENT), f'ws://127.0.0.1:{port}', *args],
                            cwd=READERS, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _result(proc: subprocess.Popen, timeout: float = 120.0) -> dict:
    out, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, err
    return json.loads(out)


def _bag_index(bag: Path) -> dict[tuple[str, int], set[str]]:
    """(topic, timestamp) -> SHA-1 of the payloads the bag holds there."""
    index: dict[tuple[str, int], set[str]] = {}
    for topic, _, ns, raw in read_raw(bag):
        index.setdefault((topic, ns), set()).add(hashlib.sha1(raw).hexdigest())
    return index


def _bag_topics(bag: Path, *, recorded: bool = False) -> dict[str, tuple[str, str]]:
    """The bag's topics (``recorded``: those with messages)."""
    return {t.name: TOPICS[t.name] for t in bag_info(bag).topics if t.count or not recorded}


def _check_against_bag(seen: dict, bag: Path, topics: dict) -> None:
    """Every channel advertised with its bag schema; every message the client decoded is the
    bag's message of that topic and stamp (latched ones too: they keep their stamp)."""
    assert seen['decode_errors'] == 0
    assert set(seen['channels']) == set(topics)
    for topic, (msgtype, _) in topics.items():
        ch = seen['channels'][topic]
        assert (ch['encoding'], ch['schemaName'], ch['schemaEncoding']) == \
            ('cdr', msgtype, 'ros2msg')
        assert ch['schema'] == schema_text(msgtype)
    index = _bag_index(bag)
    assert seen['messages']
    for topic, log_time, digest in seen['messages']:
        assert digest in index.get((topic, int(log_time)), ()), (topic, log_time)


def test_address_forms_and_errors():
    assert parse_address('8765') == ViewAddress('127.0.0.1', 8765)
    assert parse_address('0.0.0.0:9000') == ViewAddress('0.0.0.0', 9000)
    assert parse_address('[::1]:8765') == ViewAddress('::1', 8765)
    assert parse_address('0').port == 0
    assert ViewAddress('::1', 1).url == 'ws://[::1]:1'
    for bad in ('', 'x', '70000', 'host:', ':8765', '[::1]8765', '-1'):
        with pytest.raises(ValueError, match=r'\[HOST:\]PORT'):
            parse_address(bad)


def test_told_to_bind_elsewhere_it_says_so(capsys):
    # An address of the documentation range is on no interface here: the bind fails, nothing
    # is sent anywhere; the warning comes first.
    with pytest.raises(ValueError, match='cannot listen there'):
        LiveView({'/clock': TOPICS['/clock']}, address=ViewAddress('198.51.100.1', 0))
    assert 'warning: the Foxglove server binds 198.51.100.1' in capsys.readouterr().err
    view = LiveView({'/clock': TOPICS['/clock']}, address=ViewAddress('127.0.0.1', 0))
    try:
        assert view.port > 0 and 'warning' not in capsys.readouterr().err
    finally:
        view.close()


@pytest.mark.slow
def test_a_late_viewer_of_a_paced_lockstep_run_gets_the_bags_bytes(tmp_path):
    port = _free_port()
    late = _client(port, '--seconds', '120', '--late-after', '1000000000',
                   '--decode', '/robot_description,/tf_static,/fsw/wrench')
    r = run_scenario('short_weld', mode='lockstep', duration=2.5, out=tmp_path / 'run',
                     report=False, progress=False,
                     view=ViewRequest(ViewAddress('127.0.0.1', port), rate=1.0))
    seen = _result(late)
    assert r.summary['status'] == 'ok', r.summary['reasons']
    _check_against_bag(seen, r.bag, _bag_topics(r.bag))
    first = min(int(t) for topic, t, _ in seen['messages'] if topic == '/joint_states')
    assert first >= 1_000_000_000  # it subscribed after the one-shot messages were published
    got = {topic for topic, t, _ in seen['messages']}
    assert {'/robot_description', '/tf_static'} <= got  # ... and still got them
    assert len(seen['decoded']['/tf_static']) == 2  # the plant's and the process's
    decoded = {ns: m.wrench for ns, m in read_decoded(r.bag, ['/fsw/wrench'])['/fsw/wrench']}
    assert seen['decoded']['/fsw/wrench']
    for log_time, msg in seen['decoded']['/fsw/wrench']:
        w = decoded[int(log_time)]
        assert [msg['wrench']['force'][k] for k in 'xyz'] == [w.force.x, w.force.y, w.force.z]
        assert [msg['wrench']['torque'][k] for k in 'xyz'] == \
            [w.torque.x, w.torque.y, w.torque.z]
        assert msg['header']['frame_id'] == 'tool'
    urdf = read_decoded(r.bag, ['/robot_description'])['/robot_description'][0][1].data
    assert seen['decoded']['/robot_description'][0][1]['data'] == urdf
    fox = r.summary['foxglove']
    assert fox['url'] == f'ws://127.0.0.1:{port}'
    assert fox['clients'] == 1 and fox['latched_sent'] >= 3
    assert 0 < len(seen['messages']) - fox['latched_sent'] <= fox['frames']


@pytest.mark.slow
def test_stalled_and_reconnecting_viewers_change_nothing_in_a_direct_run(tmp_path):
    plain = run_scenario('short_weld', mode='direct', duration=3.0, out=tmp_path / 'plain',
                         report=False, progress=False)
    port = _free_port()
    # Both end at their deadline: a stalled socket never sees the server close.
    stalled = _client(port, '--seconds', '15', '--slow')
    cycling = _client(port, '--seconds', '15', '--cycles', '1000')
    watched = run_scenario('short_weld', mode='direct', duration=3.0, out=tmp_path / 'watched',
                           report=False, progress=False,
                           view=ViewRequest(ViewAddress('127.0.0.1', port), rate=1.0))
    for proc in (stalled, cycling):
        seen = _result(proc)
        assert seen['decode_errors'] == 0
    assert seen['cycles'] >= 2
    assert watched.summary['status'] == 'ok', watched.summary['reasons']
    assert watched.summary['foxglove']['clients'] >= 3
    mcap = sorted((plain.bag).glob('*.mcap'))[0].name
    assert (watched.bag / mcap).read_bytes() == (plain.bag / mcap).read_bytes()


@pytest.mark.slow
@pytest.mark.live
def test_a_viewer_of_a_live_run_gets_the_bags_bytes_and_a_stalled_one_breaks_nothing(
        tmp_path):
    """The live server lives in the recorder process, fed by its subscriptions: no endpoint
    is added to the graph, so the cell publishes and records what it would without a viewer.
    This machine is shared (other test runs, other agents): late plant steps may fail the
    verdict; what the recorder got and what the viewer got must hold anyway."""
    port = _free_port()
    viewer = _client(port, '--seconds', '150', '--late-after', '2000000000',
                     '--decode', '/robot_description,/tf_static')
    stalled = _client(port, '--seconds', '15', '--slow')
    r = run_scenario('short_weld', mode='live', duration=6.0, out=tmp_path / 'live',
                     report=False, progress=False,
                     view=ViewRequest(ViewAddress('127.0.0.1', port)))
    seen = _result(viewer, timeout=200)
    _result(stalled)
    s = r.summary
    assert s['messages_lost'] == {}, s['messages_lost']
    # Under this shared load a run that misses real time may also latch a fault it causes.
    assert s['status'] == 'ok' or lost_real_time(s['reasons']), s['reasons']
    _check_against_bag(seen, r.bag, _bag_topics(r.bag))
    first = min(int(t) for topic, t, _ in seen['messages'] if topic == '/joint_states')
    assert first >= 2_000_000_000
    got = {t for t, _, _ in seen['messages']}
    assert {'/robot_description', '/tf_static'} <= got
    # What a person connecting Foxglove with the shipped layout sees: every panel fed, with
    # every topic it reads that the run published (a 6 s run has no force reference yet: it
    # comes when force control starts, and a viewer joining later gets it latched).
    from launch_scripts.app.foxglove_layout import layout, panel_topics
    from launch_scripts.bags.reader import bag_info
    published = {t.name for t in bag_info(r.bag).topics if t.count}
    unfed = {panel: sorted((topics & published) - got)
             for panel, topics in panel_topics(layout()).items()
             if (topics & published) - got or not topics & got}
    assert not unfed, unfed
    fox = s['foxglove']
    assert fox['url'] == f'ws://127.0.0.1:{port}' and fox['clients'] == 2
    print(f"\nlive short_weld with a viewer and a stalled viewer: status {s['status']}, "
          f"{s.get('late_plant_steps')} late plant steps, foxglove {fox}")


@pytest.mark.slow
def test_a_replay_is_served_with_the_bags_bytes(tmp_path):
    src = run_scenario('short_weld', mode='direct', duration=1.0, out=tmp_path / 'src',
                       report=False, progress=False)
    port = _free_port()
    viewer = _client(port, '--seconds', '60')
    stats: dict[str, int] = {}
    played = play_bag(src.bag, {'rate': 1.0, 'delay': 0.0, 'foxglove': f'127.0.0.1:{port}'},
                      view_stats=stats)
    seen = _result(viewer)
    _check_against_bag(seen, src.bag, _bag_topics(src.bag, recorded=True))  # a player
    # advertises what it has to play
    assert played.actual and stats['foxglove_clients'] == 1
    assert 0 < len(seen['messages']) - stats['foxglove_latched_sent'] <= stats['foxglove_frames']
