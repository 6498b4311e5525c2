"""free_ports: the ports of one call differ, and each can be bound at once."""

from __future__ import annotations

import socket

from tigris_companion.free_ports import free_udp_port, free_udp_ports


def test_ports_of_one_call_differ_and_are_free():
    ports = free_udp_ports(16)
    assert len(set(ports)) == 16 and all(0 < p < 65536 for p in ports)
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in ports]
    try:
        for s, p in zip(socks, ports):
            s.bind(("127.0.0.1", p))
    finally:
        for s in socks:
            s.close()
    assert 0 < free_udp_port() < 65536
