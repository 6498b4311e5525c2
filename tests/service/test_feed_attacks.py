"""Hostile and unlucky input on the observation feed (issue 15): parse_frame never raises, and
only the configured cameras, addresses and key holders are heard, over real UDP on loopback."""

from __future__ import annotations

import json
import socket

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tigris_companion.access import AddressRule
from tigris_companion.feed.wire import MAX_DETECTIONS, DropReason, Frame, Rejected, parse_frame, sign_datagram
from tigris_companion.service.observations import BAD_TAGS_TO_BLOCK, BLOCK_S, FeedPolicy, ObservationFeed
from tests.service.test_observations import T0, Clock, doc_example, frame_bytes, message, poll_until, raw, telemetry
from tests.service.test_observations import history  # noqa: F401  (a fixture)

KEY = bytes(range(32))


@pytest.mark.parametrize("data, reason", [
    # a 400-digit integer would make float() raise OverflowError (issue 15, item 1)
    (raw(message()).replace(b"1765609200.25", b"1" * 400), DropReason.OUT_OF_RANGE),
    # a version of 4301 digits would make int() raise ValueError
    (raw(doc_example()).replace(b'"version": 1', b'"version": ' + b"9" * 4301), DropReason.OUT_OF_RANGE),
    (raw(message(frame_id=2**64)), DropReason.OUT_OF_RANGE),
    (raw(message()).replace(b"1765609200.25", b"-" + b"1" * 30), DropReason.OUT_OF_RANGE),
    (raw(message()).replace(b"1765609200.25", b"1" * 400 + b".5"), DropReason.NOT_FINITE),  # a float literal: inf
    (raw(message()).replace(b"1765609200.25", b"NaN"), DropReason.NOT_FINITE),
    (raw(message()).replace(b"1765609200.25", b"Infinity"), DropReason.NOT_FINITE),
    (raw(message(capture_time_unix_s=None)), DropReason.SCHEMA),
    (raw(message(capture_time_unix_s=[1.0])), DropReason.SCHEMA),
    (raw(message(capture_time_unix_s={"a": 1})), DropReason.SCHEMA),
    (raw(message(detections=[{"u": 0, "v": 0, "score": 0.5, "label": "p"}] * (MAX_DETECTIONS + 1))),
     DropReason.OUT_OF_RANGE),
    (b'{"version": 1, "frame": ' + b'{"a": ' * 5000 + b"1" + b"}" * 5001, DropReason.MALFORMED_JSON),  # deep
    (b'{"version": [' + b"[" * 30_000 + b"]" * 30_000 + b"]}", DropReason.MALFORMED_JSON),
    (b"\xed\xa0\x80", DropReason.MALFORMED_JSON),  # a UTF-8-encoded surrogate is not UTF-8
    (raw(message()) + b"\x00", DropReason.MALFORMED_JSON),
    (raw({**doc_example(), "version": [1] * 1000}), DropReason.SCHEMA),
])
def test_overflowing_and_absurd_values_are_clear_rejections(data, reason):
    r = parse_frame(data)
    assert isinstance(r, Rejected) and r.reason == reason
    assert 0 < len(r.detail) <= 200


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=20),
    lambda children: st.lists(children, max_size=5) | st.dictionaries(st.text(max_size=10), children, max_size=5),
    max_leaves=30)


def _dumps(value) -> bytes:
    return json.dumps(value, allow_nan=True).encode()


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=2000))
def test_parse_frame_never_raises_on_arbitrary_bytes(data):
    assert isinstance(parse_frame(data), (Frame, Rejected))


@settings(max_examples=400, deadline=None)
@given(json_values)
def test_parse_frame_never_raises_on_arbitrary_json(value):
    assert isinstance(parse_frame(_dumps(value)), (Frame, Rejected))


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(["version", "frame", "capture_time_unix_s", "frame_id", "camera_id", "detections",
                        "u", "v", "score", "label"]), json_values)
def test_a_valid_frame_with_any_one_value_replaced_never_raises(key, value):
    """Structure-aware fuzzing: each field of the documented example in turn takes any JSON value
    (integers of any size, NaN, nested containers); the result is a Frame only if the value is valid."""
    m = doc_example()
    if key in ("version", "frame"):
        m[key] = value
    elif key in ("u", "v", "score", "label"):
        m["frame"]["detections"][0][key] = value
    else:
        m["frame"][key] = value
    r = parse_frame(_dumps(m))
    assert isinstance(r, (Frame, Rejected))
    if isinstance(r, Frame) and key in ("u", "v", "score"):
        assert -1.0 <= getattr(r.detections[0], key) <= 1.0


# --- the feed's access policy over real UDP --------------------------------------------------


@pytest.fixture
def clock():
    return Clock()


def open_feed(clock, **policy) -> ObservationFeed:
    return ObservationFeed("127.0.0.1", 0, policy=FeedPolicy(**policy), clock=clock, pending_timeout_s=3.0)


def socket_from(host: str = "127.0.0.1") -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((host, 0))
    return s


def forged(frame_id: int, t_s: float) -> bytes:
    """A forged frame with a confident detection (the 30 frames of score 0.99 in issue 15)."""
    return frame_bytes(frame_id, t_s, [{"u": 0.0, "v": 0.0, "score": 0.99, "label": "person"}])


def test_with_a_feed_key_only_tagged_frames_are_heard(clock, history):  # noqa: F811
    with open_feed(clock, key=KEY) as feed, socket_from() as camera:
        for k in range(30):
            camera.sendto(forged(100 + k, T0 + 1.0 + k * 0.1), feed.address)  # no tag
        camera.sendto(sign_datagram(bytes(32), frame_bytes(200, T0 + 4.0)), feed.address)  # the wrong key
        tampered = bytearray(sign_datagram(KEY, frame_bytes(201, T0 + 4.1)))
        tampered[20] ^= 0x01
        camera.sendto(bytes(tampered), feed.address)
        camera.sendto(b"\x00" * 10, feed.address)  # shorter than a tag
        camera.sendto(sign_datagram(KEY, frame_bytes(1, T0 + 5.0)), feed.address)
        got = poll_until(feed, history, 34)
    assert [p.frame.frame_id for p in got] == [1]
    assert feed.counters.dropped[DropReason.UNAUTHENTICATED] == 33


def test_an_address_sending_only_bad_tags_is_ignored_for_a_while(clock, history):  # noqa: F811
    """After BAD_TAGS_TO_BLOCK bad tags in a row an address costs a dict lookup, not an HMAC, for
    BLOCK_S; the camera on its own address is not affected, and the block ends."""
    with open_feed(clock, key=KEY) as feed, socket_from() as forger, socket_from() as camera:
        for k in range(BAD_TAGS_TO_BLOCK):
            forger.sendto(forged(100 + k, T0 + 1.0), feed.address)
        forger.sendto(sign_datagram(KEY, frame_bytes(2, T0 + 2.0)), feed.address)  # valid, but blocked
        camera.sendto(sign_datagram(KEY, frame_bytes(3, T0 + 3.0)), feed.address)
        assert [p.frame.frame_id for p in poll_until(feed, history, BAD_TAGS_TO_BLOCK + 2)] == [3]
        clock.now_s += BLOCK_S + 0.1
        forger.sendto(sign_datagram(KEY, frame_bytes(4, T0 + 4.0)), feed.address)
        assert [p.frame.frame_id for p in poll_until(feed, history, BAD_TAGS_TO_BLOCK + 3)] == [4]
    assert feed.counters.dropped[DropReason.UNAUTHENTICATED] == BAD_TAGS_TO_BLOCK + 1


def test_a_replayed_tagged_frame_is_a_duplicate_and_an_old_one_a_replay(clock, history):  # noqa: F811
    with open_feed(clock, key=KEY, replay_window_s=2.0) as feed, socket_from() as camera:
        old = sign_datagram(KEY, frame_bytes(1, T0 + 1.0))
        camera.sendto(old, feed.address)
        camera.sendto(sign_datagram(KEY, frame_bytes(2, T0 + 6.0)), feed.address)
        assert [p.frame.frame_id for p in poll_until(feed, history, 2)] == [1, 2]
        camera.sendto(old, feed.address)  # 5 s older than the newest frame: outside the 2 s window
        camera.sendto(sign_datagram(KEY, frame_bytes(1, T0 + 1.5)), feed.address)
        camera.sendto(sign_datagram(KEY, frame_bytes(2, T0 + 6.0)), feed.address)  # inside it: the dedup knows it
        assert poll_until(feed, history, 5) == []
    d = feed.counters.dropped
    assert (d[DropReason.REPLAY], d[DropReason.DUPLICATE]) == (2, 1)


def test_only_allowed_addresses_and_cameras_are_heard(clock, history):  # noqa: F811
    with open_feed(clock, allow_from=(AddressRule("127.0.0.1"),), camera_ids=frozenset({"forward"})) as feed, \
            socket_from("127.0.0.2") as stranger, socket_from() as camera:
        for k in range(5):
            stranger.sendto(forged(100 + k, T0 + 2.0 + k * 0.1), feed.address)
        camera.sendto(raw(message(camera_id="rear", frame_id=7, capture_time_unix_s=T0 + 3.0)), feed.address)
        camera.sendto(frame_bytes(1, T0 + 4.0), feed.address)
        got = poll_until(feed, history, 7)
    assert [p.frame.frame_id for p in got] == [1]
    assert feed.counters.dropped[DropReason.NOT_ALLOWED] == 6


def test_a_flooding_source_cannot_push_the_cameras_frames_out(clock, history):  # noqa: F811
    """Issue 15: 50,000 datagrams/s of future-dated frames filled the one pending queue. Now each
    source has its own quota: the flood loses its own frames, the camera's wait for telemetry."""
    with open_feed(clock) as feed, socket_from() as flood, socket_from() as camera:
        camera.sendto(frame_bytes(1, T0 + 10.3), feed.address)  # waits: the newest telemetry is T0 + 10.0
        for k in range(1000):
            flood.sendto(forged(1000 + k, T0 + 10.2), feed.address)
        assert poll_until(feed, history, 1001) == []
        assert feed.pending == 1 + 256
        telemetry(history, 10_100, 10_500)
        got = feed.poll(history)
    assert 1 in [p.frame.frame_id for p in got if p.frame.camera_id == "forward" and p.frame.frame_id < 1000]
    assert feed.counters.dropped[DropReason.FLOOD] == 1000 - 256


def test_many_flooding_sources_evict_the_longest_queue_not_the_camera(clock, history):  # noqa: F811
    with open_feed(clock) as feed, socket_from() as camera:
        floods = [socket_from() for _ in range(9)]
        try:
            for k, s in enumerate(floods):
                for j in range(20):
                    s.sendto(forged(10_000 * (k + 1) + j, T0 + 10.2), feed.address)
            camera.sendto(frame_bytes(1, T0 + 10.3), feed.address)
            poll_until(feed, history, 181)
        finally:
            for s in floods:
                s.close()
        telemetry(history, 10_100, 10_500)
        ids = [p.frame.frame_id for p in feed.poll(history)]
    assert 1 in ids and feed.counters.dropped[DropReason.FLOOD] >= 20


def test_one_ready_poses_a_bounded_share_per_source(clock, history):  # noqa: F811
    """The caller folds every frame `ready()` returns into the belief: at most max_ready_per_poll
    per pass, taken from the sources in turn, so the camera's frame is in the first batch."""
    with ObservationFeed("127.0.0.1", 0, clock=clock, max_ready_per_poll=10) as feed, \
            socket_from() as flood, socket_from() as camera:
        for k in range(200):
            flood.sendto(forged(1000 + k, T0 + 5.0 + k * 0.01), feed.address)
        camera.sendto(frame_bytes(1, T0 + 6.0), feed.address)
        while feed.counters.received < 201:
            feed.receive()
        batches = [feed.ready(history) for _ in range(21)]
    assert [len(b) for b in batches] == [10] * 20 + [1]
    assert 1 in [p.frame.frame_id for p in batches[0]]


def test_one_receive_reads_at_most_its_budget(clock, history):  # noqa: F811
    with ObservationFeed("127.0.0.1", 0, clock=clock, max_datagrams_per_poll=50) as feed, socket_from() as s:
        for k in range(120):
            s.sendto(b"garbage", feed.address)
        s.sendto(frame_bytes(1, T0 + 1.0), feed.address)  # a real frame behind the garbage
        counts = []
        while feed.counters.received < 121 and len(counts) < 1000:  # real sockets: loop on the condition
            counts.append(feed.receive())
        got = feed.ready(history)
    assert max(counts) == 50 and [p.frame.frame_id for p in got] == [1]
