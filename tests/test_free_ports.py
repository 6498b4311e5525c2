"""free_ports: the ports of one call differ, each can be bound at once, and they come from below the ephemeral range."""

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


def test_ports_are_drawn_below_the_range_the_os_hands_out(monkeypatch, tmp_path):
    """Client sockets and DNS lookups take ports of the ephemeral range; these are below it."""
    from tigris_companion import free_ports

    ephemeral = free_ports.ephemeral_range()
    if ephemeral is not None and free_ports.candidate_range() is not None:
        assert all(ephemeral[0] // 2 <= p < ephemeral[0] for p in free_udp_ports(8))
    narrow = tmp_path / "ip_local_port_range"
    narrow.write_text("2048\t60999\n")  # little room below: the OS picks
    monkeypatch.setattr(free_ports, "PORT_RANGE_FILE", narrow)
    assert free_ports.candidate_range() is None
    assert all(p >= 2048 for p in free_udp_ports(4))
    monkeypatch.setattr(free_ports, "PORT_RANGE_FILE", tmp_path / "missing")
    assert free_ports.ephemeral_range() is None and len(set(free_udp_ports(4))) == 4
