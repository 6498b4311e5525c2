"""The observation feed: camera frames as JSON datagrams (docs/observation-feed.md, version 1).

`parse_frame(datagram)` is a strict, pure parser: it returns a `Frame` or a `Rejected` with a
`DropReason`, and never raises on any bytes (sizes, integer digits and nesting are bounded).
`ObservationFeed` owns the non-blocking UDP socket: `poll(history)` drains it within a budget
(datagrams and time per call), checks the `FeedPolicy` (source allowlist, HMAC tag, camera
allowlist, replay window), parses, drops repeats, poses each frame from the `PoseHistory` and
returns the frames ready for the belief, oldest capture first. A frame later than the newest
telemetry (but by less than the pose gap) waits, at most `pending_timeout_s`, for the telemetry
that brackets it, in its source's own queue: each source address has a quota, so one flooding
source cannot push the others' frames out. Every drop is counted by reason (`counters`) and
logged, at most one line per reason every `log_interval_s`, so a flood cannot flood the journal.
"""

from __future__ import annotations

import hmac
import json
import logging
import math
import socket
import time
from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any

from tigris_companion.access import AddressRule
from tigris_companion.belief.frame_update import Detection, Pose
from tigris_companion.service.pose_history import PoseHistory, Refusal

FORMAT_VERSION = 1
MAX_DATAGRAM_BYTES = 65_000  # the JSON message, without the tag
MAX_TEXT_CHARS = 256  # camera_id and label
MAX_INT_DIGITS = 20  # an integer literal longer than this is rejected before it is converted
MAX_DETECTIONS = 256  # per frame
TAG_BYTES = 32  # HMAC-SHA256 tag after the JSON message, with a feed key
BAD_TAGS_TO_BLOCK = 64  # datagrams in a row without a valid tag from one address: it is ignored for BLOCK_S
BLOCK_S = 10.0  # [s]
_MAX_TRACKED_SOURCES = 256  # addresses with bad-tag counts or blocks remembered
_FRAME_KEYS = {"capture_time_unix_s", "frame_id", "camera_id", "detections"}
_DETECTION_KEYS = {"u", "v", "score", "label"}

log = logging.getLogger(__name__)


class DropReason(str, Enum):
    NOT_ALLOWED = "not_allowed"  # a source address or camera_id outside the configured allowlist
    UNAUTHENTICATED = "unauthenticated"  # with a feed key: no tag, or a tag that does not match
    MALFORMED_JSON = "malformed_json"  # not UTF-8 JSON, nested too deep, or larger than 65,000 bytes
    WRONG_VERSION = "wrong_version"  # an integer version other than 1
    SCHEMA = "schema"  # missing, unknown, duplicate or wrong-typed keys
    OUT_OF_RANGE = "out_of_range"  # u, v outside [-1, 1], score outside [0, 1], negative ids or times,
    # integers of more than 20 digits, more than 256 detections, strings over 256 characters
    NOT_FINITE = "not_finite"  # NaN or infinite numbers
    DUPLICATE = "duplicate"  # a frame_id (with the same capture time) already received from this camera
    REPLAY = "replay"  # older than the camera's newest posed frame by more than the replay window
    FLOOD = "flood"  # its source already had its quota of frames waiting for telemetry (the oldest goes)
    STALE = "stale"  # older than the pose history
    FUTURE = "future"  # later than the newest telemetry by more than the pose gap
    NO_POSE = "no_pose"  # no telemetry close enough on both sides (or none at all, or no vehicle clock)
    OUTSIDE_AREA = "outside_area"  # the footprint holds no cell of the search area (counted by the caller)


@dataclass(frozen=True)
class Frame:
    capture_time_unix_s: float  # vehicle clock [s]
    frame_id: int
    camera_id: str
    detections: tuple[Detection, ...]

    def to_json(self) -> dict:
        """The datagram's "frame" object."""
        return {"capture_time_unix_s": self.capture_time_unix_s, "frame_id": self.frame_id,
                "camera_id": self.camera_id, "detections": [d.to_json() for d in self.detections]}

    def datagram_json(self) -> dict:
        """The whole datagram's JSON object (docs/observation-feed.md, version 1), what a camera sends."""
        return {"version": FORMAT_VERSION, "frame": self.to_json()}

    @classmethod
    def from_json(cls, doc: dict) -> "Frame":
        """Inverse of `to_json` (for the run store's own log; the feed goes through `parse_frame`)."""
        return cls(float(doc["capture_time_unix_s"]), int(doc["frame_id"]), str(doc["camera_id"]),
                   tuple(Detection(float(d["u"]), float(d["v"]), float(d["score"]), str(d["label"]))
                         for d in doc["detections"]))


@dataclass(frozen=True)
class PosedFrame:
    """A frame with the vehicle pose at its capture time: everything the belief update needs."""

    frame: Frame
    pose: Pose

    def to_json(self) -> dict:
        return {"frame": self.frame.to_json(), "pose": self.pose.to_json()}

    @classmethod
    def from_json(cls, doc: dict) -> "PosedFrame":
        return cls(Frame.from_json(doc["frame"]), Pose.from_json(doc["pose"]))


def replayable(records: list[dict]) -> tuple[list[tuple[int, PosedFrame]], int]:
    """The run store's acknowledged records as (seq, frame) to re-apply after a restart, and how many
    were skipped because they no longer parse (a damaged file must not stop the service starting)."""
    frames, skipped = [], 0
    for record in records:
        try:
            pf = PosedFrame.from_json(record)
            if not all(math.isfinite(v) for v in (pf.frame.capture_time_unix_s, *pf.pose.to_json().values())
                       if isinstance(v, float)):
                raise ValueError("not finite")
            frames.append((int(record["seq"]), pf))
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError):
            skipped += 1
    return frames, skipped


@dataclass(frozen=True)
class Rejected:
    reason: DropReason
    detail: str


class _Reject(Exception):
    def __init__(self, reason: DropReason, detail: str):
        self.rejected = Rejected(reason, detail)


def _no_constants(name: str):
    raise _Reject(DropReason.NOT_FINITE, f"{name} is not a finite number")


def _bounded_int(literal: str) -> int:
    if len(literal) > MAX_INT_DIGITS + 1:  # +1 for a sign
        raise _Reject(DropReason.OUT_OF_RANGE, f"an integer of {len(literal)} characters (at most {MAX_INT_DIGITS} digits)")
    return int(literal)


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict:
    doc = dict(pairs)
    if len(doc) != len(pairs):
        raise _Reject(DropReason.SCHEMA, "duplicate key")
    return doc


def _keys(obj: Any, where: str, keys: set[str]) -> dict:
    if not isinstance(obj, dict):
        raise _Reject(DropReason.SCHEMA, f"{where} must be an object, got {type(obj).__name__}")
    missing, unknown = keys - obj.keys(), obj.keys() - keys
    if missing:
        raise _Reject(DropReason.SCHEMA, f"{where}: missing {', '.join(sorted(missing))}")
    if unknown:
        raise _Reject(DropReason.SCHEMA, f"{where}: unknown key {', '.join(sorted(unknown))}")
    return obj


def _number(value: Any, where: str, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Reject(DropReason.SCHEMA, f"{where} must be a number, got {type(value).__name__}")
    x = float(value)
    if not math.isfinite(x):
        raise _Reject(DropReason.NOT_FINITE, f"{where} is not a finite number")
    if not lo <= x <= hi:
        raise _Reject(DropReason.OUT_OF_RANGE, f"{where} = {value!r} is outside [{lo:g}, {hi:g}]")
    return x


def _text(value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise _Reject(DropReason.SCHEMA, f"{where} must be a string, got {type(value).__name__}")
    if len(value) > MAX_TEXT_CHARS:
        raise _Reject(DropReason.OUT_OF_RANGE, f"{where} is longer than {MAX_TEXT_CHARS} characters")
    return value


def _parse(data: bytes) -> Frame:
    if len(data) > MAX_DATAGRAM_BYTES:
        raise _Reject(DropReason.MALFORMED_JSON, f"datagram of {len(data)} bytes exceeds {MAX_DATAGRAM_BYTES}")
    try:
        doc = json.loads(data.decode("utf-8"), parse_constant=_no_constants, parse_int=_bounded_int,
                         object_pairs_hook=_unique_keys)
    except RecursionError:
        raise _Reject(DropReason.MALFORMED_JSON, "nested too deep") from None
    except ValueError as err:  # UnicodeDecodeError, JSONDecodeError
        raise _Reject(DropReason.MALFORMED_JSON, (str(err).splitlines() or [type(err).__name__])[0][:120]) from None
    if not isinstance(doc, dict) or "version" not in doc:
        raise _Reject(DropReason.SCHEMA, "not an object with a version")
    version = doc["version"]
    if isinstance(version, bool) or not isinstance(version, int):
        raise _Reject(DropReason.SCHEMA, f"version must be an integer, got {type(version).__name__}")
    if version != FORMAT_VERSION:
        raise _Reject(DropReason.WRONG_VERSION, f"version {version}, expected {FORMAT_VERSION}")
    _keys(doc, "message", {"version", "frame"})
    f = _keys(doc["frame"], "frame", _FRAME_KEYS)
    t = _number(f["capture_time_unix_s"], "frame.capture_time_unix_s", 0.0, math.inf)
    fid = f["frame_id"]
    if isinstance(fid, bool) or not isinstance(fid, int):
        raise _Reject(DropReason.SCHEMA, f"frame.frame_id must be an integer, got {type(fid).__name__}")
    if not 0 <= fid < 2**63:
        raise _Reject(DropReason.OUT_OF_RANGE, f"frame.frame_id = {fid} is negative or too large"[:120])
    camera_id = _text(f["camera_id"], "frame.camera_id")
    raw = f["detections"]
    if not isinstance(raw, list):
        raise _Reject(DropReason.SCHEMA, f"frame.detections must be a list, got {type(raw).__name__}")
    if len(raw) > MAX_DETECTIONS:
        raise _Reject(DropReason.OUT_OF_RANGE, f"{len(raw)} detections (at most {MAX_DETECTIONS})")
    detections = []
    for k, d in enumerate(raw):
        where = f"detections[{k}]"
        d = _keys(d, where, _DETECTION_KEYS)
        detections.append(Detection(_number(d["u"], f"{where}.u", -1.0, 1.0), _number(d["v"], f"{where}.v", -1.0, 1.0),
                                    _number(d["score"], f"{where}.score", 0.0, 1.0), _text(d["label"], f"{where}.label")))
    return Frame(t, fid, camera_id, tuple(detections))


def parse_frame(data: bytes) -> Frame | Rejected:
    """One datagram (the JSON message, without a tag) -> a Frame, or why it is rejected. Never raises."""
    try:
        return _parse(data)
    except _Reject as rej:
        return rej.rejected


def feed_tag(key: bytes, message: bytes) -> bytes:
    """The datagram's tag: HMAC-SHA256(key, message), 32 bytes (docs/observation-feed.md, "Authentication")."""
    return hmac.digest(key, message, "sha256")


def _keyed(key: bytes) -> hmac.HMAC:
    """An HMAC-SHA256 object holding the key schedule, to be copied per message."""
    return hmac.new(key, digestmod="sha256")


def _untag(keyed: hmac.HMAC, datagram: bytes) -> bytes | None:
    """The message before a valid tag (compared in constant time), or None. ``keyed`` is
    ``_keyed(key)``: copying it saves the key schedule per datagram."""
    if len(datagram) <= TAG_BYTES:
        return None
    message = datagram[:-TAG_BYTES]
    mac = keyed.copy()
    mac.update(message)
    return message if hmac.compare_digest(datagram[-TAG_BYTES:], mac.digest()) else None


def sign_datagram(key: bytes, message: bytes) -> bytes:
    """What a camera sends with a feed key: the JSON message followed by its tag."""
    return message + feed_tag(key, message)


def open_datagram(key: bytes | None, datagram: bytes) -> bytes | Rejected:
    """The JSON message of a datagram, its tag checked (constant time) when there is a key."""
    if key is None:
        return datagram
    message = _untag(_keyed(key), datagram)
    return Rejected(DropReason.UNAUTHENTICATED, "no tag that matches the feed key") if message is None else message


@dataclass(frozen=True)
class FeedPolicy:
    """Who the feed hears (each None: no check). Documented in docs/observation-feed.md."""

    key: bytes | None = None  # HMAC-SHA256 key: every datagram must carry its tag
    allow_from: tuple[AddressRule, ...] | None = None  # source addresses heard
    camera_ids: frozenset[str] | None = None  # cameras heard
    replay_window_s: float = 10.0  # a camera's frame this much older than its newest posed one is a replay [s]


class DropCounters:
    """Frames received, accepted and dropped per reason."""

    def __init__(self):
        self.received = 0
        self.accepted = 0
        self.dropped = {reason: 0 for reason in DropReason}

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())

    def to_json(self) -> dict:
        return {"received": self.received, "accepted": self.accepted,
                "dropped": {r.value: n for r, n in self.dropped.items()}}


_REFUSAL_DROP = {
    Refusal.STALE: DropReason.STALE,
    Refusal.FUTURE: DropReason.FUTURE,
    Refusal.GAP: DropReason.NO_POSE,
    Refusal.NO_CLOCK: DropReason.NO_POSE,
    Refusal.NO_TELEMETRY: DropReason.NO_POSE,
}


class _Dedup:
    """Recent (camera, frame_id) -> capture time, bounded in cameras and in ids per camera."""

    def __init__(self, ids_per_camera: int = 4096, cameras: int = 16):
        self.ids_per_camera = ids_per_camera
        self.cameras = cameras
        self._seen: OrderedDict[str, OrderedDict[int, float]] = OrderedDict()

    def is_repeat(self, frame: Frame) -> bool:
        """True for a frame_id seen before with the same capture time; records the frame otherwise.

        The same id with another capture time is a new frame (the camera restarted its count).
        """
        ids = self._seen.get(frame.camera_id)
        if ids is None:
            ids = self._seen[frame.camera_id] = OrderedDict()
            if len(self._seen) > self.cameras:
                self._seen.popitem(last=False)
        self._seen.move_to_end(frame.camera_id)
        previous = ids.get(frame.frame_id)
        if previous is not None and abs(previous - frame.capture_time_unix_s) < 1e-3:
            return True
        ids[frame.frame_id] = frame.capture_time_unix_s
        ids.move_to_end(frame.frame_id)
        if len(ids) > self.ids_per_camera:
            ids.popitem(last=False)
        return False


class _Verdict(Enum):
    TAKE = "take"  # posed: out of the queue, to the belief
    WAIT = "wait"  # not yet posable: stays at the front, the source waits for the next pass
    DROP = "drop"  # never posable: out of the queue


class _SourceQueues:
    """Frames waiting for telemetry, one queue per source address: a quota each, a bounded number of sources.

    A source over its quota loses its own oldest frame; a new source when `max_sources` are waiting
    evicts the longest queue. `serve` looks at the queues' fronts in turn, so each pass costs a
    bounded number of pose lookups and every source gets its share. A flood from one address
    therefore costs the other sources nothing.
    """

    def __init__(self, quota: int, max_sources: int):
        self.quota = quota
        self.max_sources = max_sources
        self._queues: dict[tuple[str, int], deque[tuple[float, Frame]]] = {}
        self._turn = 0

    def __len__(self) -> int:
        return sum(len(q) for q in self._queues.values())

    def push(self, source: tuple[str, int], arrived_s: float, frame: Frame) -> list[Frame]:
        """Queue a frame; returns the frames pushed out to make room."""
        evicted: list[Frame] = []
        queue = self._queues.get(source)
        if queue is None:
            if len(self._queues) >= self.max_sources:
                longest = max(self._queues, key=lambda k: len(self._queues[k]))
                evicted += [f for _, f in self._queues.pop(longest)]
            queue = self._queues[source] = deque()
        queue.append((arrived_s, frame))
        if len(queue) > self.quota:
            evicted.append(queue.popleft()[1])
        return evicted

    def serve(self, verdict: Callable[[float, Frame], _Verdict], budget: int) -> None:
        """Offer queue fronts to `verdict`, one source after the other, at most `budget` frames in all."""
        sources = list(self._queues)
        k = self._turn % len(sources) if sources else 0
        active = sources[k:] + sources[:k]  # a different source goes first each pass
        self._turn += 1
        while active and budget > 0:
            still = []
            for source in active:
                if budget == 0:
                    break
                budget -= 1
                queue = self._queues[source]
                arrived_s, frame = queue[0]
                if verdict(arrived_s, frame) is _Verdict.WAIT:
                    continue
                queue.popleft()
                if queue:
                    still.append(source)
                else:
                    del self._queues[source]
            active = still


class ObservationFeed:
    """Non-blocking UDP receiver of the observation feed, with counters, access checks and pose matching.

    Work per `receive()` is bounded by `max_datagrams_per_poll` and `max_receive_s` (whichever
    comes first; the rest waits in the socket for the next pass), per `ready()` by
    `max_ready_per_poll` pose lookups (so the caller folds at most that many frames per pass),
    and the waiting frames by `max_pending_per_source` x `max_sources`. `receive()` may also be
    called while the loop waits for MAVLink (``Link.watch(feed.fileno(), feed.receive)``), so a
    flood is drained as it arrives rather than once per pass.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 14600, *, policy: FeedPolicy = FeedPolicy(),
                 pending_timeout_s: float = 3.0, max_pending_per_source: int = 256, max_sources: int = 8,
                 max_datagrams_per_poll: int = 4000, max_receive_s: float = 0.01, max_ready_per_poll: int = 16,
                 log_interval_s: float = 10.0,
                 clock: Callable[[], float] = time.monotonic):
        self.policy = policy
        rules = policy.allow_from
        self._hosts = None if rules is None else {r.host for r in rules if r.port is None}  # any port
        self._exact = None if rules is None else {(r.host, r.port) for r in rules if r.port is not None}
        self._keyed = None if policy.key is None else _keyed(policy.key)
        self._strikes: dict[tuple[str, int], int] = {}  # bad tags in a row per address
        self._blocked: dict[tuple[str, int], float] = {}  # address -> ignored until [s, clock]
        self.pending_timeout_s = pending_timeout_s
        self.max_datagrams_per_poll = max_datagrams_per_poll
        self.max_receive_s = max_receive_s
        self.max_ready_per_poll = max_ready_per_poll
        self.log_interval_s = log_interval_s
        self.clock = clock
        self.counters = DropCounters()
        self._dedup = _Dedup()
        self._newest_posed_s: OrderedDict[str, float] = OrderedDict()  # camera_id -> capture time [s]
        self._pending = _SourceQueues(max_pending_per_source, max_sources)
        self._last_log_s: dict[DropReason, float] = {}
        self._unlogged: dict[DropReason, int] = {}
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)  # the kernel caps it at rmem_max
            self._sock.bind((host, port))
        except OSError:
            self._sock.close()
            raise
        self._sock.setblocking(False)

    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port); port 0 at construction gives the OS-chosen one here."""
        return self._sock.getsockname()[:2]

    def fileno(self) -> int:
        return self._sock.fileno()

    @property
    def pending(self) -> int:
        return len(self._pending)

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> "ObservationFeed":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def drop(self, reason: DropReason, detail: str, frame: Frame | None = None, count: int = 1) -> None:
        """Count and log `count` dropped frames (the caller uses it for OUTSIDE_AREA)."""
        self.counters.dropped[reason] += count
        now = self.clock()
        last = self._last_log_s.get(reason)
        if last is not None and now - last < self.log_interval_s:
            self._unlogged[reason] = self._unlogged.get(reason, 0) + count
            return
        more = self._unlogged.pop(reason, 0) + count - 1
        self._last_log_s[reason] = now
        which = f"frame {frame.camera_id}/{frame.frame_id}" if frame is not None else "datagram"
        suffix = f" (+{more} more since the last line)" if more else ""
        log.warning("observation dropped (%s): %s: %s%s", reason.value, which, detail, suffix)

    def _admit(self, message: bytes) -> Frame | Rejected:
        """The checks after the source and the tag: JSON, camera, replay window."""
        frame = parse_frame(message)
        if isinstance(frame, Rejected):
            return frame
        p = self.policy
        if p.camera_ids is not None and frame.camera_id not in p.camera_ids:
            return Rejected(DropReason.NOT_ALLOWED, f"camera_id {frame.camera_id!r} is not in camera_ids")
        newest = self._newest_posed_s.get(frame.camera_id)
        if newest is not None and frame.capture_time_unix_s < newest - p.replay_window_s:
            return Rejected(DropReason.REPLAY, f"{newest - frame.capture_time_unix_s:.1f} s older than the "
                                               f"camera's newest frame (window {p.replay_window_s:g} s)")
        return frame

    def receive(self) -> int:
        """Drain the socket within the budget: check, parse, drop repeats, queue. Returns datagrams read.

        The source and tag checks come first and cost no more than a set lookup and one HMAC (none
        for an address that sent BAD_TAGS_TO_BLOCK datagrams in a row without a valid tag: it is
        ignored for BLOCK_S). A flood of unauthorised datagrams is counted in bulk, one log line per reason.
        """
        keyed, hosts, exact, blocked = self._keyed, self._hosts, self._exact, self._blocked
        not_allowed = unauthenticated = 0
        stranger = None
        recvfrom, size = self._sock.recvfrom, MAX_DATAGRAM_BYTES + TAG_BYTES + 1
        n = 0
        now_s = self.clock()
        deadline_s = now_s + self.max_receive_s
        while n < self.max_datagrams_per_poll:
            if n and n % 64 == 0:
                now_s = self.clock()
                if now_s > deadline_s:
                    break
            try:
                data, source = recvfrom(size)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as err:  # e.g. ECONNREFUSED from an earlier ICMP error: not fatal
                log.warning("observation socket: %s", err)
                break
            n += 1
            if hosts is not None and source[0] not in hosts and source not in exact:
                not_allowed += 1
                stranger = source
                continue
            if keyed is not None:
                if source in blocked and now_s < blocked[source]:
                    unauthenticated += 1
                    stranger = source
                    continue
                data = _untag(keyed, data)
                if data is None:
                    unauthenticated += 1
                    stranger = source
                    self._strike(source, now_s)
                    continue
                self._strikes.pop(source, None)
            parsed = self._admit(data)
            if isinstance(parsed, Rejected):
                self.drop(parsed.reason, parsed.detail)
            elif self._dedup.is_repeat(parsed):
                self.drop(DropReason.DUPLICATE, "repeated frame_id", parsed)
            else:
                for old in self._pending.push(source, self.clock(), parsed):
                    self.drop(DropReason.FLOOD, f"too many frames from {source[0]}:{source[1]} waiting for telemetry", old)
        self.counters.received += n
        if not_allowed:
            self.drop(DropReason.NOT_ALLOWED, f"source {stranger[0]}:{stranger[1]} (or another) is not in allow_from",
                      count=not_allowed)
        if unauthenticated:
            self.drop(DropReason.UNAUTHENTICATED, f"from {stranger[0]}:{stranger[1]} (or another): "
                                                  f"no tag that matches the feed key", count=unauthenticated)
        return n

    def _strike(self, source: tuple[str, int], now_s: float) -> None:
        """One more datagram without a valid tag from ``source``; block it at BAD_TAGS_TO_BLOCK."""
        strikes = self._strikes[source] = self._strikes.get(source, 0) + 1
        if strikes < BAD_TAGS_TO_BLOCK:
            if len(self._strikes) > _MAX_TRACKED_SOURCES:
                self._strikes.clear()  # many addresses, few datagrams each: nothing to block
            return
        del self._strikes[source]
        if len(self._blocked) >= _MAX_TRACKED_SOURCES:
            for address in [a for a, until_s in self._blocked.items() if until_s <= now_s]:
                del self._blocked[address]
            if len(self._blocked) >= _MAX_TRACKED_SOURCES:
                return
        self._blocked[source] = now_s + BLOCK_S

    def _posed(self, frame: Frame) -> None:
        """Remember the camera's newest posed capture time (the replay window's reference)."""
        cam = frame.camera_id
        if frame.capture_time_unix_s > self._newest_posed_s.get(cam, -math.inf):
            self._newest_posed_s[cam] = frame.capture_time_unix_s
            self._newest_posed_s.move_to_end(cam)
            if len(self._newest_posed_s) > self._dedup.cameras:
                self._newest_posed_s.popitem(last=False)

    def ready(self, history: PoseHistory) -> list[PosedFrame]:
        """Pose the queued frames that can be posed now (at most `max_ready_per_poll`, shared fairly
        between the sources); drop those that never will be."""
        now = self.clock()
        out: list[PosedFrame] = []

        def verdict(arrived_s: float, frame: Frame) -> _Verdict:
            look = history.at(frame.capture_time_unix_s)
            if look.pose is not None:
                out.append(PosedFrame(frame, look.pose))
                self.counters.accepted += 1
                self._posed(frame)
                return _Verdict.TAKE
            if look.refusal == Refusal.PENDING and now - arrived_s <= self.pending_timeout_s:
                return _Verdict.WAIT
            if look.refusal == Refusal.PENDING:
                self.drop(DropReason.NO_POSE, f"waited {now - arrived_s:.1f} s: {look.detail}", frame)
            else:
                self.drop(_REFUSAL_DROP[look.refusal], look.detail, frame)
            return _Verdict.DROP

        self._pending.serve(verdict, self.max_ready_per_poll)
        out.sort(key=lambda p: p.frame.capture_time_unix_s)
        return out

    def poll(self, history: PoseHistory) -> list[PosedFrame]:
        """`receive()` then `ready(history)`."""
        self.receive()
        return self.ready(history)
