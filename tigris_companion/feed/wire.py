"""The observation feed's datagram format (docs/observation-feed.md, version 1): what a sender and a receiver both need.

`parse_frame(datagram)` is a strict, pure parser: it returns a `Frame` or a `Rejected` with a
`DropReason`, and never raises on any bytes (sizes, integer digits and nesting are bounded).
With a feed key a datagram is the JSON message followed by its HMAC-SHA256 tag: `sign_datagram`
makes one, `open_datagram` checks one. `DropReason` names every reason the receiver drops a frame.
"""

from __future__ import annotations

import hmac
import json
import math
from dataclasses import dataclass
from enum import Enum
from typing import Any

from tigris_companion.belief.frame_update import Detection

FORMAT_VERSION = 1
MAX_DATAGRAM_BYTES = 65_000  # the JSON message, without the tag
MAX_TEXT_CHARS = 256  # camera_id and label
MAX_INT_DIGITS = 20  # an integer literal longer than this is rejected before it is converted
MAX_DETECTIONS = 256  # per frame
TAG_BYTES = 32  # HMAC-SHA256 tag after the JSON message, with a feed key
_FRAME_KEYS = {"capture_time_unix_s", "frame_id", "camera_id", "detections"}
_DETECTION_KEYS = {"u", "v", "score", "label"}


class DropReason(str, Enum):
    NOT_ALLOWED = "not_allowed"  # a source address or camera_id outside the configured allowlist
    UNAUTHENTICATED = "unauthenticated"  # with a feed key: no tag, or a tag that does not match
    SHED = "shed"  # with a feed key: not checked, from an address not yet heard with a valid tag, in a flood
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


def _load_json(data: bytes, max_bytes: int) -> Any:
    """The datagram's JSON, strictly (no NaN, bounded integers, no duplicate keys); _Reject if it is not."""
    if len(data) > max_bytes:
        raise _Reject(DropReason.MALFORMED_JSON, f"datagram of {len(data)} bytes exceeds {max_bytes}")
    try:
        return json.loads(data.decode("utf-8"), parse_constant=_no_constants, parse_int=_bounded_int,
                          object_pairs_hook=_unique_keys)
    except RecursionError:
        raise _Reject(DropReason.MALFORMED_JSON, "nested too deep") from None
    except ValueError as err:  # UnicodeDecodeError, JSONDecodeError
        raise _Reject(DropReason.MALFORMED_JSON, (str(err).splitlines() or [type(err).__name__])[0][:120]) from None


def _parse(data: bytes) -> Frame:
    doc = _load_json(data, MAX_DATAGRAM_BYTES)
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
