"""The team link's datagrams (docs/team.md, version 1): posed frames, plans and digests between aircraft.

Each datagram is one JSON object, followed by its HMAC-SHA256 tag under the team key (the
observation feed's scheme, feed/wire.py). `parse_message` is strict and never raises: it returns
a `TeamFrame`, `PeerPlan` or `Digest`, or a `Rejected` naming why.

- ``frame``: a frame another aircraft folded, with the pose it was folded at, named by
  (origin, seq);
- ``plan``: the path an aircraft flies from ``start_unix_s`` on at ``speed_m_s``, within its
  altitude band (poses east, north, up [m] every few tens of metres);
- ``digest``: the runs of frame seqs the sender holds per origin (team/ledger.py).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from tigris_companion.belief.frame_update import Pose
from tigris_companion.feed.wire import (
    DropReason,
    Frame,
    Rejected,
    _keys,
    _load_json,
    _number,
    _Reject,
    _text,
    parse_frame,
)
from tigris_companion.team.ledger import MAX_RANGES_PER_ORIGIN

TEAM_VERSION = 1
MAX_TEAM_DATAGRAM_BYTES = 60_000
MAX_PLAN_POSES = 1000
MAX_ORIGINS = 16
_POSE_KEYS = set(Pose.__dataclass_fields__)


@dataclass(frozen=True)
class TeamFrame:
    origin: str
    seq: int
    frame: Frame
    pose: Pose

    def to_json(self) -> dict:
        return {"v": TEAM_VERSION, "kind": "frame", "origin": self.origin, "seq": self.seq,
                "frame": self.frame.to_json(), "pose": self.pose.to_json()}


@dataclass(frozen=True)
class PeerPlan:
    origin: str
    plan_id: int  # the sender's count of its plans: a newer one replaces an older
    start_unix_s: float  # vehicle clock when the aircraft is at poses_enu_m[0]
    speed_m_s: float  # along the path
    band_m: tuple[float, float]  # its altitude band above ground [m]
    poses_enu_m: np.ndarray  # (N, 3)

    def to_json(self) -> dict:
        return {"v": TEAM_VERSION, "kind": "plan", "origin": self.origin, "plan_id": self.plan_id,
                "start_unix_s": self.start_unix_s, "speed_m_s": self.speed_m_s, "band_m": list(self.band_m),
                "poses": [[round(float(x), 1) for x in p] for p in self.poses_enu_m]}

    @classmethod
    def along(cls, origin: str, plan_id: int, poses: np.ndarray, start_unix_s: float, speed_m_s: float,
              band_m: tuple[float, float], step_m: float = 25.0) -> "PeerPlan":
        """A plan from dense poses (N, >= 3), kept every `step_m` or so (at most MAX_PLAN_POSES, the end kept)."""
        xyz = np.asarray(poses, dtype=float)[:, :3]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))])
        step = max(step_m, s[-1] / (MAX_PLAN_POSES - 1))
        keep = np.unique(np.concatenate([np.searchsorted(s, np.arange(0.0, s[-1], step)), [len(xyz) - 1]]))
        return cls(origin, plan_id, float(start_unix_s), float(speed_m_s), band_m, xyz[keep])

    def times_s(self) -> np.ndarray:
        """The vehicle time [s] at each pose (the path flown at speed_m_s from start_unix_s)."""
        steps = np.linalg.norm(np.diff(self.poses_enu_m, axis=0), axis=1)
        return self.start_unix_s + np.concatenate([[0.0], np.cumsum(steps)]) / self.speed_m_s


@dataclass(frozen=True)
class Digest:
    origin: str
    held: dict[str, list[list[int]]]

    def to_json(self) -> dict:
        return {"v": TEAM_VERSION, "kind": "digest", "origin": self.origin, "held": self.held}


Message = TeamFrame | PeerPlan | Digest
_KINDS = {"frame": {"v", "kind", "origin", "seq", "frame", "pose"},
          "plan": {"v", "kind", "origin", "plan_id", "start_unix_s", "speed_m_s", "band_m", "poses"},
          "digest": {"v", "kind", "origin", "held"}}


def encode(message: Message) -> bytes:
    return json.dumps(message.to_json(), separators=(",", ":")).encode()


def _seq(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _Reject(DropReason.SCHEMA, f"{where} must be an integer, got {type(value).__name__}")
    if not 0 <= value < 2**63:
        raise _Reject(DropReason.OUT_OF_RANGE, f"{where} = {value} is negative or too large"[:120])
    return value


def _list(value: Any, where: str, most: int) -> list:
    if not isinstance(value, list):
        raise _Reject(DropReason.SCHEMA, f"{where} must be a list, got {type(value).__name__}")
    if len(value) > most:
        raise _Reject(DropReason.OUT_OF_RANGE, f"{where} has {len(value)} entries (at most {most})")
    return value


def _origin(value: Any, where: str = "origin") -> str:
    text = _text(value, where)
    if not text:
        raise _Reject(DropReason.SCHEMA, f"{where} is empty")
    return text


def _frame(doc: dict) -> TeamFrame:
    frame = parse_frame(json.dumps({"version": 1, "frame": doc["frame"]}).encode())
    if isinstance(frame, Rejected):
        raise _Reject(frame.reason, frame.detail)
    p = _keys(doc["pose"], "pose", _POSE_KEYS)
    pose = Pose(**{k: _number(p[k], f"pose.{k}", -1e9, 1e12) for k in Pose.__dataclass_fields__})
    return TeamFrame(_origin(doc["origin"]), _seq(doc["seq"], "seq"), frame, pose)


def _plan(doc: dict) -> PeerPlan:
    band = _list(doc["band_m"], "band_m", 2)
    if len(band) != 2:
        raise _Reject(DropReason.SCHEMA, "band_m must be [min, max]")
    lo, hi = (_number(b, "band_m", 0.0, 1e5) for b in band)
    poses = [[_number(x, f"poses[{k}]", -1e7, 1e7) for x in _list(p, f"poses[{k}]", 3)]
             for k, p in enumerate(_list(doc["poses"], "poses", MAX_PLAN_POSES))]
    if len(poses) < 2 or any(len(p) != 3 for p in poses):
        raise _Reject(DropReason.SCHEMA, "poses must be at least two [east, north, up] triples")
    return PeerPlan(_origin(doc["origin"]), _seq(doc["plan_id"], "plan_id"),
                    _number(doc["start_unix_s"], "start_unix_s", 0.0, 1e11),
                    _number(doc["speed_m_s"], "speed_m_s", 0.1, 1000.0), (lo, hi), np.array(poses, dtype=float))


def _digest(doc: dict) -> Digest:
    held = doc["held"]
    if not isinstance(held, dict):
        raise _Reject(DropReason.SCHEMA, "held must be an object")
    if len(held) > MAX_ORIGINS:
        raise _Reject(DropReason.OUT_OF_RANGE, f"held names {len(held)} origins (at most {MAX_ORIGINS})")
    out = {}
    for origin, runs in held.items():
        parsed = []
        for run in _list(runs, "held runs", MAX_RANGES_PER_ORIGIN):
            if len(_list(run, "held run", 2)) != 2:
                raise _Reject(DropReason.SCHEMA, "a held run must be [first, last]")
            parsed.append([_seq(run[0], "held run"), _seq(run[1], "held run")])
        out[_origin(origin, "held origin")] = parsed
    return Digest(_origin(doc["origin"]), out)


def parse_message(data: bytes) -> Message | Rejected:
    """One team datagram's JSON (its tag already checked) -> a message, or why it is rejected. Never raises."""
    try:
        doc = _load_json(data, MAX_TEAM_DATAGRAM_BYTES)
        if not isinstance(doc, dict) or doc.get("v") != TEAM_VERSION or isinstance(doc.get("v"), bool):
            raise _Reject(DropReason.WRONG_VERSION, f"not a version {TEAM_VERSION} team message")
        kind = doc.get("kind")
        if kind not in _KINDS:
            raise _Reject(DropReason.SCHEMA, f"unknown kind {str(kind)[:40]!r}")
        _keys(doc, kind, _KINDS[kind])
        return {"frame": _frame, "plan": _plan, "digest": _digest}[kind](doc)
    except _Reject as rej:
        return rej.rejected
    except (TypeError, ValueError, OverflowError) as err:  # e.g. a pose value math cannot take
        return Rejected(DropReason.SCHEMA, f"{type(err).__name__}: {str(err)[:80]}")
