"""UDP ports that are free now, for a child process (the SITL, a service) to bind.

Where this process listens itself, bind port 0 and read the port from the socket instead: no race.
A child needs the port before it starts, so the port is found here, released, and bound again by
the child. The ports of one call are bound together, so they differ.

The race that remains: another process may bind one of them between the release and the child's
bind (the child then fails to bind with a clear error). Ports the OS hands out for port 0 (its
ephemeral range, /proc/sys/net/ipv4/ip_local_port_range) are taken by every client socket and
DNS lookup on the machine, and a child's start-up lasts seconds on a busy one, so the ports are
drawn at random from below that range instead, where only a process binding that very port
explicitly can take one. Where that range cannot be read, or leaves too little room below it,
the OS picks (port 0).
"""

from __future__ import annotations

import random
import socket
from contextlib import ExitStack
from pathlib import Path

PORT_RANGE_FILE = Path("/proc/sys/net/ipv4/ip_local_port_range")
LOWEST = 1024  # below: privileged ports
MIN_ROOM = 4096  # fewer ports than this below the ephemeral range: let the OS pick
_draw = random.SystemRandom()  # every process its own draws (never the seeded global generator)


def ephemeral_range() -> tuple[int, int] | None:
    """The OS's range for port 0 (first, last), or None where it cannot be read."""
    try:
        low, high = (int(v) for v in PORT_RANGE_FILE.read_text().split())
    except (OSError, ValueError):
        return None
    return low, high


def candidate_range() -> range | None:
    """Where the ports are drawn from: the upper half of the ports below the ephemeral range."""
    ephemeral = ephemeral_range()
    if ephemeral is None or ephemeral[0] - LOWEST < 2 * MIN_ROOM:
        return None
    low = ephemeral[0]
    return range(max(LOWEST, low // 2), low)


def _bind(sock: socket.socket, host: str, candidates: range | None) -> None:
    if candidates is not None:
        for port in _draw.sample(candidates, 64):
            try:
                sock.bind((host, port))
                return
            except OSError:  # in use: draw another
                continue
    sock.bind((host, 0))


def free_udp_ports(count: int, host: str = "127.0.0.1") -> list[int]:
    """`count` distinct UDP ports on `host` that no socket is bound to now."""
    candidates = candidate_range()
    with ExitStack() as stack:
        socks = [stack.enter_context(socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) for _ in range(count)]
        for s in socks:
            _bind(s, host, candidates)
        return [s.getsockname()[1] for s in socks]


def free_udp_port(host: str = "127.0.0.1") -> int:
    return free_udp_ports(1, host)[0]
