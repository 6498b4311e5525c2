"""The observation feed: strict parsing (the docs' example is the golden input), real UDP, counters."""

from __future__ import annotations

import json
import logging
import math
import re
import socket
import time
from pathlib import Path

import pytest

from tigris_companion.belief.frame_update import Detection
from tigris_companion.feed.wire import DropReason, Frame, Rejected, parse_frame
from tigris_companion.geo import Origin
from tigris_companion.service.observations import ObservationFeed, PosedFrame
from tigris_companion.service.pose_history import PoseHistory
from tigris_companion.sitl.runner import frame_json
from tigris_companion.sitl.world import SimulatedDetection

DOC = Path(__file__).resolve().parents[2] / "docs" / "observation-feed.md"
ORIGIN = Origin(39.7, -74.6, 20.0)
T0 = 1_765_609_200.0  # vehicle Unix time at boot


def doc_example() -> dict:
    """The JSON example in docs/observation-feed.md (the spec the SITL camera follows)."""
    block = re.search(r"```json\n(.*?)```", DOC.read_text(), re.S).group(1)
    return json.loads(block)


def message(**frame_updates) -> dict:
    m = doc_example()
    m["frame"].update(frame_updates)
    return m


def raw(doc) -> bytes:
    return json.dumps(doc).encode()


def test_the_documented_example_parses():
    f = parse_frame(raw(doc_example()))
    assert f == Frame(1765609200.25, 1042, "forward", (Detection(0.12, 0.48, 0.91, "person"),))
    assert Frame.from_json(f.to_json()) == f


def test_the_sitl_camera_output_parses():
    d = SimulatedDetection(u=-0.5, v=0.25, score=0.75, label="person", target=3, range_m=400.0)
    f = parse_frame(raw(frame_json(7, T0 + 12.5, [d])))
    assert isinstance(f, Frame) and f.frame_id == 7 and f.detections[0].u == -0.5
    assert f.capture_time_unix_s == T0 + 12.5


def test_an_empty_frame_is_evidence_too():
    f = parse_frame(raw(message(detections=[])))
    assert isinstance(f, Frame) and f.detections == ()


def _with_detection(**d):
    det = {"u": 0.1, "v": 0.2, "score": 0.9, "label": "person", **d}
    return raw(message(detections=[det]))


def _drop_key(key):
    m = doc_example()
    del m["frame"][key]
    return raw(m)


@pytest.mark.parametrize("data, reason", [
    (b"{not json", DropReason.MALFORMED_JSON),
    (b"\xff\xfe\x00", DropReason.MALFORMED_JSON),
    (b"[" * 100_00 + b"]" * 100_00, DropReason.MALFORMED_JSON),  # nesting beyond the recursion limit
    (b" " * 65_001, DropReason.MALFORMED_JSON),
    (raw({**doc_example(), "version": 2}), DropReason.WRONG_VERSION),
    (raw({**doc_example(), "version": "1"}), DropReason.SCHEMA),
    (raw({**doc_example(), "version": True}), DropReason.SCHEMA),
    (raw([1, 2]), DropReason.SCHEMA),
    (raw({**doc_example(), "extra": 1}), DropReason.SCHEMA),
    (_drop_key("camera_id"), DropReason.SCHEMA),
    (raw(message(frame_id="1042")), DropReason.SCHEMA),
    (raw(message(frame_id=1042.0)), DropReason.SCHEMA),
    (raw(message(frame_id=-1)), DropReason.OUT_OF_RANGE),
    (raw(message(capture_time_unix_s=True)), DropReason.SCHEMA),
    (raw(message(capture_time_unix_s=-5.0)), DropReason.OUT_OF_RANGE),
    (raw(message(camera_id=3)), DropReason.SCHEMA),
    (raw(message(detections={"u": 0})), DropReason.SCHEMA),
    (raw(message(detections=[[0.1, 0.2]])), DropReason.SCHEMA),
    (_with_detection(u=1.5), DropReason.OUT_OF_RANGE),
    (_with_detection(v=-1.01), DropReason.OUT_OF_RANGE),
    (_with_detection(score=1.2), DropReason.OUT_OF_RANGE),
    (_with_detection(label=None), DropReason.SCHEMA),
    (_with_detection(label="x" * 300), DropReason.OUT_OF_RANGE),
    (_with_detection(extra=1), DropReason.SCHEMA),
    (_with_detection(u=0.1).replace(b'"u": 0.1', b'"u": NaN'), DropReason.NOT_FINITE),
    (_with_detection(u=0.1).replace(b'"u": 0.1', b'"u": -Infinity'), DropReason.NOT_FINITE),
    (raw(message()).replace(b"1765609200.25", b"1e999"), DropReason.NOT_FINITE),
    (raw(message()).replace(b'"frame_id": 1042', b'"frame_id": 1042, "frame_id": 1043'), DropReason.SCHEMA),
])
def test_rejections_name_their_reason(data, reason):
    r = parse_frame(data)
    assert isinstance(r, Rejected) and r.reason == reason and r.detail


def test_boundary_values_are_accepted():
    f = parse_frame(_with_detection(u=-1, v=1, score=0))
    assert isinstance(f, Frame) and f.detections[0] == Detection(-1.0, 1.0, 0.0, "person")


# --- the feed over real UDP ---------------------------------------------------------------


class Clock:
    def __init__(self):
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


def telemetry(h: PoseHistory, t0_ms: int, t1_ms: int, step_ms: int = 100) -> None:
    for t_ms in range(t0_ms, t1_ms + 1, step_ms):
        lat, lon, _ = ORIGIN.to_geodetic(t_ms / 50.0, 0.0, 0.0)  # 20 m/s east
        h.add_position(t_ms, float(lat), float(lon), 120.0)
        h.add_attitude(t_ms, 0.0, 0.0, math.pi / 2)


@pytest.fixture
def history() -> PoseHistory:
    h = PoseHistory(ORIGIN, max_pose_gap_s=0.5)
    h.add_system_time(int(T0 * 1e6), 0)
    telemetry(h, 0, 10_000)
    return h


@pytest.fixture
def clock():
    return Clock()


@pytest.fixture
def feed(clock):
    with ObservationFeed("127.0.0.1", 0, clock=clock, pending_timeout_s=3.0) as f:
        yield f


@pytest.fixture
def sender():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield s
    s.close()


def frame_bytes(frame_id: int, t_s: float, detections=()) -> bytes:
    return raw({"version": 1, "frame": {"capture_time_unix_s": t_s, "frame_id": frame_id, "camera_id": "forward",
                                        "detections": list(detections)}})


def poll_until(feed: ObservationFeed, history: PoseHistory, count: int, deadline_s: float = 5.0) -> list[PosedFrame]:
    """Poll until `count` datagrams have been read (real sockets: wait on the condition, not a sleep)."""
    out: list[PosedFrame] = []
    end = time.monotonic() + deadline_s
    while feed.counters.received < count and time.monotonic() < end:
        out += feed.poll(history)
    return out + feed.poll(history)


def test_frames_arrive_posed_and_in_capture_order(feed, history, sender):
    for fid, t in ((1, T0 + 5.25), (0, T0 + 5.0)):
        sender.sendto(frame_bytes(fid, t, [{"u": 0, "v": 0, "score": 0.8, "label": "person"}]), feed.address)
    got = poll_until(feed, history, 2)
    assert [p.frame.frame_id for p in got] == [0, 1]
    assert got[1].pose.east_m == pytest.approx(5250 / 50.0, abs=1e-6)
    assert got[1].pose.yaw_rad == pytest.approx(0.0)
    assert feed.counters.accepted == 2 and feed.counters.dropped_total == 0
    assert PosedFrame.from_json(json.loads(json.dumps(got[0].to_json()))) == got[0]


def test_duplicates_stale_future_and_gaps_are_counted(feed, history, sender):
    sender.sendto(frame_bytes(5, T0 + 2.0), feed.address)
    sender.sendto(frame_bytes(5, T0 + 2.0), feed.address)  # the same datagram again
    sender.sendto(frame_bytes(5, T0 + 3.0), feed.address)  # same id, new capture time: camera restarted
    sender.sendto(frame_bytes(6, T0 - 1.0), feed.address)  # before the history
    sender.sendto(frame_bytes(7, T0 + 11.0), feed.address)  # 1 s after the newest telemetry
    got = poll_until(feed, history, 5)
    assert [p.frame.capture_time_unix_s for p in got] == [T0 + 2.0, T0 + 3.0]
    d = feed.counters.dropped
    assert (d[DropReason.DUPLICATE], d[DropReason.STALE], d[DropReason.FUTURE]) == (1, 1, 1)


def test_a_frame_waits_for_the_telemetry_that_brackets_it(feed, history, sender, clock):
    sender.sendto(frame_bytes(1, T0 + 10.3), feed.address)  # newest telemetry is T0 + 10.0
    assert poll_until(feed, history, 1) == []
    assert feed.pending == 1
    telemetry(history, 10_100, 10_500)
    got = feed.poll(history)
    assert [p.frame.frame_id for p in got] == [1] and feed.pending == 0


def test_a_waiting_frame_is_dropped_after_the_timeout(feed, history, sender, clock):
    sender.sendto(frame_bytes(1, T0 + 10.3), feed.address)
    poll_until(feed, history, 1)
    clock.now_s += 3.5  # telemetry stopped (link lost)
    assert feed.poll(history) == []
    assert feed.pending == 0 and feed.counters.dropped[DropReason.NO_POSE] == 1


def test_a_flood_of_garbage_is_counted_and_never_raises(feed, history, sender, caplog):
    garbage = [b"", b"\x00" * 100, b"{", b'{"version": 1}', b"null", b"[]", b'"x"', b"1e999", b"NaN"]
    n = 600
    with caplog.at_level(logging.WARNING, logger="tigris_companion.service.observations"):
        for k in range(n):
            sender.sendto(garbage[k % len(garbage)], feed.address)
        sender.sendto(frame_bytes(1, T0 + 4.0), feed.address)
        got = poll_until(feed, history, n + 1)
    assert [p.frame.frame_id for p in got] == [1]
    c = feed.counters
    assert c.received == n + 1 and c.accepted == 1 and c.dropped_total == n
    assert c.dropped[DropReason.MALFORMED_JSON] > 0 and c.dropped[DropReason.SCHEMA] > 0
    assert len(caplog.records) <= len(DropReason)  # one line per reason per interval, not one per datagram
    assert json.loads(json.dumps(c.to_json()))["received"] == n + 1


def test_outside_area_is_counted_by_the_caller(feed):
    feed.drop(DropReason.OUTSIDE_AREA, "footprint holds no cell of the area")
    assert feed.counters.dropped[DropReason.OUTSIDE_AREA] == 1


def test_frames_before_any_vehicle_clock_are_dropped(feed, sender):
    empty = PoseHistory(ORIGIN)
    sender.sendto(frame_bytes(1, T0), feed.address)
    poll_until(feed, empty, 1)
    assert feed.counters.dropped[DropReason.NO_POSE] == 1


def test_damaged_run_store_records_are_skipped_on_restore_not_fatal():
    """A restart replays the acknowledged frames; a record a damaged disk garbled (a missing key,
    a wrong type, a non-finite pose, a 400-digit number) is counted and skipped, the rest replayed."""
    from tigris_companion.service.observations import replayable
    from tigris_companion.belief.frame_update import Pose

    pose = Pose(1.7e9, 10.0, 20.0, 120.0, 0.5, 0.0, 0.0)
    good = PosedFrame(parse_frame(raw(doc_example())), pose)
    record = {"seq": 3, **good.to_json()}
    damaged = [
        {"seq": 4},
        {"seq": 5, "frame": "x", "pose": record["pose"]},
        {"seq": 6, "frame": record["frame"], "pose": {**record["pose"], "east_m": float("nan")}},
        {"seq": 7, "frame": {**record["frame"], "capture_time_unix_s": int("9" * 400)}, "pose": record["pose"]},
    ]
    frames, skipped = replayable([record, *damaged, {**record, "seq": 8}])
    assert [seq for seq, _ in frames] == [3, 8] and skipped == 4
    assert frames[0][1] == good


def test_a_frames_datagram_parses_back_to_it():
    """Frame.datagram_json is the one writer of the feed format (the SITL camera and the flood bench use it)."""
    frame = Frame(T0 + 1.25, 9, "sitl-forward", (Detection(0.5, -0.25, 0.75, "person"), Detection(-1.0, 1.0, 0.0, "boat")))
    assert frame.datagram_json()["version"] == 1
    assert parse_frame(raw(frame.datagram_json())) == frame
