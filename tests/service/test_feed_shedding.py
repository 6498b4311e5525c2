"""With a feed key, a flood is shed before its HMACs cost the real camera's frames (service/feed_gate.py).

The logic is asserted by counting the HMACs computed (a wrapper around the tag check), never by
timing: the figures under a 50,000 datagram/s flood are the benchmark's (docs/observation-feed.md).
Over real UDP on loopback, with a hand-driven clock.
"""

from __future__ import annotations

import socket

import pytest

from tigris_companion.feed.wire import DropReason, sign_datagram
from tigris_companion.service import feed_gate, observations
from tigris_companion.service.feed_gate import BAD_TAGS_TO_BLOCK, BURST_CHECKS, FRESH_CHECKS_PER_S, Gate, TagGate
from tigris_companion.service.observations import FeedPolicy, ObservationFeed
from tests.service.test_feed_attacks import KEY, forged, socket_from
from tests.service.test_observations import T0, Clock, frame_bytes, poll_until
from tests.service.test_observations import history  # noqa: F401  (a fixture)


@pytest.fixture
def clock():
    return Clock()


@pytest.fixture
def hmacs(monkeypatch):
    """How many tags the feed checked (HMACs computed), counted at the check itself."""
    calls = {"n": 0}
    real = observations._untag

    def counting(keyed, datagram):
        calls["n"] += 1
        return real(keyed, datagram)

    monkeypatch.setattr(observations, "_untag", counting)
    return calls


def keyed_feed(clock, **kw) -> ObservationFeed:
    return ObservationFeed("127.0.0.1", 0, policy=FeedPolicy(key=KEY), clock=clock, pending_timeout_s=3.0, **kw)


def bad_tag(frame_id: int) -> bytes:
    return forged(frame_id, T0 + 1.0) + bytes(32)


def test_a_blocked_address_costs_no_hmac(clock, history, hmacs):  # noqa: F811
    with keyed_feed(clock) as feed, socket_from() as forger, socket_from() as camera:
        for k in range(BAD_TAGS_TO_BLOCK):
            forger.sendto(bad_tag(100 + k), feed.address)
        poll_until(feed, history, BAD_TAGS_TO_BLOCK)
        assert hmacs["n"] == BAD_TAGS_TO_BLOCK  # each checked until the block
        for k in range(500):
            forger.sendto(bad_tag(1000 + k), feed.address)
        forger.sendto(sign_datagram(KEY, frame_bytes(2, T0 + 2.0)), feed.address)  # even a valid one: blocked
        camera.sendto(sign_datagram(KEY, frame_bytes(3, T0 + 3.0)), feed.address)
        got = poll_until(feed, history, BAD_TAGS_TO_BLOCK + 502)
    assert [p.frame.frame_id for p in got] == [3]
    assert hmacs["n"] == BAD_TAGS_TO_BLOCK + 1  # the camera's, and nothing from the blocked address
    assert feed.counters.tags_checked == hmacs["n"]
    assert feed.counters.dropped[DropReason.UNAUTHENTICATED] == BAD_TAGS_TO_BLOCK + 501


def test_a_datagram_too_short_for_a_tag_costs_no_hmac(clock, history, hmacs):  # noqa: F811
    with keyed_feed(clock) as feed, socket_from() as s:
        for n in (0, 1, 31, 32):
            s.sendto(b"\x00" * n, feed.address)
        poll_until(feed, history, 4)
    assert hmacs["n"] == 0 and feed.counters.dropped[DropReason.UNAUTHENTICATED] == 4


def test_a_port_rotating_flood_is_shed_and_a_new_camera_is_still_heard(clock, history, hmacs):  # noqa: F811
    """300 forging ports, none sending enough bad tags to be blocked, 0.1 s apart: each port is
    struck after its first check and then draws on the struck pool only, the rest of the flood is
    shed (no HMAC), and a camera heard for the first time in the middle of it gets its check."""
    forgers = [socket_from() for _ in range(300)]
    try:
        with keyed_feed(clock) as feed, socket_from() as camera:
            for rnd in range(10):
                for k, s in enumerate(forgers):
                    s.sendto(bad_tag(10_000 * rnd + k), feed.address)
                poll_until(feed, history, 300 * (rnd + 1))
                clock.now_s += 0.1
            assert hmacs["n"] <= 10 * 2 * BURST_CHECKS  # the pools' bursts, never one per datagram
            for k, s in enumerate(forgers):
                s.sendto(bad_tag(200_000 + k), feed.address)
                if k == 150:
                    camera.sendto(sign_datagram(KEY, frame_bytes(1, T0 + 5.0)), feed.address)
            got = poll_until(feed, history, 3301)
        assert [p.frame.frame_id for p in got] == [1]
        shed = feed.counters.dropped[DropReason.SHED]
        assert shed > 2000 and shed + feed.counters.dropped[DropReason.UNAUTHENTICATED] == 3300
        assert feed.counters.tags_checked == hmacs["n"] == 3301 - shed
    finally:
        for s in forgers:
            s.close()


def test_a_camera_heard_once_is_checked_whatever_the_flood(clock, history, hmacs):  # noqa: F811
    forgers = [socket_from() for _ in range(200)]
    try:
        with keyed_feed(clock) as feed, socket_from() as camera:
            camera.sendto(sign_datagram(KEY, frame_bytes(1, T0 + 1.0)), feed.address)
            poll_until(feed, history, 1)
            for rnd in range(5):  # every pool spent: fresh ports and struck ones alike are shed
                for k, s in enumerate(forgers):
                    s.sendto(bad_tag(10_000 * rnd + k), feed.address)
                camera.sendto(sign_datagram(KEY, frame_bytes(2 + rnd, T0 + 2.0 + rnd)), feed.address)
            got = poll_until(feed, history, 1 + 5 * 201)
        assert [p.frame.frame_id for p in got] == [2, 3, 4, 5, 6]
        assert feed.counters.dropped[DropReason.SHED] > 0
        assert feed.counters.dropped[DropReason.UNAUTHENTICATED] + feed.counters.dropped[DropReason.SHED] == 1000
    finally:
        for s in forgers:
            s.close()


def test_shed_datagrams_are_never_applied_even_with_a_valid_tag(clock, history):  # noqa: F811
    """A datagram that was not checked is not heard: here a key holder's from fresh addresses
    once the fresh pool is spent (the tag is what authenticates, never the address)."""
    senders = [socket_from() for _ in range(BURST_CHECKS + 10)]
    try:
        with keyed_feed(clock, max_sources=256, max_ready_per_poll=256) as feed:
            for k, s in enumerate(senders):
                s.sendto(sign_datagram(KEY, frame_bytes(k, T0 + 1.0 + 0.01 * k)), feed.address)
            got = poll_until(feed, history, len(senders))
        assert len(got) == BURST_CHECKS and feed.counters.dropped[DropReason.SHED] == 10
        assert feed.counters.tags_checked == BURST_CHECKS
    finally:
        for s in senders:
            s.close()


def test_the_pools_refill_with_time():
    gate = TagGate(min_bytes=32)
    now = 100.0
    gate.refill(now)
    fresh = [("127.0.0.1", 20_000 + k) for k in range(3 * BURST_CHECKS)]
    verdicts = [gate.admit(a, 200, now) for a in fresh]
    assert verdicts.count(Gate.CHECK) == BURST_CHECKS and verdicts.count(Gate.SHED) == 2 * BURST_CHECKS
    now += 10 / FRESH_CHECKS_PER_S
    gate.refill(now)
    assert [gate.admit(a, 200, now) for a in fresh[:11]].count(Gate.CHECK) == 10
    gate.refill(now - 5.0)  # a clock that steps back adds nothing
    assert gate.admit(fresh[0], 200, now) is Gate.SHED


def test_struck_addresses_are_remembered_within_a_bound(monkeypatch):
    monkeypatch.setattr(feed_gate, "MAX_STRUCK", 8)
    gate = TagGate(min_bytes=32)
    for k in range(20):
        gate.failed(("127.0.0.1", 30_000 + k), 0.0)
    assert len(gate._strikes) == 8 and ("127.0.0.1", 30_019) in gate._strikes


def test_trusted_addresses_are_bounded_and_a_blocked_one_is_no_longer_trusted(monkeypatch):
    monkeypatch.setattr(feed_gate, "MAX_TRUSTED", 4)
    gate = TagGate(min_bytes=32)
    for k in range(6):
        gate.passed(("127.0.0.1", 40_000 + k))
    assert list(gate._trusted) == [("127.0.0.1", 40_000 + k) for k in range(2, 6)]
    camera = ("127.0.0.1", 40_005)
    for _ in range(BAD_TAGS_TO_BLOCK):
        gate.failed(camera, 0.0)
    assert camera not in gate._trusted and gate.admit(camera, 200, 1.0) is Gate.REFUSE


def test_without_a_key_nothing_is_gated(clock, history):  # noqa: F811
    with ObservationFeed("127.0.0.1", 0, clock=clock, max_sources=256, max_ready_per_poll=256) as feed:
        senders = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(BURST_CHECKS + 5)]
        try:
            for k, s in enumerate(senders):
                s.sendto(frame_bytes(k, T0 + 1.0 + 0.01 * k), feed.address)
            got = poll_until(feed, history, len(senders))
        finally:
            for s in senders:
                s.close()
    assert len(got) == len(senders) and feed.counters.tags_checked == 0
