"""Watch the cell live: a Foxglove WebSocket server of the graph's topics (``--foxglove``).

:class:`LiveView` serves every topic it is given over the Foxglove WebSocket protocol
(``foxglove-sdk``: what Foxglove's ``Open connection -> Foxglove WebSocket`` speaks, subprotocol
``foxglove.sdk.v1``), each as a channel with its ``ros2msg`` schema (the message definition the
bag's MCAP Schema record holds) and ``cdr`` payloads: exactly the bytes the bag records, stamped
with the bag's timestamp (sim time). It is fed from where the bag is fed, never from the ROS
graph: the direct runner's bag batches, the lockstep runner's in-process tap, the live
recorder's subscriptions, the player's schedule (:meth:`LiveView.message`). So a viewer adds no
DDS endpoint and cannot change what the cell publishes or records.

- **Late joiners**: the last message of every event topic (``/robot_description``, the phase,
  the program events; every distinct ``/tf_static`` message, as transient-local publishers keep
  them) is sent to a client when it subscribes, with its own timestamp.
- **Bounded**: every client has an outbox of ``backlog`` messages (the SDK's); when a client
  reads too slowly the oldest frames of its outbox are dropped, never the run slowed. Logging a
  message never blocks; nothing is encoded for a topic no client subscribes.
- **Counted** (:meth:`LiveView.stats`): clients that subscribed, frames handed to clients
  (messages x subscribed clients) and their bytes, messages latched, and the SDK's notices
  that a client's outbox was full (it drops the oldest frames and does not report how many).
- **Pacing** (:meth:`LiveView.pace`): with ``rate`` a direct or lockstep run is slowed to
  ``rate`` x wall clock so that the view follows the weld as it would happen; without, it
  streams as fast as the run computes.
- **Network**: binds 127.0.0.1 unless told otherwise; another address is said on stderr
  (``docs/architecture.md`` §9, network surfaces).
"""

from __future__ import annotations

from dataclasses import dataclass
import logging
import sys
import time
from typing import Any, cast, Mapping

LOOPBACK = '127.0.0.1'
DEFAULT_PORT = 8765
#: Messages buffered per client before its oldest frames are dropped (~0.2 s of the cell).
BACKLOG = 1024
#: Distinct messages of a multi-publisher event topic kept for late joiners (``/tf_static``).
LATCH_MAX = 16


@dataclass(frozen=True)
class ViewAddress:
    """Where the server listens; ``port`` 0 takes a free one."""

    host: str = LOOPBACK
    port: int = DEFAULT_PORT

    @property
    def url(self) -> str:
        host = f'[{self.host}]' if ':' in self.host else self.host
        return f'ws://{host}:{self.port}'

    @property
    def loopback(self) -> bool:
        return self.host in ('localhost', '::1') or self.host.startswith('127.')


def parse_address(text: str, *, where: str = '--foxglove') -> ViewAddress:
    """``[HOST:]PORT`` (``8765``, ``127.0.0.1:8765``, ``[::1]:8765``) as a :class:`ViewAddress`.

    Raises
    ------
    ValueError
        Naming ``where``, the value and the allowed form.
    """
    raw = str(text).strip()
    host, port_text = LOOPBACK, raw
    if raw.startswith('['):
        end = raw.find(']')
        if end < 0 or raw[end + 1:end + 2] != ':':
            raise ValueError(f'{where} {text!r}: expected [HOST:]PORT, e.g. 8765 or '
                             '127.0.0.1:8765')
        host, port_text = raw[1:end], raw[end + 2:]
    elif ':' in raw:
        host, port_text = raw.rsplit(':', 1)
    try:
        port = int(port_text)
    except ValueError:
        port = -1
    if not host or not 0 <= port <= 65535:
        raise ValueError(f'{where} {text!r}: expected [HOST:]PORT with PORT in [0, 65535] '
                         '(0: any free port), e.g. 8765 or 127.0.0.1:8765')
    return ViewAddress(host, port)


def schema_text(msgtype: str) -> str:
    """The ``ros2msg`` schema of a message type: its definition with those of the types it
    uses, as the bag's MCAP Schema record stores it (rosbags' Jazzy typestore)."""
    from launch_scripts.bags.catalogue import TYPESTORE
    text: str = TYPESTORE.generate_msgdef(msgtype, ros_version=2)[0]
    return text


class _Notices(logging.Handler):
    """Counts the SDK's log records that say a client's outbox was full."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.full = 0

    def emit(self, record: logging.LogRecord) -> None:
        if 'outbox for client' in record.getMessage():
            self.full += 1


class LiveView:
    """A Foxglove WebSocket server of ``topics`` (see the module docstring).

    Parameters
    ----------
    topics : mapping
        Topic -> ``(message type, QoS kind)``; ``event`` topics are latched for late joiners.
    address : ViewAddress
        Where to listen.
    rate : float or None
        Pace :meth:`pace` to ``rate`` x wall clock (None: never wait).
    backlog : int
        Messages buffered per client.
    name : str
        Server name shown by the client.
    """

    def __init__(self, topics: Mapping[str, tuple[str, str]], *, address: ViewAddress,
                 rate: float | None = None, backlog: int = BACKLOG,
                 name: str = 'fsw_cell') -> None:
        import foxglove

        if rate is not None and not 1e-3 <= rate <= 1e3:
            raise ValueError(f'--rate {rate}: out of range; allowed [0.001, 1000]')
        if not address.loopback:
            print(f'warning: the Foxglove server binds {address.host}:{address.port}: every '
                  'host that reaches this address can watch the cell (default 127.0.0.1)',
                  file=sys.stderr)
        self.address = address
        self.rate = rate
        self._latched: dict[str, list[tuple[int, bytes]]] = {}  # (stamp, CDR)
        self._subs: dict[int, set[int]] = {}          # channel id -> subscribed client ids
        self.clients: set[int] = set()
        self.frames = 0
        self.bytes = 0
        self.latched_sent = 0
        self._notices = _Notices()
        logging.getLogger('foxglove').addHandler(self._notices)
        self._context = foxglove.Context()
        self._channels: dict[str, Any] = {}
        self._route: dict[str, tuple[Any, set[int], bool]] = {}  # topic -> (channel, subs,
        # latched)
        self._by_id: dict[int, str] = {}
        for topic, (msgtype, kind) in topics.items():
            ch = foxglove.Channel(topic, message_encoding='cdr', context=self._context,
                                  schema=foxglove.Schema(name=msgtype, encoding='ros2msg',
                                                         data=schema_text(msgtype).encode()))
            self._channels[topic] = ch
            self._by_id[ch.id()] = topic
            self._route[topic] = (ch, self._subs.setdefault(ch.id(), set()), kind == 'event')
        try:
            self._server: Any = foxglove.start_server(
                name=name, host=address.host, port=address.port, context=self._context,
                server_listener=cast(Any, self), message_backlog_size=int(backlog))
        except Exception as exc:
            logging.getLogger('foxglove').removeHandler(self._notices)
            raise ValueError(f'--foxglove {address.host}:{address.port}: cannot listen there: '
                             f'{exc}') from None
        self.port = int(self._server.port)
        self._wall0: float | None = None
        self._sim0 = 0

    @property
    def url(self) -> str:
        return ViewAddress(self.address.host, self.port).url

    # --- the SDK's listener (called on the server's threads) ------------------------------

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self._subs.setdefault(channel.id, set()).add(client.id)
        self.clients.add(client.id)
        topic = self._by_id.get(channel.id)
        if topic is None:
            return
        for ns, raw in list(self._latched.get(topic, ())):
            self._channels[topic].log(raw, log_time=ns, sink_id=client.id)
            self.latched_sent += 1

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        self._subs.get(channel.id, set()).discard(client.id)

    # --- what the run feeds --------------------------------------------------------------

    def message(self, topic: str, stamp_ns: int, raw: bytes) -> None:
        """One message of ``topic`` (its CDR bytes, its bag timestamp) to every subscriber."""
        route = self._route.get(topic)
        if route is None:
            return
        ch, subs, latch = route
        if latch:
            kept = self._latched.setdefault(topic, [])
            data = bytes(raw)
            if topic != '/tf_static':
                kept[:] = [(int(stamp_ns), data)]
            elif all(data != d for _, d in kept):
                kept.append((int(stamp_ns), data))
                del kept[:-LATCH_MAX]
        n = len(subs)
        if n:
            ch.log(bytes(raw), log_time=int(stamp_ns))
            self.frames += n
            self.bytes += n * len(raw)

    def pace(self, sim_ns: int) -> bool:
        """Wait until ``sim_ns`` is due at ``rate`` x wall clock (from the first call); True when
        paced (the caller hands over what it gathered now, so the view follows)."""
        if self.rate is None:
            return False
        now = time.perf_counter()
        if self._wall0 is None:
            self._wall0, self._sim0 = now, int(sim_ns)
            return True
        due = self._wall0 + (int(sim_ns) - self._sim0) * 1e-9 / self.rate
        if due > now:
            time.sleep(due - now)
        return True

    def stats(self) -> dict[str, int]:
        """Integer counters (module docstring), the keys of :data:`STAT_KEYS`."""
        return {'foxglove_port': self.port, 'foxglove_clients': len(self.clients),
                'foxglove_frames': self.frames, 'foxglove_bytes': self.bytes,
                'foxglove_latched_sent': self.latched_sent,
                'foxglove_outbox_full_notices': self._notices.full}

    def close(self) -> dict[str, int]:
        """Stop the server (idempotent); returns :meth:`stats`."""
        server = getattr(self, '_server', None)
        if server is not None:
            server.stop()
            self._server = None
            logging.getLogger('foxglove').removeHandler(self._notices)
        return self.stats()


STAT_KEYS = ('foxglove_port', 'foxglove_clients', 'foxglove_frames', 'foxglove_bytes',
             'foxglove_latched_sent', 'foxglove_outbox_full_notices')


def summary_of(stats: Mapping[str, int], host: str) -> dict[str, Any]:
    """The run summary's ``foxglove`` entry from :meth:`LiveView.stats` (or a node's counters
    that hold them): the URL, clients that subscribed, frames and bytes handed to them,
    latched messages sent to late joiners, the SDK's outbox-full notices."""
    out: dict[str, Any] = {'url': ViewAddress(host, int(stats.get('foxglove_port', 0))).url}
    for key in STAT_KEYS[1:]:
        out[key.removeprefix('foxglove_')] = int(stats.get(key, 0))
    return out


@dataclass(frozen=True)
class ViewRequest:
    """What the command line asked for: where to serve, and the pacing of direct and lockstep
    runs. :meth:`start` serves in this process; :meth:`param` is the recorder's or player's
    ``foxglove`` parameter (the live run's server lives in its recorder process)."""

    address: ViewAddress
    rate: float | None = None

    def start(self, topics: Mapping[str, tuple[str, str]]) -> LiveView:
        view = LiveView(topics, address=self.address, rate=self.rate)
        print(f'foxglove: {view.url} (Foxglove: Open connection -> Foxglove WebSocket)',
              file=sys.stderr)
        return view

    def param(self) -> str:
        return f'{self.address.host}:{self.address.port}'


__all__ = ['BACKLOG', 'DEFAULT_PORT', 'LiveView', 'LOOPBACK', 'parse_address', 'schema_text',
           'STAT_KEYS', 'summary_of', 'ViewAddress', 'ViewRequest']
