"""One directory per flight, written so that a crash or a power cut loses nothing acknowledged.

Layout of `<data_dir>/<run_id>/` (docs/service.md, "Run directory"):

    run.json                 what the run is (mission, settings, start time), written once
    belief/belief-NNNNNN.npz belief snapshots: probabilities, grid geometry, the last observation
                             seq folded in, budget used; each written atomically (tmp, fsync, rename)
    budget.json              distance flown so far [m], rewritten atomically
    plans/plan-NNNN.json     every plan (docs/plan-file.md)
    missions/mission-NNNN.plan        every uploaded mission as a QGroundControl .plan
    missions/mission-NNNN.items.json  the same items exactly, for restoring
    verified_mission.json    which mission the vehicle was last verified to hold
    observations.jsonl       one JSON line per posed frame, fsynced before `append_observation`
                             returns: a returned seq is acknowledged
    events.jsonl             the event log, one JSON line per event
    finished.json            written by `finish()`; a finished run is not resumed

`<data_dir>/current.json` names the run in progress. After a crash `RunStore.resume_or_create`
reopens it and `restore()` returns the latest belief, the budget used, the last verified
mission and the observations acknowledged after the snapshot (to be re-applied in order).
A torn last line of a JSON-lines log (a crash mid-write) is cut off on reopening, and the
temporary files of atomic writes cut short are removed.
"""

from __future__ import annotations

import io
import json
import os
import re
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from tigris_companion.atomic import fsync_dir, write_atomic
from tigris_companion.autopilot.export import qgc_plan_text
from tigris_companion.autopilot.messages import MissionItem
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.errors import ExitCode, TigrisError

FORMAT = "tigris-companion/run"
CURRENT = "current.json"
_SNAPSHOT = re.compile(r"^belief-(\d{6,})\.npz$")
_NUMBERED = re.compile(r"^(?:plan|mission)-(\d{4,})\.")


class RunStoreError(TigrisError):
    """The run directory cannot be written, or a restored run does not fit the mission."""

    exit_code = ExitCode.FAILURE


def _dumps(doc: dict) -> bytes:
    return (json.dumps(doc, separators=(",", ":")) + "\n").encode()


class _JsonLines:
    """An append-only JSON-lines file; `append` returns once the lines are on disk."""

    def __init__(self, path: Path):
        self.path = path
        self.records = _read_lines(path, truncate_torn=True)
        new = not path.exists()
        self._f = open(path, "ab")
        if new:
            fsync_dir(path.parent)

    def append(self, docs: Iterable[dict]) -> None:
        self._f.write(b"".join(_dumps(d) for d in docs))
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()


def _read_lines(path: Path, truncate_torn: bool = False) -> list[dict]:
    """Every complete JSON line; a torn or unreadable tail is ignored (and cut off if asked)."""
    if not path.exists():
        return []
    data = path.read_bytes()
    records, good_end, pos = [], 0, 0
    while pos < len(data):
        nl = data.find(b"\n", pos)
        if nl < 0:
            break
        try:
            records.append(json.loads(data[pos:nl]))
        except (json.JSONDecodeError, UnicodeDecodeError):
            break  # a torn write: everything after it is unacknowledged
        pos = good_end = nl + 1
    if truncate_torn and good_end < len(data):
        with open(path, "r+b") as f:
            f.truncate(good_end)
            f.flush()
            os.fsync(f.fileno())
    return records


@dataclass
class Restored:
    """What a run directory holds after a crash, ready to carry on."""

    run_dir: Path
    belief_prob: np.ndarray | None  # flat probabilities of the latest snapshot (None: no snapshot yet)
    belief_geometry: dict | None  # GridGeometry.to_json() of that snapshot
    snapshot: int  # its number (0: none)
    applied_through_seq: int  # last observation seq folded into that snapshot (-1: none)
    budget_used_m: float
    verified_mission: list[MissionItem] | None
    verified_mission_file: Path | None
    observations: list[dict] = field(default_factory=list)  # acknowledged after the snapshot, seq order
    plans: int = 0
    missions: int = 0
    events: int = 0

    def apply_to(self, belief: BeliefGrid) -> bool:
        """Copy the snapshot's probabilities into `belief`; False if there is none.

        RunStoreError if the snapshot's grid is not this mission's grid.
        """
        if self.belief_prob is None:
            return False
        if self.belief_geometry != belief.geometry.to_json() or self.belief_prob.shape != belief.prob.shape:
            raise RunStoreError(f"{self.run_dir}: the saved belief grid {self.belief_geometry} does not match "
                                f"the mission's grid {belief.geometry.to_json()}")
        belief.prob[:] = np.where(belief.inside, self.belief_prob, 0.0)
        return True


class RunStore:
    """Writer of one run directory (see the module docstring). Not thread-safe."""

    def __init__(self, run_dir: Path, *, clock: Callable[[], float] = time.time, keep_snapshots: int | None = None):
        self.run_dir = Path(run_dir)
        self.clock = clock  # wall clock [Unix s] for timestamps only
        self.keep_snapshots = keep_snapshots  # None: keep every snapshot; N: only the newest N
        for sub in ("belief", "plans", "missions"):
            (self.run_dir / sub).mkdir(parents=True, exist_ok=True)
            for debris in (self.run_dir / sub).glob(".*.tmp"):  # a write_atomic cut short by a crash
                debris.unlink(missing_ok=True)
        self._observations = _JsonLines(self.run_dir / "observations.jsonl")
        self._events = _JsonLines(self.run_dir / "events.jsonl")
        obs = self._observations.records
        self.next_observation_seq = (obs[-1]["seq"] + 1) if obs else 0
        self._event_count = len(self._events.records)
        self._snapshot = max(self._numbers(self.run_dir / "belief", _SNAPSHOT), default=0)
        self._plan = max(self._numbers(self.run_dir / "plans", _NUMBERED), default=0)
        self._mission = max(self._numbers(self.run_dir / "missions", _NUMBERED), default=0)
        self._observations.records = []  # only needed for the seq; restore() rereads
        self._events.records = []

    # --- opening ----------------------------------------------------------------------------

    @classmethod
    def create(cls, data_dir: Path, meta: dict, *, clock: Callable[[], float] = time.time,
               keep_snapshots: int | None = None) -> "RunStore":
        """A new run directory under `data_dir`, named by the UTC start time, made current."""
        data_dir = Path(data_dir)
        try:
            data_dir.mkdir(parents=True, exist_ok=True)
            stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(clock()))
            run_id, k = stamp, 1
            while (data_dir / run_id).exists():
                k += 1
                run_id = f"{stamp}-{k}"
            (data_dir / run_id).mkdir()
            store = cls(data_dir / run_id, clock=clock, keep_snapshots=keep_snapshots)
            write_atomic(store.run_dir / "run.json", _dumps({"format": FORMAT, "version": 1, "run_id": run_id,
                                                            "created_unix_s": clock(), **meta}))
            write_atomic(data_dir / CURRENT, _dumps({"run_id": run_id}))
        except OSError as err:
            raise RunStoreError(f"{data_dir}: cannot create a run directory: {err.strerror}") from None
        return store

    @staticmethod
    def current_run(data_dir: Path) -> Path | None:
        """The unfinished run named by `<data_dir>/current.json`, if any."""
        try:
            run_id = json.loads((Path(data_dir) / CURRENT).read_text())["run_id"]
        except (OSError, ValueError, KeyError, TypeError):
            return None
        run_dir = Path(data_dir) / str(run_id)
        if not run_dir.is_dir() or (run_dir / "finished.json").exists() or "/" in str(run_id):
            return None
        return run_dir

    @classmethod
    def resume_or_create(cls, data_dir: Path, meta: dict, *, clock: Callable[[], float] = time.time,
                         keep_snapshots: int | None = None) -> tuple["RunStore", Restored | None]:
        """Reopen the unfinished current run (returning what it holds) or start a new one."""
        run_dir = cls.current_run(data_dir)
        if run_dir is None:
            return cls.create(data_dir, meta, clock=clock, keep_snapshots=keep_snapshots), None
        try:
            store = cls(run_dir, clock=clock, keep_snapshots=keep_snapshots)
        except OSError as err:
            raise RunStoreError(f"{run_dir}: cannot reopen: {err.strerror}") from None
        return store, store.restore()

    # --- writing ----------------------------------------------------------------------------

    def append_observations(self, records: list[dict]) -> list[int]:
        """Append records (e.g. PosedFrame.to_json()) with new seqs; returns once they are on disk."""
        seqs = list(range(self.next_observation_seq, self.next_observation_seq + len(records)))
        if records:
            self._observations.append({"seq": s, "unix_s": self.clock(), **r} for s, r in zip(seqs, records))
            self.next_observation_seq += len(records)
        return seqs

    def append_observation(self, record: dict) -> int:
        """Append one record; the returned seq is acknowledged (on disk)."""
        return self.append_observations([record])[0]

    def event(self, kind: str, **fields) -> None:
        """Append one event to events.jsonl (fsynced)."""
        self._events.append([{"n": self._event_count, "unix_s": self.clock(), "event": kind, **fields}])
        self._event_count += 1

    def save_belief(self, belief: BeliefGrid, *, applied_through_seq: int, budget_used_m: float) -> Path:
        """Snapshot the belief after folding in every observation up to `applied_through_seq`."""
        self._snapshot += 1
        buf = io.BytesIO()
        np.savez(buf, prob=belief.prob, geometry=json.dumps(belief.geometry.to_json()),
                 applied_through_seq=applied_through_seq, budget_used_m=budget_used_m, unix_s=self.clock())
        path = self.run_dir / "belief" / f"belief-{self._snapshot:06d}.npz"
        write_atomic(path, buf.getvalue())
        if self.keep_snapshots is not None:
            for n in sorted(self._numbers(self.run_dir / "belief", _SNAPSHOT))[:-max(self.keep_snapshots, 1)]:
                (self.run_dir / "belief" / f"belief-{n:06d}.npz").unlink(missing_ok=True)
        return path

    def record_budget(self, used_m: float) -> None:
        """The distance flown so far [m] (atomic; call as often as losing the difference matters)."""
        write_atomic(self.run_dir / "budget.json", _dumps({"budget_used_m": used_m, "unix_s": self.clock()}))

    def save_plan(self, doc: dict) -> Path:
        """Write a plan (the plan.json object) as plans/plan-NNNN.json."""
        self._plan += 1
        path = self.run_dir / "plans" / f"plan-{self._plan:04d}.json"
        write_atomic(path, (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode())
        return path

    def save_mission(self, items: list[MissionItem], *, kind: str, home: tuple[float, float, float],
                     cruise_speed_m_s: float, verified: bool, note: str = "") -> Path:
        """Write an uploaded mission as missions/mission-NNNN.plan (+ .items.json); returns the .plan path.

        `verified`: the vehicle was verified to hold it (ACK ACCEPTED and an identical read-back);
        it then becomes the mission `restore()` returns. `home` is (lat_deg, lon_deg, alt_amsl_m).
        """
        self._mission += 1
        stem = self.run_dir / "missions" / f"mission-{self._mission:04d}"
        plan_path = stem.with_suffix(".plan")
        write_atomic(plan_path, qgc_plan_text(items, kind=kind, home=home, cruise_speed_m_s=cruise_speed_m_s).encode())
        items_path = stem.with_suffix(".items.json")
        write_atomic(items_path, _dumps({"kind": kind, "home": list(home), "verified": verified, "note": note,
                                         "items": [asdict(i) for i in items]}))
        if verified:
            write_atomic(self.run_dir / "verified_mission.json",
                         _dumps({"mission": self._mission, "plan": plan_path.name, "items": items_path.name,
                                 "unix_s": self.clock()}))
        return plan_path

    def save_autopilot_limits(self, doc: dict) -> Path:
        """Write the autopilot's limits as read over MAVLink (autopilot/limits.py) as autopilot_limits.json."""
        path = self.run_dir / "autopilot_limits.json"
        write_atomic(path, _dumps({"unix_s": self.clock(), **doc}))
        return path

    def finish(self, summary: dict) -> None:
        """Mark the run finished (it will not be resumed) and clear the current-run pointer."""
        write_atomic(self.run_dir / "finished.json", _dumps({"unix_s": self.clock(), **summary}))
        current = self.run_dir.parent / CURRENT
        try:
            ours = json.loads(current.read_text()).get("run_id") == self.run_dir.name
        except (OSError, ValueError, AttributeError):
            ours = False
        if ours:
            current.unlink()
            fsync_dir(self.run_dir.parent)

    def close(self) -> None:
        self._observations.close()
        self._events.close()

    def __enter__(self) -> "RunStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- reading ----------------------------------------------------------------------------

    @staticmethod
    def _numbers(directory: Path, pattern: re.Pattern) -> list[int]:
        return [int(m.group(1)) for p in directory.iterdir() if (m := pattern.match(p.name))]

    def _latest_snapshot(self) -> tuple[int, dict | None]:
        for n in sorted(self._numbers(self.run_dir / "belief", _SNAPSHOT), reverse=True):
            try:
                with np.load(self.run_dir / "belief" / f"belief-{n:06d}.npz") as z:
                    return n, {"prob": z["prob"].copy(), "geometry": json.loads(str(z["geometry"])),
                               "applied_through_seq": int(z["applied_through_seq"]),
                               "budget_used_m": float(z["budget_used_m"])}
            except (OSError, ValueError, KeyError):
                continue  # unreadable (not expected: snapshots are renamed into place whole)
        return 0, None

    def restore(self) -> Restored:
        """The latest snapshot, the budget, the last verified mission, and observations after the snapshot."""
        n, snap = self._latest_snapshot()
        applied = snap["applied_through_seq"] if snap else -1
        budget = snap["budget_used_m"] if snap else 0.0
        try:
            budget = max(budget, float(json.loads((self.run_dir / "budget.json").read_text())["budget_used_m"]))
        except (OSError, ValueError, KeyError):
            pass
        items, items_file = None, None
        try:
            pointer = json.loads((self.run_dir / "verified_mission.json").read_text())
            doc = json.loads((self.run_dir / "missions" / pointer["items"]).read_text())
            items = [MissionItem(**i) for i in doc["items"]]
            items_file = self.run_dir / "missions" / pointer["plan"]
        except (OSError, ValueError, KeyError, TypeError):
            pass
        observations = [r for r in _read_lines(self.run_dir / "observations.jsonl") if r["seq"] > applied]
        return Restored(
            run_dir=self.run_dir,
            belief_prob=snap["prob"] if snap else None,
            belief_geometry=snap["geometry"] if snap else None,
            snapshot=n,
            applied_through_seq=applied,
            budget_used_m=budget,
            verified_mission=items,
            verified_mission_file=items_file,
            observations=observations,
            plans=self._plan,
            missions=self._mission,
            events=self._event_count,
        )
