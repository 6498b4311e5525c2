"""UDP ports that are free now, for a child process (the SITL, a service) to bind.

Where this process listens itself, bind port 0 and read the port from the socket instead: no race.
A child needs the port before it starts, so the port is found here, released, and bound again by
the child. The ports of one call are bound together (port 0: the OS picks), so they differ. The
race that remains: another process may bind one of them between the release and the child's bind;
the OS hands out such ports at random from its ephemeral range, so that takes a process binding
that very port within the child's start-up, and the child then fails to bind with a clear error.
"""

from __future__ import annotations

import socket
from contextlib import ExitStack


def free_udp_ports(count: int, host: str = "127.0.0.1") -> list[int]:
    """`count` distinct UDP ports on `host` that no socket is bound to now."""
    with ExitStack() as stack:
        socks = [stack.enter_context(socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) for _ in range(count)]
        for s in socks:
            s.bind((host, 0))
        return [s.getsockname()[1] for s in socks]


def free_udp_port(host: str = "127.0.0.1") -> int:
    return free_udp_ports(1, host)[0]
