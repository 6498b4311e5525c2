"""The MAVLink link, ``Link``: on its transports (autopilot/transports.py) and its framing and signing
(autopilot/framing.py, the only module that imports pymavlink). Role-neutral.

One ``Link`` serves both ends:

- the companion: ``Link.open(url, source_system=<vehicle sysid>, source_component=191,
  accept=(<vehicle sysid>, 1))`` hears only the configured autopilot;
- a vehicle endpoint (the SITL): ``Link.open("udpin:0.0.0.0:14550", source_system=1,
  source_component=1)`` with ``accept=None`` hears any GCS and answers every peer it heard.

URLs: ``udpin:HOST:PORT`` (bind; reply to the peers heard), ``udpout:HOST:PORT`` (send to),
``tcp:HOST:PORT`` (client, reconnects on its own), ``tcpin:HOST:PORT`` (server, any number of
clients), ``serial:/dev/ttyAMA0:921600`` (raw termios, no pyserial), parsed by
tigris_companion/urls.py. Port 0 (``udpin``, ``tcpin``) binds an OS-chosen port; ``local_address``
tells which.

Upwards it hands typed ``Message`` objects (name, fields by common.xml names, sender ids);
downwards ``send("MISSION_COUNT", target_system=1, ...)`` fills absent fields with zeros.
Garbage bytes, bad CRCs, unknown message ids and NaN/inf float fields are counted in
``counters``; only the first three are dropped (NaN is a legal "unset" in commands; the
vehicle state ignores NaN values). Time comes from the injected monotonic ``clock``; waiting
for traffic goes through the injectable ``wait`` hook (default: ``select``), which a lock-step
simulation replaces by stepping the simulated vehicle until a socket is readable
(closed_loop/lockstep.py).

Who is heard (docs/deployment.md, "Who the service hears"): ``udpout`` connects its socket to
the peer, so the kernel drops datagrams from any other address. ``udpin`` hears only the
``allow_from`` addresses (all, if none are given) and, with ``accept`` set, locks to the first
address that sends the accepted system's HEARTBEAT (released after 30 s of silence from it);
until then nothing else is handed up. With a ``signing_key`` every message sent is MAVLink 2
signed and every message received must carry a valid signature with a timestamp newer than
the last one of its stream (the MAVLink signing spec; ArduPilot: libraries/GCS_MAVLink/
GCS_Signing.cpp). Work per ``poll``/``recv`` pass is bounded: at most ``_MAX_DATAGRAMS_PER_PUMP``
datagrams or ``_MAX_PUMP_S`` of reading (transports.py), and a datagram whose candidate frames fail
their checksum ``_MAX_BAD_CANDIDATES`` times is dropped whole (framing.py), so garbage costs the
loop a bounded slice.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from tigris_companion import urls
from tigris_companion.access import AddressRule
from tigris_companion.autopilot.errors import LinkError
from tigris_companion.autopilot.framing import _Framer, _Signing, encode_fields, new_decoder, new_encoder
from tigris_companion.autopilot.link_counters import LinkCounters
from tigris_companion.autopilot.messages import Message
from tigris_companion.autopilot.transports import (
    WaitHook,
    _Budget,
    _Serial,
    _TcpClient,
    _TcpServer,
    _Transport,
    _Udp,
    select_wait,
)
from tigris_companion.urls import Endpoint, UrlError

_STREAM_FLUSH_S = 0.25  # a partial frame on a stream that has not completed for this long is dropped [s]


def parse_url(url: str) -> Endpoint:
    """A MAVLink connection URL -> Endpoint (the rules: tigris_companion/urls.py); LinkError if malformed."""
    try:
        return urls.parse_url(url)
    except UrlError as err:
        raise LinkError(url, err.reason) from None


class Link:
    """A MAVLink connection (see the module docstring)."""

    def __init__(
        self,
        url: str,
        *,
        source_system: int,
        source_component: int,
        accept: tuple[int, int] | None = None,
        allow_from: tuple[AddressRule, ...] | None = None,
        signing_key: bytes | None = None,
        signing_link_id: int = 0,
        clock: Callable[[], float] = time.monotonic,
        unix_clock: Callable[[], float] = time.time,
    ):
        """``allow_from`` applies to udpin only; ``signing_key`` (32 bytes) turns MAVLink 2 signing on.

        ``wait`` (an attribute, may be replaced after opening) is how the link waits for traffic.
        """
        self.url = url
        self.endpoint = parse_url(url)
        self.source_system = source_system
        self.source_component = source_component
        self.accept = accept
        self.clock = clock
        self.wait: WaitHook = select_wait
        self.counters = LinkCounters()
        self.last_rx_s: float | None = None
        self._queue: deque[Message] = deque()
        self._watched: dict[int, Callable[[], Any]] = {}
        self._framers: dict[Any, _Framer] = {}
        self._decoder = new_decoder()
        self._datagrams = self.endpoint.scheme in ("udpin", "udpout")
        self._encoder = new_encoder(source_system, source_component)
        self._signing = None if signing_key is None else _Signing(signing_key, signing_link_id, self._encoder, unix_clock)
        scheme = self.endpoint.scheme
        self._udp_lock = scheme == "udpin" and accept is not None  # lock to the autopilot's address
        if scheme in ("udpin", "udpout"):
            self._transport: _Transport = _Udp(self.endpoint, clock, self.counters, allow_from)
        elif scheme == "tcp":
            self._transport = _TcpClient(self.endpoint, clock, self.counters)
        elif scheme == "tcpin":
            self._transport = _TcpServer(self.endpoint)
        else:
            self._transport = _Serial(self.endpoint, clock, self.counters)

    @classmethod
    def open(cls, url: str, **kwargs) -> Link:
        return cls(url, **kwargs)

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def local_address(self) -> tuple[str, int] | None:
        """(host, port) actually bound, for udpin/tcpin (port 0 picks one)."""
        return self._transport.local_address

    def local_url(self, scheme: str | None = None) -> str:
        """A URL a peer can use to reach this endpoint (udpin -> udpout, tcpin -> tcp)."""
        host, port = self.local_address
        host = "127.0.0.1" if host in ("0.0.0.0", "") else host
        peer = scheme or {"udpin": "udpout", "tcpin": "tcp"}[self.endpoint.scheme]
        return f"{peer}:{host}:{port}"

    def close(self) -> None:
        self._transport.close()

    def watch(self, fileno: int, on_readable: Callable[[], Any]) -> None:
        """While waiting for messages, also wake when ``fileno`` is readable and call ``on_readable()``
        (which must not block): the service drains its observation feed during the loop's wait."""
        self._watched[fileno] = on_readable

    # -- sending -------------------------------------------------------------------------
    def send(self, name: str, **fields: Any) -> bool:
        """Encode and send one message; False if no peer could be reached (not an error)."""
        message = encode_fields(name, fields)
        if self._signing is not None:
            self._signing.before_send()
        data = message.pack(self._encoder)
        ok = self._transport.write(data)
        self.counters.tx_messages += 1
        if not ok:
            self.counters.send_errors += 1
        return ok

    def send_message(self, message: Message) -> bool:
        return self.send(message.name, **message.fields)

    def send_all(self, messages: list[Message]) -> None:
        for message in messages:
            self.send_message(message)

    # -- receiving -----------------------------------------------------------------------
    def _decode(self, key: Any, data: bytes, *, flush: bool = False) -> None:
        framer_key = "udp" if self._datagrams else key  # a datagram leaves no partial frame behind
        framer = self._framers.get(framer_key)
        if framer is None:
            framer = self._framers[framer_key] = _Framer()
        frames = framer.feed(data, self._decoder, self.counters, now_s=self.clock(),
                             datagram=self._datagrams or flush)
        for m in frames:
            if self._signing is not None:
                refused = self._signing.check(m)
                if refused is not None:
                    setattr(self.counters, refused, getattr(self.counters, refused) + 1)
                    continue
            src = (m.get_srcSystem(), m.get_srcComponent())
            if self.accept is not None and src != self.accept:
                self.counters.filtered += 1
                continue
            if self._udp_lock and self._transport.locked != key:
                if m.get_type() != "HEARTBEAT":
                    self.counters.filtered += 1  # nothing is heard before the autopilot's HEARTBEAT locks the link
                    continue
                self._transport.lock(key)
            fields = {}
            for fname in m.fieldnames:
                value = getattr(m, fname)
                if isinstance(value, float) and not math.isfinite(value):
                    self.counters.nan_fields += 1
                fields[fname] = value
            self.counters.rx_messages += 1
            self.last_rx_s = self.clock()
            self._queue.append(Message(m.get_type(), fields, src[0], src[1]))

    def _pump(self, wait_s: float) -> None:
        self._transport.maintain(self.clock())
        fds = self._transport.fileno_list() + list(self._watched)
        if wait_s > 0:
            if fds:
                for fd in self.wait(fds, wait_s):
                    if fd in self._watched:
                        self._watched[fd]()
            else:
                time.sleep(min(wait_s, 0.02))  # nothing to wait on (TCP reconnecting)
        for key, data in self._transport.read(_Budget(self.clock)):
            self._decode(key, data)
        if not self._datagrams:
            # a bogus header in stream garbage waits for bytes that belong to real frames;
            # when nothing completes for a while, give up on it so those frames come through
            now = self.clock()
            for key, framer in list(self._framers.items()):
                if framer.stuck_since_s is not None and now - framer.stuck_since_s > _STREAM_FLUSH_S:
                    self._decode(key, b"", flush=True)

    def recv(self, timeout_s: float = 0.0) -> Message | None:
        """The next message, waiting up to ``timeout_s`` [s]; None if none arrived."""
        deadline = self.clock() + timeout_s
        while not self._queue:
            remaining = deadline - self.clock()
            self._pump(max(0.0, min(remaining, 0.05)))
            if remaining <= 0:
                break
        return self._queue.popleft() if self._queue else None

    def poll(self) -> list[Message]:
        """Every message available now, without waiting."""
        self._pump(0.0)
        out = list(self._queue)
        self._queue.clear()
        return out

    def silent_for_s(self) -> float:
        """Seconds since the last accepted message (inf if none yet)."""
        return math.inf if self.last_rx_s is None else self.clock() - self.last_rx_s
