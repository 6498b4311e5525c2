"""The MAVLink link's transports: bytes in, bytes out (UDP, TCP client and server, raw serial).

Each yields (source key, data) chunks within a ``_Budget`` per pump: at most
``_MAX_DATAGRAMS_PER_PUMP`` chunks or ``_MAX_PUMP_S`` of reading. No pymavlink here
(autopilot/framing.py holds it); ``Link`` (autopilot/link.py) drives them.
"""

from __future__ import annotations

import errno
import math
import os
import select
import socket
import termios
from collections.abc import Callable, Iterator
from typing import Any

from tigris_companion.access import AddressRule, allowed
from tigris_companion.autopilot.errors import LinkError
from tigris_companion.autopilot.link_counters import LinkCounters
from tigris_companion.urls import Endpoint

_READ_SIZE = 65536
_UDP_PEER_MEMORY_S = 30.0  # udpin answers every peer heard within this time [s]
_TCP_RECONNECT_S = 0.5  # pause between TCP reconnect attempts [s]
_MAX_DATAGRAMS_PER_PUMP = 512  # datagrams (or stream chunks) read per pump; the rest waits for the next
_MAX_PUMP_S = 0.005  # and at most this long reading per pump [s]
_RCVBUF_BYTES = 1 << 21  # asked for; the kernel caps it at net.core.rmem_max

WaitHook = Callable[[list[int], float], list[int]]  # (file descriptors, at most [s]) -> the readable ones


def select_wait(fds: list[int], wait_s: float) -> list[int]:
    """The default wait: block in ``select`` until one of ``fds`` is readable or ``wait_s`` [s] passed."""
    return select.select(fds, [], [], wait_s)[0]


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
                # No SO_REUSEADDR: with it on both, Linux binds a second socket to a port another
                # one holds (also for port 0, which then hands out ports already in use) and each
                # datagram reaches only one of them. Without it a taken port is an error, and
                # UDP has no TIME_WAIT that a restart would have to wait out.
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
