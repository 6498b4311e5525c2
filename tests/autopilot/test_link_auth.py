"""Only the configured autopilot is heard (issue 15, items 3 and 9), over real UDP on loopback.

Forged traffic is a HEARTBEAT as 1/1 in MANUAL (custom_mode 0) and a GLOBAL_POSITION_INT with a
jumped ``time_boot_ms`` 50 km away, sent from another local port: neither may reach the session.

MAVLink 2 signing follows the spec and ArduPilot (ArduPilot/ardupilot,
libraries/GCS_MAVLink/GCS_Signing.cpp): ``load_signing_key`` signs outgoing messages on every
channel with ``link_id`` = the channel and a timestamp in 10 us since 2015-01-01 (raised from GPS
time by ``update_signing_timestamp``); ``accept_unsigned_callback`` accepts unsigned messages
only on channel 0 (USB) and for RADIO_STATUS/RADIO, so a companion on a telemetry port must sign.
"""

from __future__ import annotations

import socket

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tigris_companion.access import AddressRule
from tigris_companion.autopilot.framing import _MAX_BAD_CANDIDATES
from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.autopilot.transports import _MAX_DATAGRAMS_PER_PUMP

KEY = bytes(range(1, 33))
AUTO, MANUAL = 10, 0
HOME_LAT_E7, HOME_LON_E7 = 397_000_000, -746_000_000


def encoder(sysid: int = 1, compid: int = 1, key: bytes | None = None, timestamp: int = 0):
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.timestamp = key, True, timestamp
    return mav


def heartbeat(mav, custom_mode: int = AUTO) -> bytes:
    return mavlink.MAVLink_heartbeat_message(1, 3, 0x81, custom_mode, 4, 3).pack(mav)


def position(mav, time_boot_ms: int, lat_e7: int = HOME_LAT_E7) -> bytes:
    return mavlink.MAVLink_global_position_int_message(time_boot_ms, lat_e7, HOME_LON_E7, 120_000, 100_000,
                                                       0, 0, 0, 0).pack(mav)


def forged_traffic() -> list[bytes]:
    mav = encoder()
    return [heartbeat(mav, MANUAL), position(mav, 4_000_000_000 // 1000, lat_e7=HOME_LAT_E7 + 4_500_000)]


@pytest.fixture
def attacker():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    yield s
    s.close()


def pump_until(session: VehicleSession, predicate, timeout_s: float = 3.0) -> list:
    """Pump until a handed-up message satisfies ``predicate``; returns every message handed up."""
    heard = []
    deadline = session.clock() + timeout_s
    while session.clock() < deadline:
        got = session.pump(0.02)
        heard += got
        if any(predicate(m) for m in got):
            return heard
    raise AssertionError(f"not heard within {timeout_s} s: {[m.name for m in heard]}")


def is_marker(m) -> bool:
    """The real autopilot's position report sent after the forged traffic."""
    return m.name == "GLOBAL_POSITION_INT" and m["time_boot_ms"] == 5000


def assert_nothing_forged(session: VehicleSession, heard: list) -> None:
    assert all(m["custom_mode"] == AUTO for m in heard if m.name == "HEARTBEAT")
    assert all(m["lat"] == HOME_LAT_E7 for m in heard if m.name == "GLOBAL_POSITION_INT")
    assert session.state.custom_mode == AUTO and session.state.lat_deg == pytest.approx(39.7)


def test_udpout_hears_only_its_peer(attacker):
    """The SITL's setup: the companion sends to the autopilot's udpin port."""
    with Link.open("udpin:127.0.0.1:0", source_system=1, source_component=1) as vehicle, \
            Link.open(vehicle.local_url(), source_system=1, source_component=191, accept=(1, 1)) as link:
        session = VehicleSession(link)
        session.pump()  # our HEARTBEAT tells the vehicle where we are
        assert vehicle.recv(2.0).name == "HEARTBEAT"
        vehicle.send("HEARTBEAT", type=1, autopilot=3, base_mode=0x81, custom_mode=AUTO, system_status=4)
        pump_until(session, lambda m: m.name == "HEARTBEAT")
        for data in forged_traffic():
            attacker.sendto(data, link.local_address)
        vehicle.send("GLOBAL_POSITION_INT", time_boot_ms=5000, lat=HOME_LAT_E7, lon=HOME_LON_E7, alt=120_000)
        heard = pump_until(session, is_marker)
        assert_nothing_forged(session, heard)


def autopilot_socket(host: str = "127.0.0.1") -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((host, 0))
    return s


def test_udpin_locks_to_the_first_peer_that_sends_the_autopilots_heartbeat(attacker):
    """mavlink-router's setup: the router sends to the companion's udpin port."""
    mav = encoder()
    with Link.open("udpin:127.0.0.1:0", source_system=1, source_component=191, accept=(1, 1)) as link, \
            autopilot_socket() as autopilot:
        session = VehicleSession(link)
        attacker.sendto(position(mav, 1000, lat_e7=0), link.local_address)  # before any HEARTBEAT: not heard
        autopilot.sendto(heartbeat(mav), link.local_address)
        pump_until(session, lambda m: m.name == "HEARTBEAT")
        for data in forged_traffic():
            attacker.sendto(data, link.local_address)
        autopilot.sendto(position(mav, 5000), link.local_address)
        heard = pump_until(session, is_marker)
        assert_nothing_forged(session, heard)
        assert link.counters.foreign == 2 and link.counters.locks == 1 and link.counters.filtered == 1
        session.pump()  # our HEARTBEAT goes to the locked peer only
        autopilot.settimeout(2.0)
        assert mavlink.MAVLink(None).parse_char(autopilot.recv(4096)).get_type() == "HEARTBEAT"
        attacker.setblocking(False)
        with pytest.raises(BlockingIOError):
            attacker.recv(4096)


def test_allow_from_keeps_a_forged_heartbeat_from_winning_the_lock(attacker):
    mav = encoder()
    with autopilot_socket() as autopilot:
        rule = AddressRule("127.0.0.1", autopilot.getsockname()[1])
        with Link.open("udpin:127.0.0.1:0", source_system=1, source_component=191, accept=(1, 1),
                       allow_from=(rule,)) as link:
            session = VehicleSession(link)
            for data in forged_traffic():  # the attacker speaks first
                attacker.sendto(data, link.local_address)
            autopilot.sendto(heartbeat(mav), link.local_address)
            autopilot.sendto(position(mav, 5000), link.local_address)
            heard = pump_until(session, is_marker)
            assert_nothing_forged(session, heard)
            assert link.counters.foreign == 2


class FakeClock:
    def __init__(self):
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


def test_the_lock_is_released_after_30_s_of_silence_from_the_locked_peer():
    """A restarted router may send from a new port; a live autopilot keeps its lock."""
    mav = encoder()
    clock = FakeClock()
    with Link.open("udpin:127.0.0.1:0", source_system=1, source_component=191, accept=(1, 1), clock=clock) as link, \
            autopilot_socket() as old, autopilot_socket() as new:

        def heard_from(sock) -> bool:
            sock.sendto(heartbeat(mav), link.local_address)
            for _ in range(200):  # real socket: poll on the condition
                before = link.counters.foreign
                if link.poll():
                    return True
                if link.counters.foreign > before:
                    return False
            raise AssertionError("datagram never arrived")

        assert heard_from(old)
        clock.now_s += 20.0
        assert not heard_from(new) and heard_from(old)
        clock.now_s += 31.0
        assert heard_from(new) and not heard_from(old)
        assert link.counters.locks == 2


def test_signed_links_talk_and_refuse_unsigned_forged_and_replayed_frames(attacker):
    with Link.open("udpin:127.0.0.1:0", source_system=1, source_component=1, signing_key=KEY) as vehicle, \
            Link.open(vehicle.local_url(), source_system=1, source_component=191, accept=(1, 1),
                      signing_key=KEY) as link:
        link.send("HEARTBEAT", type=18, autopilot=8)
        assert vehicle.recv(2.0).name == "HEARTBEAT"
        vehicle.send("HEARTBEAT", type=1, autopilot=3, base_mode=0x81, custom_mode=AUTO, system_status=4)
        m = link.recv(2.0)
        assert m.name == "HEARTBEAT" and m["custom_mode"] == AUTO
        # the vehicle end is udpin (it hears anyone): what reaches its signature check
        now = link._signing._now()
        captured = heartbeat(encoder(1, 191, KEY, timestamp=now + 10))
        poison = bytearray(heartbeat(encoder(1, 191, bytes(32), timestamp=2**47)))  # a far-future stamp, wrong key
        for data in (heartbeat(encoder(1, 191)), heartbeat(encoder(1, 191, bytes(32), now)), bytes(poison),
                     captured, captured):
            attacker.sendto(data, vehicle.local_address)
        link.send("HEARTBEAT", type=18, autopilot=8, custom_mode=77)
        got = []
        while not any(g["custom_mode"] == 77 for g in got):
            got.append(vehicle.recv(2.0))
        assert [g["custom_mode"] for g in got] == [AUTO, 77]  # the captured frame once, then ours
        c = vehicle.counters
        assert (c.unsigned, c.bad_signature) == (1, 3)  # wrong key twice, the replay once


def test_a_signing_link_ignores_an_unsigned_autopilot():
    with Link.open("udpin:127.0.0.1:0", source_system=1, source_component=1) as vehicle, \
            Link.open(vehicle.local_url(), source_system=1, source_component=191, accept=(1, 1),
                      signing_key=KEY) as link:
        link.send("HEARTBEAT", type=18, autopilot=8)
        raw = vehicle.recv(2.0)
        assert raw is not None  # an unsigned vehicle still decodes our signed frames (it ignores signatures)
        vehicle.send("HEARTBEAT", type=1, autopilot=3, custom_mode=AUTO)
        vehicle.send("HEARTBEAT", type=1, autopilot=3, custom_mode=AUTO)
        while link.counters.unsigned < 2:
            assert link.recv(0.05) is None
        assert link.counters.rx_messages == 0


def test_garbage_costs_a_bounded_slice_per_pump(attacker):
    """Each datagram holds 20 plausible headers that fail their checksum: searching stops after
    _MAX_BAD_CANDIDATES of them, and one pump reads at most _MAX_DATAGRAMS_PER_PUMP datagrams."""
    mav = encoder()
    garbage = (b"\xfd\x09\x00" + b"\x00" * 18) * 20
    n = 1000
    with Link.open("udpin:127.0.0.1:0", source_system=1, source_component=191, accept=(1, 1)) as link:
        attacker.sendto(heartbeat(mav), link.local_address)  # the garbage comes from the locked peer itself
        while not link.poll():
            pass
        for _ in range(n):
            attacker.sendto(garbage, link.local_address)
        assert link.poll() == []
        assert 0 < link.counters.datagrams - 1 <= _MAX_DATAGRAMS_PER_PUMP
        attacker.sendto(position(mav, 5000), link.local_address)  # behind what the kernel kept of the garbage
        heard = []
        while not any(is_marker(m) for m in heard):
            heard += link.poll()
        c = link.counters
        assert c.bad_crc == _MAX_BAD_CANDIDATES * (c.datagrams - 2)  # all but the HEARTBEAT and the marker


def test_a_watched_socket_is_served_while_the_link_waits():
    """The supervisor drains its observation feed this way: the feed's datagram wakes the wait,
    and here the callback's answer is what ends it."""
    with Link.open("udpin:127.0.0.1:0", source_system=1, source_component=1) as link, \
            Link.open(link.local_url(), source_system=1, source_component=191) as peer, \
            autopilot_socket() as feed, autopilot_socket() as camera:
        feed.setblocking(False)
        calls = []
        link.watch(feed.fileno(), lambda: (calls.append(feed.recv(64)), peer.send("HEARTBEAT", type=18)))
        camera.sendto(b"frame", feed.getsockname())
        m = link.recv(5.0)
    assert calls == [b"frame"] and m is not None and m.name == "HEARTBEAT"
