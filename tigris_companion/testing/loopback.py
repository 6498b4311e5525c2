"""Loopback tools for tests and benchmarks: a lossy UDP proxy and a minimal vehicle endpoint.

``LossyUdpProxy(upstream, loss=0.2, seed=1)`` forwards datagrams between one client and an
upstream UDP endpoint, dropping each with probability ``loss`` (seeded ``numpy`` generator) and
optionally interleaving garbage bytes. ``ReceiverEndpoint(options)`` is a vehicle built from
``MissionReceiver`` on a ``Link`` (HEARTBEAT at 2 Hz naming the flavour's autopilot; mission
protocol only), with any flavour's storage and transfer rules (``ReceiverOptions.ardupilot()``,
``.px4()``, ``.mavsdk()``). Both run in a
daemon thread between ``start()``/``stop()`` (or as context managers); nothing runs on import.
"""

from __future__ import annotations

import select
import socket
import threading
import time

import numpy as np

from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.mavlink_ids import MavType
from tigris_companion.autopilot.mission_protocol import MissionReceiver, ReceiverOptions


class LossyUdpProxy:
    def __init__(self, upstream: tuple[str, int], *, loss: float = 0.0, seed: int = 0, garbage_every: int = 0):
        self.upstream = upstream
        self.loss = loss
        self.garbage_every = garbage_every
        self._rng = np.random.default_rng(seed)
        self._front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._front.bind(("127.0.0.1", 0))
        self._back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._back.bind(("127.0.0.1", 0))
        self._client: tuple[str, int] | None = None
        self._blackout_until = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lossy-proxy", daemon=True)
        self.forwarded = 0
        self.dropped = 0

    @property
    def url(self) -> str:
        """Where the companion connects (``udpout:``)."""
        return f"udpout:127.0.0.1:{self._front.getsockname()[1]}"

    def start(self) -> LossyUdpProxy:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._front.close()
        self._back.close()

    def __enter__(self) -> LossyUdpProxy:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _garbage(self) -> bytes:
        data = bytearray(self._rng.integers(0, 256, size=int(self._rng.integers(3, 40))).astype(np.uint8).tobytes())
        data[0] = 0xFD  # a bogus MAVLink 2 start marker
        return bytes(data)

    def blackout(self, seconds: float) -> None:
        """Drop everything, both ways, for ``seconds`` from now (a radio out of range)."""
        self._blackout_until = time.monotonic() + seconds

    def _forward(self, sock: socket.socket, data: bytes, addr: tuple[str, int]) -> None:
        if self._rng.random() < self.loss or time.monotonic() < self._blackout_until:
            self.dropped += 1
            return
        self.forwarded += 1
        if self.garbage_every and self.forwarded % self.garbage_every == 0:
            sock.sendto(self._garbage(), addr)
            data = self._garbage() + data
        sock.sendto(data, addr)

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._front, self._back], [], [], 0.05)
            for sock in ready:
                try:
                    data, addr = sock.recvfrom(65536)
                except OSError:
                    continue
                if sock is self._front:
                    self._client = addr
                    self._forward(self._back, data, self.upstream)
                elif self._client is not None:
                    self._forward(self._front, data, self._client)


class ReceiverEndpoint:
    """A mission-protocol-only vehicle on ``url`` (udpin/tcpin), sysid 1 compid 1."""

    def __init__(self, url: str = "udpin:127.0.0.1:0", options: ReceiverOptions = ReceiverOptions(),
                 home: tuple[float, float, float] = (47.397742, 8.545594, 488.0)):
        self.link = Link.open(url, source_system=1, source_component=1)
        self.receiver = MissionReceiver(options)
        self.receiver.set_home(*home)
        if options.home_at_seq0:
            self.receiver.mission = [self.receiver.home]
        self.autopilot = options.flavour.autopilot
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="receiver-endpoint", daemon=True)

    @property
    def url(self) -> str:
        """Where the companion connects (udpin -> udpout, tcpin -> tcp)."""
        return self.link.local_url()

    def start(self) -> ReceiverEndpoint:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.link.close()

    def __enter__(self) -> ReceiverEndpoint:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _run(self) -> None:
        next_heartbeat_s = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_heartbeat_s:
                self.link.send("HEARTBEAT", type=int(MavType.FIXED_WING), autopilot=int(self.autopilot),
                               base_mode=1, custom_mode=0, system_status=4, mavlink_version=3)
                next_heartbeat_s = now + 0.5
            message = self.link.recv(0.02)
            if message is not None:
                self.link.send_all(self.receiver.handle(message, time.monotonic()))
            self.link.send_all(self.receiver.tick(time.monotonic()))
