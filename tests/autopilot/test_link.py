"""The link over real sockets and a pty: URLs, both roles, counters, filtering, reconnects."""

from __future__ import annotations

import math
import os
import socket
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tigris_companion.autopilot.errors import LinkError
from tigris_companion.autopilot.link import Link, parse_url


def _frame(message, sysid=1, compid=1) -> bytes:
    return message.pack(mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid))


def _heartbeat(autopilot=3):
    return mavlink.MAVLink_heartbeat_message(1, autopilot, 0, 10, 4, 3)


def _recv_until(link: Link, n: int, timeout_s: float = 3.0) -> list:
    out = []
    deadline = link.clock() + timeout_s
    while len(out) < n and link.clock() < deadline:
        m = link.recv(0.05)
        if m is not None:
            out.append(m)
    return out


def test_parse_url_forms_and_errors():
    assert parse_url("udpin:0.0.0.0:14550").port == 14550
    assert parse_url("serial:/dev/ttyAMA0:921600").device == "/dev/ttyAMA0"
    assert parse_url("tcpin:127.0.0.1:5760").scheme == "tcpin"
    for bad in ("udp:1.2.3.4:5", "tcp:host", "serial:/dev/x", "tcp:h:99999", "nonsense"):
        with pytest.raises(LinkError):
            parse_url(bad)


def test_counts_garbage_bad_crc_unknown_nan_and_filters_foreign_systems():
    with Link.open("udpin:127.0.0.1:0", source_system=1, source_component=191, accept=(1, 1)) as link:
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        addr = link.local_address
        good = _frame(_heartbeat())
        bad_crc = bytearray(good)
        bad_crc[-1] ^= 0xFF
        # an unknown message id (0xABCDE) with a syntactically valid MAVLink 2 header
        unknown = bytes([0xFD, 2, 0, 0, 7, 1, 1]) + struct.pack("<I", 0xABCDE)[:3] + b"\x01\x02" + b"\x00\x00"
        nan_attitude = _frame(mavlink.MAVLink_attitude_message(0, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0))
        foreign = _frame(_heartbeat(), sysid=42)
        raw.sendto(b"\x00junk\xfd\x30\x00" + good, addr)  # garbage with a bogus header glued in front
        raw.sendto(bytes(bad_crc), addr)
        raw.sendto(unknown, addr)
        raw.sendto(nan_attitude + foreign + good, addr)
        got = _recv_until(link, 3)
        raw.close()
        assert [m.name for m in got] == ["HEARTBEAT", "ATTITUDE", "HEARTBEAT"]
        assert math.isnan(got[1]["roll"])  # handed up; the vehicle state ignores it
        c = link.counters
        assert c.garbage_bytes >= 5 and c.bad_crc >= 1 and c.unknown == 1
        assert c.nan_fields == 1 and c.filtered == 1 and c.rx_messages == 3


def test_vehicle_role_answers_every_peer():
    with Link.open("udpin:127.0.0.1:0", source_system=1, source_component=1) as vehicle:
        gcs_a = Link.open(vehicle.local_url(), source_system=255, source_component=190)
        gcs_b = Link.open(vehicle.local_url(), source_system=1, source_component=191)
        try:
            gcs_a.send("HEARTBEAT", type=6, autopilot=8)
            gcs_b.send("HEARTBEAT", type=18, autopilot=8)
            heard = _recv_until(vehicle, 2)
            assert {(m.src_system, m.src_component) for m in heard} == {(255, 190), (1, 191)}
            vehicle.send("MISSION_COUNT", target_system=255, target_component=190, count=3)
            for gcs in (gcs_a, gcs_b):
                (m,) = _recv_until(gcs, 1)
                assert m.name == "MISSION_COUNT" and m["count"] == 3 and (m.src_system, m.src_component) == (1, 1)
        finally:
            gcs_a.close()
            gcs_b.close()


def test_tcp_client_keeps_trying_a_host_name_that_does_not_resolve():
    """A name that stops resolving in flight (DNS gone, /etc/hosts edited) is a failed connection
    attempt, tried again later; it never raises out of the link (``.invalid`` never resolves, RFC 2606)."""
    client = Link.open("tcp:tigris-companion-test.invalid:5760", source_system=1, source_component=191)
    try:
        assert client.send("HEARTBEAT", type=18, autopilot=8) is False
        assert client.recv(0.05) is None and client.recv(0.05) is None
    finally:
        client.close()


def test_tcp_client_reconnects_after_the_server_restarts():
    server = Link.open("tcpin:127.0.0.1:0", source_system=1, source_component=1)
    port = server.local_address[1]
    client = Link.open(f"tcp:127.0.0.1:{port}", source_system=1, source_component=191, accept=(1, 1))
    try:
        deadline = client.clock() + 3.0
        while not client.send("HEARTBEAT", type=18, autopilot=8) and client.clock() < deadline:
            client.recv(0.05)
        assert _recv_until(server, 1)
        server.close()
        server = Link.open(f"tcpin:127.0.0.1:{port}", source_system=1, source_component=1)
        deadline = client.clock() + 5.0
        while client.counters.reconnects == 0 and client.clock() < deadline:
            client.recv(0.05)
            server.recv(0.0)  # accept
        assert client.counters.reconnects == 1
        server.recv(0.05)
        server.send("HEARTBEAT", type=1, autopilot=3)
        (m,) = _recv_until(client, 1)
        assert m.name == "HEARTBEAT" and m["autopilot"] == 3
    finally:
        client.close()
        server.close()


def test_serial_over_a_pty():
    master, slave = os.openpty()
    try:
        with Link.open(f"serial:{os.ttyname(slave)}:57600", source_system=1, source_component=191) as link:
            os.write(master, b"\xaa\xbb" + _frame(_heartbeat(autopilot=12)))
            (m,) = _recv_until(link, 1)
            assert m.name == "HEARTBEAT" and m["autopilot"] == 12
            assert link.counters.garbage_bytes == 2
            link.send("HEARTBEAT", type=18, autopilot=8)
            data = os.read(master, 1024)
            decoded = mavlink.MAVLink(None).parse_buffer(data)
            assert decoded[0].get_srcComponent() == 191 and decoded[0].type == 18
    finally:
        os.close(master)
        os.close(slave)


def test_serial_device_vanishing_is_not_fatal():
    master, slave = os.openpty()
    try:
        with Link.open(f"serial:{os.ttyname(slave)}:115200", source_system=1, source_component=191) as link:
            os.write(master, _frame(_heartbeat()))
            assert _recv_until(link, 1)
            os.close(master)  # the far end is gone: reads now fail with EIO
            master = None
            assert link.recv(0.2) is None
            assert not link.send("HEARTBEAT", type=18, autopilot=8)
    finally:
        if master is not None:
            os.close(master)
        os.close(slave)


def test_open_errors_are_link_errors():
    with pytest.raises(LinkError, match="cannot open"):
        Link.open("serial:/dev/does-not-exist:57600", source_system=1, source_component=191)
    with pytest.raises(LinkError, match="unsupported baud"):
        Link.open("serial:/dev/null:12345", source_system=1, source_component=191)
    with pytest.raises(ValueError, match="unknown MAVLink message"):
        with Link.open("udpout:127.0.0.1:9", source_system=1, source_component=191) as link:
            link.send("NOT_A_MESSAGE")


def test_a_udpin_port_is_never_shared():
    """A second udpin on a taken port is an error, and port 0 never hands out a taken one (with
    SO_REUSEADDR both happened: two SITLs of parallel tests shared a port and crossed replies)."""
    held = [Link.open("udpin:127.0.0.1:0", source_system=1, source_component=1) for _ in range(200)]
    try:
        ports = [link.local_address[1] for link in held]
        assert len(set(ports)) == len(ports)
        with pytest.raises(LinkError, match="in use"):
            Link.open(f"udpin:127.0.0.1:{ports[0]}", source_system=1, source_component=1).close()
    finally:
        for link in held:
            link.close()


def test_stream_bogus_header_does_not_hold_back_real_frames():
    """On a stream, garbage ending in a start marker with a large length byte would make the
    framer wait for 267 bytes; after a short stall the real frames behind it come through."""
    master, slave = os.openpty()
    try:
        with Link.open(f"serial:{os.ttyname(slave)}:115200", source_system=1, source_component=191) as link:
            os.write(master, b"\x13\x37\xfd\xff\x00" + _frame(_heartbeat(autopilot=12)))
            (m,) = _recv_until(link, 1, timeout_s=3.0)
            assert m.name == "HEARTBEAT" and m["autopilot"] == 12
    finally:
        os.close(master)
        os.close(slave)


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_framer_recovers_every_frame_from_a_chunked_stream_with_garbage(data):
    """Property: frames interleaved with random garbage and cut into random chunks all come
    out, in order (a stream, fed as it would arrive)."""
    from tigris_companion.autopilot.framing import _Framer, new_decoder
    from tigris_companion.autopilot.link_counters import LinkCounters

    frames = [_frame(mavlink.MAVLink_heartbeat_message(1, 3, 0, k, 4, 3)) for k in range(8)]
    stream = bytearray()
    for f in frames:
        stream += data.draw(st.binary(max_size=30))
        stream += f
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=10)))
    framer, counters = _Framer(), LinkCounters()
    decoder = new_decoder()
    got = []
    for a, b in zip([0, *cuts], [*cuts, len(stream)]):
        got += framer.feed(bytes(stream[a:b]), decoder, counters, now_s=0.0)
    got += framer.feed(b"", decoder, counters, now_s=1.0, datagram=True)  # the stall flush
    modes = [m.custom_mode for m in got if m.get_type() == "HEARTBEAT"]
    # every real frame is recovered, in order (a random garbage frame passing CRC is ~impossible)
    assert modes == list(range(8))


def test_a_bogus_header_of_an_unknown_id_does_not_swallow_the_next_frame():
    """Found by the property test above: garbage b'\\xfd\\x00\\x00' right before a frame decodes
    (robust parsing) as a 12-byte message of an unknown id, whose CRC cannot be checked."""
    from tigris_companion.autopilot.framing import _Framer, new_decoder
    from tigris_companion.autopilot.link_counters import LinkCounters

    frame = _frame(mavlink.MAVLink_heartbeat_message(1, 3, 0, 7, 4, 3))
    framer, counters = _Framer(), LinkCounters()
    decoder = new_decoder()
    got = framer.feed(b"\xfd\x00\x00" + frame, decoder, counters, now_s=0.0)
    assert [m.custom_mode for m in got] == [7]
