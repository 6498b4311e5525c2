"""The MAVLink link: the ONLY module that imports pymavlink. Role-neutral.

One ``Link`` serves both ends:

- the companion: ``Link.open(url, source_system=<vehicle sysid>, source_component=191,
  accept=(<vehicle sysid>, 1))`` hears only the configured autopilot;
- a vehicle endpoint (the SITL): ``Link.open("udpin:0.0.0.0:14550", source_system=1,
  source_component=1)`` with ``accept=None`` hears any GCS and answers every peer it heard.

URLs: ``udpin:HOST:PORT`` (bind; reply to the peers heard), ``udpout:HOST:PORT`` (send to),
``tcp:HOST:PORT`` (client, reconnects on its own), ``tcpin:HOST:PORT`` (server, any number of
clients), ``serial:/dev/ttyAMA0:921600`` (raw termios, no pyserial). Port 0 binds an OS-chosen
port; ``local_address`` tells which.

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
datagrams or ``_MAX_PUMP_S`` of reading, and a datagram whose candidate frames fail their
checksum ``_MAX_BAD_CANDIDATES`` times is dropped whole, so garbage costs the loop a bounded slice.
"""

from __future__ import annotations

import errno
import hashlib
import hmac
import math
import os
import select
import socket
import termios
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as _dialect

from tigris_companion.access import AddressRule, allowed
from tigris_companion.autopilot.errors import LinkError
from tigris_companion.autopilot.messages import Message

SCHEMES = ("udpin", "udpout", "tcp", "tcpin", "serial")
_READ_SIZE = 65536
_UDP_PEER_MEMORY_S = 30.0  # udpin answers every peer heard within this time [s]
_TCP_RECONNECT_S = 0.5  # pause between TCP reconnect attempts [s]
_STREAM_FLUSH_S = 0.25  # a partial frame on a stream that has not completed for this long is dropped [s]
_MAX_DATAGRAMS_PER_PUMP = 512  # datagrams (or stream chunks) read per pump; the rest waits for the next
_MAX_PUMP_S = 0.005  # and at most this long reading per pump [s]
_MAX_BAD_CANDIDATES = 16  # failed frame candidates in one datagram before the rest of it is dropped
_RCVBUF_BYTES = 1 << 21  # asked for; the kernel caps it at net.core.rmem_max
_SIGNING_EPOCH_UNIX_S = 1_420_070_400  # 2015-01-01 00:00 UTC: MAVLink signing timestamps count 10 us from here
_SIGNING_NEW_STREAM_S = 60.0  # a new signed stream may lag our timestamp by this much (MAVLink signing spec)

WaitHook = Callable[[list[int], float], list[int]]  # (file descriptors, at most [s]) -> the readable ones


def select_wait(fds: list[int], wait_s: float) -> list[int]:
    """The default wait: block in ``select`` until one of ``fds`` is readable or ``wait_s`` [s] passed."""
    return select.select(fds, [], [], wait_s)[0]


@dataclass(frozen=True)
class Endpoint:
    """A parsed connection URL."""

    scheme: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    def __str__(self) -> str:
        if self.scheme == "serial":
            return f"serial:{self.device}:{self.baud}"
        return f"{self.scheme}:{self.host}:{self.port}"


def parse_url(url: str) -> Endpoint:
    """``scheme:host:port`` or ``serial:device:baud`` -> Endpoint; LinkError if malformed."""
    scheme, sep, rest = url.partition(":")
    if not sep or scheme not in SCHEMES:
        raise LinkError(url, f"unknown connection URL; expected one of {', '.join(s + ':' for s in SCHEMES)}")
    head, sep, tail = rest.rpartition(":")
    if not sep or not head or not tail.isdigit():
        what = "serial:DEVICE:BAUD" if scheme == "serial" else f"{scheme}:HOST:PORT"
        raise LinkError(url, f"expected {what}")
    if scheme == "serial":
        return Endpoint(scheme, device=head, baud=int(tail))
    port = int(tail)
    if port > 65535:
        raise LinkError(url, f"port {port} out of range")
    return Endpoint(scheme, host=head, port=port)


@dataclass
class LinkCounters:
    """What the link saw. Drops are counted, never fatal."""

    rx_messages: int = 0  # messages handed up
    tx_messages: int = 0
    garbage_bytes: int = 0  # bytes that were not part of any MAVLink frame
    bad_crc: int = 0  # frames with a bad checksum (dropped)
    unknown: int = 0  # frames with a message id this dialect does not know (dropped)
    nan_fields: int = 0  # NaN/inf float fields seen (message still handed up)
    filtered: int = 0  # valid messages from a system/component we do not listen to
    send_errors: int = 0  # writes that failed (peer gone; retried by the protocol)
    reconnects: int = 0  # TCP (re)connections made after the first
    datagrams: int = 0  # UDP datagrams read, heard or not
    foreign: int = 0  # datagrams from an address not heard (allow_from, or another than the locked peer)
    unsigned: int = 0  # with a signing key: messages without a signature (dropped)
    bad_signature: int = 0  # with a signing key: wrong signature or a replayed timestamp (dropped)
    locks: int = 0  # udpin: times the link locked to the autopilot's address


# ---------------------------------------------------------------------------------------
# transports: bytes in, bytes out; each yields (source key, data) chunks within a budget


class _Budget:
    """What one pump may read: at most ``_MAX_DATAGRAMS_PER_PUMP`` chunks and ``_MAX_PUMP_S`` of time,
    decoding included (the transports yield lazily, so the clock is read after each chunk is handled)."""

    def __init__(self, clock: Callable[[], float]):
        self._clock = clock
        self._left = _MAX_DATAGRAMS_PER_PUMP
        self._deadline_s = clock() + _MAX_PUMP_S

    def spend(self) -> bool:
        """True (and one chunk spent) while budget is left; the first chunk always is."""
        if self._left <= 0 or (self._left < _MAX_DATAGRAMS_PER_PUMP and self._clock() > self._deadline_s):
            return False
        self._left -= 1
        return True


class _Transport:
    def fileno_list(self) -> list[int]:
        raise NotImplementedError

    def read(self, budget: _Budget) -> Iterator[tuple[Any, bytes]]:
        raise NotImplementedError

    def write(self, data: bytes) -> bool:
        raise NotImplementedError

    def maintain(self, now_s: float) -> None:
        """Periodic work (reconnects)."""

    def close(self) -> None:
        raise NotImplementedError

    @property
    def local_address(self) -> tuple[str, int] | None:
        return None


class _Udp(_Transport):
    """udpout: connected to its peer (the kernel drops every other sender). udpin: hears the
    ``allow_from`` addresses, or only the locked peer once ``lock`` was called."""

    def __init__(self, endpoint: Endpoint, clock: Callable[[], float], counters: LinkCounters,
                 allow_from: tuple[AddressRule, ...] | None):
        self._clock = clock
        self._counters = counters
        self._allow = allow_from
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setblocking(False)
        self._peers: dict[tuple[str, int], float] = {}
        self._connected = endpoint.scheme == "udpout"
        self.locked: tuple[str, int] | None = None
        try:
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, _RCVBUF_BYTES)
            if endpoint.scheme == "udpin":
                self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                self._sock.bind((endpoint.host, endpoint.port))
            else:
                peer = (socket.gethostbyname(endpoint.host), endpoint.port)
                self._sock.bind(("0.0.0.0" if endpoint.host not in ("127.0.0.1", "localhost") else "127.0.0.1", 0))
                self._sock.connect(peer)
        except OSError as err:
            self._sock.close()
            raise LinkError(str(endpoint), f"cannot open UDP socket: {err.strerror or err}") from err

    def lock(self, address: tuple[str, int]) -> None:
        """Hear (and answer) only ``address`` from now on, until it is silent for _UDP_PEER_MEMORY_S."""
        self.locked = address
        self._peers = {address: self._clock()}
        self._counters.locks += 1

    def maintain(self, now_s: float) -> None:
        if self.locked is not None and now_s - self._peers.get(self.locked, -math.inf) > _UDP_PEER_MEMORY_S:
            self.locked = None  # the autopilot moved (e.g. a router restarted): lock again on its next HEARTBEAT

    def fileno_list(self) -> list[int]:
        return [self._sock.fileno()]

    def read(self, budget: _Budget) -> Iterator[tuple[Any, bytes]]:
        while budget.spend():
            try:
                data, addr = self._sock.recvfrom(_READ_SIZE)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ICMP port unreachable on a connected socket
                return
            self._counters.datagrams += 1
            if self._connected:
                yield addr, data
            elif (self.locked is not None and addr != self.locked) or not allowed(addr, self._allow):
                self._counters.foreign += 1
            else:
                self._peers[addr] = self._clock()
                yield addr, data

    def write(self, data: bytes) -> bool:
        if self._connected:
            try:
                self._sock.send(data)
                return True
            except OSError:
                return False
        now = self._clock()
        self._peers = {a: t for a, t in self._peers.items() if now - t < _UDP_PEER_MEMORY_S}
        ok = True
        for addr in self._peers:
            try:
                self._sock.sendto(data, addr)
            except OSError:
                ok = False
        return ok and bool(self._peers)

    def close(self) -> None:
        self._sock.close()

    @property
    def local_address(self) -> tuple[str, int]:
        return self._sock.getsockname()[:2]


class _TcpClient(_Transport):
    def __init__(self, endpoint: Endpoint, clock: Callable[[], float], counters: LinkCounters):
        self._endpoint = endpoint
        self._clock = clock
        self._counters = counters
        self._sock: socket.socket | None = None
        self._connected = False
        self._next_attempt_s = -math.inf
        self._ever_connected = False
        self._generation = 0  # new parser state per connection
        self.maintain(clock())

    def _drop(self) -> None:
        if self._sock is not None:
            self._sock.close()
        self._sock = None
        self._connected = False
        self._next_attempt_s = self._clock() + _TCP_RECONNECT_S

    def maintain(self, now_s: float) -> None:
        if self._sock is not None:
            if not self._connected:
                err = self._sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
                if err == 0:
                    try:
                        self._sock.getpeername()
                    except OSError:
                        return  # still connecting
                    self._on_connected()
                elif err not in (errno.EINPROGRESS, errno.EALREADY):
                    self._drop()
            return
        if now_s < self._next_attempt_s:
            return
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock = sock
        try:
            rc = sock.connect_ex((self._endpoint.host, self._endpoint.port))
        except OSError:  # the host name stopped resolving (socket.gaierror): a failed attempt, tried again
            rc = errno.EHOSTUNREACH
        if rc == 0:
            self._on_connected()
        elif rc not in (errno.EINPROGRESS, errno.EWOULDBLOCK, errno.EALREADY):
            self._drop()

    def _on_connected(self) -> None:
        self._connected = True
        self._generation += 1
        if self._ever_connected:
            self._counters.reconnects += 1
        self._ever_connected = True

    def fileno_list(self) -> list[int]:
        return [self._sock.fileno()] if self._sock is not None and self._connected else []

    def read(self, budget: _Budget) -> Iterator[tuple[Any, bytes]]:
        while self._sock is not None and self._connected and budget.spend():
            try:
                data = self._sock.recv(_READ_SIZE)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                data = b""
            if not data:
                self._drop()
                return
            yield ("tcp", self._generation), data

    def write(self, data: bytes) -> bool:
        if self._sock is None or not self._connected:
            return False
        try:
            self._sock.sendall(data)
            return True
        except OSError:
            self._drop()
            return False

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
        self._sock = None


class _TcpServer(_Transport):
    def __init__(self, endpoint: Endpoint):
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._listener.bind((endpoint.host, endpoint.port))
            self._listener.listen(8)
        except OSError as err:
            self._listener.close()
            raise LinkError(str(endpoint), f"cannot listen: {err.strerror or err}") from err
        self._listener.setblocking(False)
        self._clients: dict[int, socket.socket] = {}

    def fileno_list(self) -> list[int]:
        return [self._listener.fileno(), *self._clients]

    def maintain(self, now_s: float) -> None:
        while True:
            try:
                sock, _ = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._clients[sock.fileno()] = sock

    def read(self, budget: _Budget) -> Iterator[tuple[Any, bytes]]:
        self.maintain(0.0)
        for fd, sock in list(self._clients.items()):
            while budget.spend():
                try:
                    data = sock.recv(_READ_SIZE)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    data = b""
                if not data:
                    sock.close()
                    del self._clients[fd]
                    break
                yield ("tcp", id(sock)), data

    def write(self, data: bytes) -> bool:
        ok = bool(self._clients)
        for fd, sock in list(self._clients.items()):
            try:
                sock.sendall(data)
            except OSError:
                sock.close()
                del self._clients[fd]
                ok = False
        return ok

    def close(self) -> None:
        for sock in self._clients.values():
            sock.close()
        self._clients.clear()
        self._listener.close()

    @property
    def local_address(self) -> tuple[str, int]:
        return self._listener.getsockname()[:2]


_BAUDS = {b: getattr(termios, f"B{b}") for b in (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 921600, 1500000) if hasattr(termios, f"B{b}")}


class _Serial(_Transport):
    """A raw 8N1 serial port; if the device vanishes (USB unplugged) it is reopened every second."""

    def __init__(self, endpoint: Endpoint, clock: Callable[[], float], counters: LinkCounters):
        if endpoint.baud not in _BAUDS:
            raise LinkError(str(endpoint), f"unsupported baud rate {endpoint.baud}; use one of {sorted(_BAUDS)}")
        self._endpoint = endpoint
        self._clock = clock
        self._counters = counters
        self._next_attempt_s = -math.inf
        self._fd: int | None = self._open()

    def _open(self) -> int:
        endpoint = self._endpoint
        try:
            fd = os.open(endpoint.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as err:
            raise LinkError(str(endpoint), f"cannot open {endpoint.device}: {err.strerror}") from err
        try:
            attrs = termios.tcgetattr(fd)
            attrs[0] = 0  # iflag: raw
            attrs[1] = 0  # oflag: raw
            attrs[2] = termios.CS8 | termios.CREAD | termios.CLOCAL  # cflag
            attrs[3] = 0  # lflag: no echo, no canonical mode
            attrs[4] = attrs[5] = _BAUDS[endpoint.baud]
            termios.tcsetattr(fd, termios.TCSANOW, attrs)
        except termios.error as err:
            os.close(fd)
            raise LinkError(str(endpoint), f"not a serial device: {err}") from err
        return fd

    def _drop(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
        self._fd = None
        self._next_attempt_s = self._clock() + 1.0

    def maintain(self, now_s: float) -> None:
        if self._fd is not None or now_s < self._next_attempt_s:
            return
        try:
            self._fd = self._open()
            self._counters.reconnects += 1
        except LinkError:
            self._next_attempt_s = now_s + 1.0

    def fileno_list(self) -> list[int]:
        return [] if self._fd is None else [self._fd]

    def read(self, budget: _Budget) -> Iterator[tuple[Any, bytes]]:
        while self._fd is not None and budget.spend():
            try:
                data = os.read(self._fd, _READ_SIZE)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # EIO / ENXIO: the device went away
                self._drop()
                return
            if not data:
                return
            yield "serial", data

    def write(self, data: bytes) -> bool:
        if self._fd is None:
            return False
        try:
            os.write(self._fd, data)
            return True
        except BlockingIOError:
            return False
        except OSError:
            self._drop()
            return False

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
        self._fd = None


# ---------------------------------------------------------------------------------------
# encoding and decoding


def _message_class(name: str):
    cls = getattr(_dialect, f"MAVLink_{name.lower()}_message", None)
    if cls is None:
        raise ValueError(f"unknown MAVLink message name {name!r}")
    return cls


def _default(fieldtype: str, array_length: int) -> Any:
    if fieldtype == "char":
        return b""
    base = 0.0 if fieldtype in ("float", "double") else 0
    return [base] * array_length if array_length else base


def encode_fields(name: str, fields: dict[str, Any]):
    """A pymavlink message object for ``name`` with ``fields`` (absent ones zero)."""
    cls = _message_class(name)
    unknown = set(fields) - set(cls.fieldnames)
    if unknown:
        raise ValueError(f"{name} has no field(s) {sorted(unknown)}")
    kwargs = {}
    for fname, ftype, alen in zip(cls.fieldnames, cls.fieldtypes, cls.array_lengths):
        value = fields.get(fname, _default(ftype, alen))
        if ftype == "char" and isinstance(value, str):
            value = value.encode("utf-8")
        kwargs[fname] = value
    return cls(**kwargs)



_V1, _V2 = 0xFE, 0xFD


class _Framer:
    """Cuts a byte stream into MAVLink frames. Unlike pymavlink's parser, a frame that fails its
    checksum drops only its start byte and the search resumes right after it, so a bogus
    header in garbage cannot swallow the real frames that follow."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.stuck_since_s: float | None = None  # when the buffered partial frame last grew a frame

    def feed(self, data: bytes, decoder, counters: LinkCounters, *, now_s: float, datagram: bool = False) -> list:
        """Frames completed by ``data``. With ``datagram`` (UDP: frames never span datagrams, or
        a stream flushed after a stall) a frame cut short by the end of the bytes is a bogus
        header: skip its start byte."""
        out = self._feed(data, decoder, counters, datagram)
        if not self.buf:
            self.stuck_since_s = None
        elif out or self.stuck_since_s is None:
            self.stuck_since_s = now_s
        return out

    def _feed(self, data: bytes, decoder, counters: LinkCounters, datagram: bool) -> list:
        buf = self.buf
        buf.extend(data)
        out = []
        i = 0
        n = len(buf)
        failures = 0  # candidates skipped one byte on; a datagram stops being searched after _MAX_BAD_CANDIDATES
        while i < n:
            if datagram and failures >= _MAX_BAD_CANDIDATES:
                counters.garbage_bytes += n - i
                i = n
                break
            starts = [j for j in (buf.find(_V2, i), buf.find(_V1, i)) if j >= 0]
            if not starts:
                counters.garbage_bytes += n - i
                i = n
                break
            j = min(starts)
            counters.garbage_bytes += j - i
            i = j
            if n - i < 3 and not datagram:
                break
            if n - i < 3:
                counters.garbage_bytes += n - i
                i = n
                break
            if buf[i] == _V2:
                flags = buf[i + 2]
                if flags & ~0x01:
                    counters.garbage_bytes += 1  # not a MAVLink 2 header
                    i += 1
                    failures += 1
                    continue
                size = 12 + buf[i + 1] + (13 if flags & 0x01 else 0)
            else:
                size = 8 + buf[i + 1]
            if n - i < size:
                if not datagram:
                    break
                counters.garbage_bytes += 1
                i += 1
                failures += 1
                continue
            try:
                m = decoder.decode(bytearray(buf[i : i + size]))
            except Exception:  # bad checksum or mangled header: resync one byte on
                counters.bad_crc += 1
                i += 1
                failures += 1
                continue
            if isinstance(m, _dialect.MAVLink_unknown):
                # An unknown id has no CRC_EXTRA, so its checksum proves nothing: it may be a bogus
                # header in garbage spanning a real frame. Resync one byte on, as for a bad CRC.
                counters.unknown += 1
                i += 1
                failures += 1
                continue
            i += size
            out.append(m)
        self.buf = buf[i:]
        return out


class _Signing:
    """MAVLink 2 message signing (the spec's "Message Signing"; ArduPilot: libraries/GCS_MAVLink/GCS_Signing.cpp).

    Outgoing: pymavlink signs with our ``link_id`` and a timestamp [10 us since 2015-01-01] kept at
    least at the wall clock. Incoming: the signature (first 6 bytes of SHA-256 over key + frame
    without them) is checked in constant time before anything else, and only then the timestamp:
    newer than the last one of its stream (link id, system, component), or for a new stream at
    most a minute behind ours. pymavlink's own check records a stream's timestamp before it checks
    the signature, so one forged frame could lock a stream out; this one does not.
    """

    def __init__(self, key: bytes, link_id: int, encoder, unix_clock: Callable[[], float]):
        self.key = key
        self._unix_clock = unix_clock
        self._encoder = encoder
        self._streams: dict[tuple[int, int, int], int] = {}
        encoder.signing.secret_key = key
        encoder.signing.link_id = link_id
        encoder.signing.sign_outgoing = True
        encoder.signing.timestamp = self._now()

    def _now(self) -> int:
        return max(0, int((self._unix_clock() - _SIGNING_EPOCH_UNIX_S) * 100_000))

    def before_send(self) -> None:
        self._encoder.signing.timestamp = max(self._encoder.signing.timestamp, self._now())

    def check(self, m) -> str | None:
        """None if ``m`` is validly signed; else "unsigned" or "bad_signature"."""
        buf = bytes(m.get_msgbuf())
        if buf[0] != _V2 or not buf[2] & 0x01:
            return "unsigned"
        expected = hashlib.sha256(self.key + buf[:-6]).digest()[:6]
        if not hmac.compare_digest(expected, buf[-6:]):
            return "bad_signature"
        stream = (buf[-13], m.get_srcSystem(), m.get_srcComponent())
        timestamp = int.from_bytes(buf[-12:-6], "little")
        last = self._streams.get(stream)
        ours = self._encoder.signing.timestamp
        if (last is not None and timestamp <= last) or (
                last is None and timestamp + int(_SIGNING_NEW_STREAM_S * 100_000) < ours):
            return "bad_signature"  # a replay (or a stream that starts far in the past)
        self._streams[stream] = timestamp
        self._encoder.signing.timestamp = max(ours, timestamp)
        return None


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
        self._decoder = _dialect.MAVLink(None)
        self._decoder.robust_parsing = True
        self._datagrams = self.endpoint.scheme in ("udpin", "udpout")
        self._encoder = _dialect.MAVLink(None, srcSystem=source_system, srcComponent=source_component)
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
