"""The observation feed's receiver in the service: the socket, its access checks and pose matching.

The datagram format (`parse_frame`, `Frame`, the tag) is feed/wire.py; the repeats and the
per-source queues are service/feed_queues.py. `ObservationFeed` owns the non-blocking UDP socket:
`poll(history)` drains it within a budget (datagrams and time per call), checks the `FeedPolicy`
(source allowlist, HMAC tag, camera allowlist, replay window), parses, drops repeats, poses each
frame from the `PoseHistory` and returns the frames ready for the belief, oldest capture first. A
frame later than the newest telemetry (but by less than the pose gap) waits, at most
`pending_timeout_s`, for the telemetry that brackets it, in its source's own queue: each source
address has a quota, so one flooding source cannot push the others' frames out. Every drop is
counted by reason (`counters`) and logged, at most one line per reason every `log_interval_s`, so
a flood cannot flood the journal.
"""

from __future__ import annotations

import logging
import math
import socket
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

from tigris_companion.access import AddressRule
from tigris_companion.belief.frame_update import Pose
from tigris_companion.feed.wire import (
    MAX_DATAGRAM_BYTES,
    TAG_BYTES,
    DropReason,
    Frame,
    Rejected,
    _keyed,
    _untag,
    parse_frame,
)
from tigris_companion.service.feed_gate import BAD_TAGS_TO_BLOCK, BLOCK_S, Gate, TagGate
from tigris_companion.service.feed_queues import _Dedup, _SourceQueues, _Verdict
from tigris_companion.service.pose_history import PoseHistory, Refusal

__all__ = ["BAD_TAGS_TO_BLOCK", "BLOCK_S", "DropCounters", "FeedPolicy", "ObservationFeed", "PosedFrame", "replayable"]

log = logging.getLogger(__name__)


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
class FeedPolicy:
    """Who the feed hears (each None: no check). Documented in docs/observation-feed.md."""

    key: bytes | None = None  # HMAC-SHA256 key: every datagram must carry its tag
    allow_from: tuple[AddressRule, ...] | None = None  # source addresses heard
    camera_ids: frozenset[str] | None = None  # cameras heard
    replay_window_s: float = 10.0  # a camera's frame this much older than its newest posed one is a replay [s]


class DropCounters:
    """Frames received, accepted and dropped per reason; with a feed key, the tags checked (HMACs computed)."""

    def __init__(self):
        self.received = 0
        self.accepted = 0
        self.tags_checked = 0
        self.dropped = {reason: 0 for reason in DropReason}

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())

    def to_json(self) -> dict:
        return {"received": self.received, "accepted": self.accepted, "tags_checked": self.tags_checked,
                "dropped": {r.value: n for r, n in self.dropped.items()}}


_REFUSAL_DROP = {
    Refusal.STALE: DropReason.STALE,
    Refusal.FUTURE: DropReason.FUTURE,
    Refusal.GAP: DropReason.NO_POSE,
    Refusal.NO_CLOCK: DropReason.NO_POSE,
    Refusal.NO_TELEMETRY: DropReason.NO_POSE,
}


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
        self._gate = None if policy.key is None else TagGate(TAG_BYTES)  # which datagrams get an HMAC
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

        The source and tag checks come first. With a feed key, `TagGate` (service/feed_gate.py)
        decides from the source address alone whether a datagram is worth an HMAC: a blocked
        address costs a dict lookup, and a flood from addresses that never sent a valid tag is
        shed once its pool of checks is spent, so the HMACs a flood causes are bounded and a
        camera that sent a valid tag is always checked. A flood is counted in bulk, one log
        line per reason.
        """
        keyed, gate, hosts, exact = self._keyed, self._gate, self._hosts, self._exact
        not_allowed = unauthenticated = shed = 0
        stranger = None
        recvfrom, size = self._sock.recvfrom, MAX_DATAGRAM_BYTES + TAG_BYTES + 1
        n = 0
        now_s = self.clock()
        deadline_s = now_s + self.max_receive_s
        blocked = None
        if gate is not None:
            gate.refill(now_s)
            blocked = gate.blocked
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
            if gate is not None:
                if blocked and now_s < blocked.get(source, 0.0):  # the commonest refusal in a flood, inline
                    unauthenticated += 1
                    stranger = source
                    continue
                verdict = gate.admit(source, len(data), now_s)
                if verdict is not Gate.CHECK:
                    stranger = source
                    if verdict is Gate.SHED:
                        shed += 1
                    else:
                        unauthenticated += 1
                    continue
                self.counters.tags_checked += 1
                data = _untag(keyed, data)
                if data is None:
                    unauthenticated += 1
                    stranger = source
                    gate.failed(source, now_s)
                    continue
                gate.passed(source)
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
        if shed:
            self.drop(DropReason.SHED, f"from {stranger[0]}:{stranger[1]} (or another): not checked, the "
                                       "tag checks for addresses not yet heard with a valid tag are spent (a flood)",
                      count=shed)
        return n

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
