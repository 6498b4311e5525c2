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

Snapshots are pruned: the newest `keep_snapshots` (3 by default), plus the one that was newest
when each plan was saved (hard-linked as `belief-NNNNNN.plan.npz`, which needs no space).

A full disk does not end the flight. A write that fails with an OSError (ENOSPC, EIO, ...)
makes the store *degraded*: nothing is raised, what was to be written is kept in memory (every
log line, up to `MAX_PENDING_LINES`; the newest snapshot and budget; up to `MAX_PENDING_FILES`
plans and missions), a torn log line is cut back off, and no temporary file is left. Writing
is retried at most every `retry_s` and catches up, in order, when space returns. While
degraded, a returned observation seq is held in memory only. `degraded` says so and
`health_changes()` returns each change once (a short text for STATUSTEXT); both also go to the
log. Creating a run on a full disk (ENOSPC, EDQUOT, EIO, EROFS) starts it degraded; other
errors there (a data_dir that is a file, no permission) are a RunStoreError.
"""

from __future__ import annotations

import errno
import io
import json
import logging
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
KEEP_SNAPSHOTS = 3
RETRY_S = 10.0  # while degraded, try the disk again at most this often [clock s]
MAX_PENDING_LINES = 100_000  # per log, kept in memory while the disk is full (the oldest go first)
MAX_PENDING_FILES = 5  # plans, and missions, kept in memory while the disk is full
STATUSTEXT_CHARS = 50
_DEGRADING_AT_START = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EROFS})
_SNAPSHOT = re.compile(r"^belief-(\d{6,})\.npz$")
_ANY_SNAPSHOT = re.compile(r"^belief-(\d{6,})(?:\.plan)?\.npz$")
log = logging.getLogger(__name__)
_NUMBERED = re.compile(r"^(?:plan|mission)-(\d{4,})\.")


class RunStoreError(TigrisError):
    """The run directory cannot be written, or a restored run does not fit the mission."""

    exit_code = ExitCode.FAILURE


def _dumps(doc: dict) -> bytes:
    return (json.dumps(doc, separators=(",", ":")) + "\n").encode()


def _missing_dirs(directory: Path) -> list[Path]:
    """``directory`` and those of its parents that do not exist yet, innermost first."""
    missing = []
    while directory != directory.parent and not directory.exists():
        missing.append(directory)
        directory = directory.parent
    return missing


def _remove_empty(directories: list[Path]) -> None:
    """Remove each of ``directories`` that exists and is empty, in order."""
    for d in directories:
        try:
            d.rmdir()
        except OSError:
            pass


class _JsonLines:
    """An append-only JSON-lines file; `flush` returns once the lines are on disk, or raises OSError
    with the file cut back to its last whole line and the lines still pending (bounded)."""

    def __init__(self, path: Path):
        self.path = path
        self.records = _read_lines(path, truncate_torn=True)
        self.pending: list[bytes] = []
        self.dropped = 0  # lines dropped from memory because the disk stayed full too long
        self._fd: int | None = None

    def append(self, docs: Iterable[dict]) -> None:
        self.pending.extend(_dumps(d) for d in docs)
        if len(self.pending) > MAX_PENDING_LINES:
            self.dropped += len(self.pending) - MAX_PENDING_LINES
            del self.pending[:-MAX_PENDING_LINES]

    def flush(self) -> None:
        if not self.pending:
            return
        if self._fd is None:
            new = not self.path.exists()
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
            if new:
                fsync_dir(self.path.parent)
        good_size = os.fstat(self._fd).st_size
        data = memoryview(b"".join(self.pending))
        try:
            while data:
                data = data[os.write(self._fd, data):]
            os.fsync(self._fd)
        except OSError:
            try:
                os.ftruncate(self._fd, good_size)  # no torn line for the next append to follow
            except OSError:
                pass
            raise
        self.pending.clear()

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


@dataclass(frozen=True)
class HealthChange:
    """The store became degraded (a write failed) or caught up again."""

    degraded: bool
    text: str  # at most STATUSTEXT_CHARS characters, for a STATUSTEXT
    detail: str  # for the log and the event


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
    team_ledger: dict | None = None  # the frames of the team (team/ledger.py) folded into that snapshot
    belief_log_odds: np.ndarray | None = None  # its folded state (BeliefGrid.fold); None: from its probabilities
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
        belief.set_log_odds(self.belief_log_odds)
        return True


class RunStore:
    """Writer of one run directory (see the module docstring). Not thread-safe."""

    def __init__(self, run_dir: Path, *, clock: Callable[[], float] = time.time,
                 keep_snapshots: int | None = KEEP_SNAPSHOTS, retry_s: float = RETRY_S):
        self.run_dir = Path(run_dir)
        self.clock = clock  # wall clock [Unix s] for timestamps and retry pacing only
        self.keep_snapshots = keep_snapshots  # None: keep every snapshot; N: the newest N (+ one per plan)
        self.retry_s = retry_s
        self._deferred: dict[str, Callable[[], None]] = {}  # writes not yet on disk, in order
        self._degraded_since: float | None = None
        self._degraded_detail = ""
        self._next_retry_s = 0.0
        self._changes: list[HealthChange] = []
        self._dropped_files = 0
        self._summary: bytes | None = None  # what finish() was given, once it has been called
        try:
            self._make_dirs()
        except OSError as err:
            if err.errno not in _DEGRADING_AT_START:
                raise
            self._degrade(err, "creating the run directory")
            self._deferred["dirs"] = self._make_dirs
        self._observations = _JsonLines(self.run_dir / "observations.jsonl")
        self._events = _JsonLines(self.run_dir / "events.jsonl")
        obs = self._observations.records
        self.next_observation_seq = (obs[-1]["seq"] + 1) if obs else 0
        self._event_count = len(self._events.records)
        self._snapshot = max(self._numbers(self.run_dir / "belief", _ANY_SNAPSHOT), default=0)
        self._plan = max(self._numbers(self.run_dir / "plans", _NUMBERED), default=0)
        self._mission = max(self._numbers(self.run_dir / "missions", _NUMBERED), default=0)
        self._observations.records = []  # only needed for the seq; restore() rereads
        self._events.records = []

    def _make_dirs(self) -> None:
        for sub in ("belief", "plans", "missions"):
            (self.run_dir / sub).mkdir(parents=True, exist_ok=True)
            for debris in (self.run_dir / sub).glob(".*.tmp"):  # a write_atomic cut short by a crash
                debris.unlink(missing_ok=True)

    # --- degraded persistence ---------------------------------------------------------------

    @property
    def degraded(self) -> bool:
        """True while something written is held in memory only (the disk is full or failing)."""
        return self._degraded_since is not None

    def health_changes(self) -> list[HealthChange]:
        """Every change of `degraded` since the last call (the supervisor announces them)."""
        changes, self._changes = self._changes, []
        return changes

    def _degrade(self, err: OSError, what: str) -> None:
        name = errno.errorcode.get(err.errno, "error") if err.errno else type(err).__name__
        if self._degraded_since is None:
            self._degraded_since = self.clock()
            self._degraded_detail = f"{what}: {err.strerror or err}"
            text = f"DISK {name}: logging in memory, flying on"[:STATUSTEXT_CHARS]
            self._changes.append(HealthChange(True, text, f"{self.run_dir}: persistence degraded ({self._degraded_detail})"))
            log.warning("%s: persistence degraded, %s: %s; kept in memory, retried every %g s",
                        self.run_dir, what, err.strerror or err, self.retry_s)
        self._next_retry_s = self.clock() + self.retry_s

    def _write(self, key: str, write: Callable[[], None]) -> None:
        """Do `write` now (after anything deferred), or defer it (the newest write of a key wins)."""
        self._deferred.pop(key, None)
        self._deferred[key] = write
        self.catch_up()

    def catch_up(self, force: bool = False) -> bool:
        """Write what is held in memory; True when nothing is left. While degraded, tries at most every `retry_s`."""
        if self.degraded and not force and self.clock() < self._next_retry_s:
            return False
        what = "the logs"
        try:
            while self._deferred:
                what = next(iter(self._deferred))
                self._deferred[what]()
                del self._deferred[what]
            what = "the logs"
            self._observations.flush()
            self._events.flush()
        except OSError as err:
            self._degrade(err, f"writing {what}")
            return False
        if self.degraded:
            self._recover()
        return True

    def _recover(self) -> None:
        lost = self._observations.dropped + self._events.dropped + self._dropped_files
        seconds = self.clock() - self._degraded_since
        self._degraded_since = None
        text = f"disk OK again: caught up after {seconds:.0f} s"[:STATUSTEXT_CHARS]
        detail = f"{self.run_dir}: persistence restored after {seconds:.0f} s ({lost} records lost)"
        self._changes.append(HealthChange(False, text, detail))
        log.warning("%s", detail)
        self.event("persistence_restored", degraded_s=round(seconds, 1), cause=self._degraded_detail,
                   lines_dropped=self._observations.dropped + self._events.dropped, files_dropped=self._dropped_files)

    def _bounded_files(self, prefix: str) -> None:
        keys = [k for k in self._deferred if k.startswith(prefix)]
        for key in keys[:-MAX_PENDING_FILES]:
            del self._deferred[key]
            self._dropped_files += 1

    # --- opening ----------------------------------------------------------------------------

    @classmethod
    def create(cls, data_dir: Path, meta: dict, *, clock: Callable[[], float] = time.time,
               keep_snapshots: int | None = KEEP_SNAPSHOTS) -> "RunStore":
        """A new run directory under `data_dir`, named by the UTC start time, made current.

        On a full disk the run starts degraded (see the module docstring) and is written later.
        """
        data_dir = Path(data_dir)
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(clock()))
        run_id, k = stamp, 1
        missing = _missing_dirs(data_dir)
        try:
            while (data_dir / run_id).exists():
                k += 1
                run_id = f"{stamp}-{k}"
            store = cls(data_dir / run_id, clock=clock, keep_snapshots=keep_snapshots)
        except OSError as err:
            _remove_empty([data_dir / run_id / sub for sub in ("belief", "plans", "missions")]
                          + [data_dir / run_id] + missing)  # nothing half-made is left behind
            raise RunStoreError(f"{data_dir}: cannot create a run directory: {err.strerror}") from None
        run = _dumps({"format": FORMAT, "version": 1, "run_id": run_id, "created_unix_s": clock(), **meta})
        store._write("run.json", lambda: write_atomic(store.run_dir / "run.json", run))
        store._write(CURRENT, lambda: write_atomic(data_dir / CURRENT, _dumps({"run_id": run_id})))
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
                         keep_snapshots: int | None = KEEP_SNAPSHOTS) -> tuple["RunStore", Restored | None]:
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
        """Append records (e.g. PosedFrame.to_json()) with new seqs; returns once they are on disk (or, degraded, in memory)."""
        seqs = list(range(self.next_observation_seq, self.next_observation_seq + len(records)))
        if records:
            self._observations.append({"seq": s, "unix_s": self.clock(), **r} for s, r in zip(seqs, records))
            self.next_observation_seq += len(records)
            self.catch_up()
        return seqs

    def append_observation(self, record: dict) -> int:
        """Append one record; the returned seq is acknowledged (on disk unless `degraded`)."""
        return self.append_observations([record])[0]

    def event(self, kind: str, **fields) -> None:
        """Append one event to events.jsonl (fsynced)."""
        self._events.append([{"n": self._event_count, "unix_s": self.clock(), "event": kind, **fields}])
        self._event_count += 1
        self.catch_up()

    def save_belief(self, belief: BeliefGrid, *, applied_through_seq: int, budget_used_m: float,
                    team_ledger: dict | None = None) -> Path:
        """Snapshot the belief after folding in every observation up to `applied_through_seq` (with a team,
        the ledger of the team's frames folded in)."""
        self._snapshot += 1
        buf = io.BytesIO()
        np.savez(buf, prob=belief.prob, geometry=json.dumps(belief.geometry.to_json()),
                 applied_through_seq=applied_through_seq, budget_used_m=budget_used_m, unix_s=self.clock(),
                 team_ledger=json.dumps(team_ledger), log_odds=belief.log_odds)
        path = self.run_dir / "belief" / f"belief-{self._snapshot:06d}.npz"
        data = buf.getvalue()

        def write() -> None:
            write_atomic(path, data)
            self._prune_snapshots()

        self._write("belief", write)  # only the newest snapshot is worth keeping in memory
        return path

    def _prune_snapshots(self) -> None:
        if self.keep_snapshots is None:
            return
        for n in sorted(self._numbers(self.run_dir / "belief", _SNAPSHOT))[:-max(self.keep_snapshots, 1)]:
            (self.run_dir / "belief" / f"belief-{n:06d}.npz").unlink(missing_ok=True)

    def _pin_newest_snapshot(self) -> None:
        """Keep the newest snapshot on disk past pruning (a hard link: no data written)."""
        newest = max(self._numbers(self.run_dir / "belief", _SNAPSHOT), default=None)
        if newest is None:
            return
        pinned = self.run_dir / "belief" / f"belief-{newest:06d}.plan.npz"
        if not pinned.exists():
            os.link(self.run_dir / "belief" / f"belief-{newest:06d}.npz", pinned)
            fsync_dir(pinned.parent)

    def record_budget(self, used_m: float) -> None:
        """The distance flown so far [m] (atomic; call as often as losing the difference matters)."""
        data = _dumps({"budget_used_m": used_m, "unix_s": self.clock()})
        self._write("budget", lambda: write_atomic(self.run_dir / "budget.json", data))

    def save_plan(self, doc: dict) -> Path:
        """Write a plan (the plan.json object) as plans/plan-NNNN.json; the newest snapshot is kept with it."""
        self._plan += 1
        path = self.run_dir / "plans" / f"plan-{self._plan:04d}.json"
        data = (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode()

        def write() -> None:
            write_atomic(path, data)
            self._pin_newest_snapshot()

        self._write(f"plan-{self._plan:04d}", write)
        self._bounded_files("plan-")
        return path

    def save_mission(self, items: list[MissionItem], *, kind: str, home: tuple[float, float, float],
                     cruise_speed_m_s: float, verified: bool, note: str = "") -> Path:
        """Write an uploaded mission as missions/mission-NNNN.plan (+ .items.json); returns the .plan path.

        `verified`: the vehicle was verified to hold it (ACK ACCEPTED and an identical read-back);
        it then becomes the mission `restore()` returns. `home` is (lat_deg, lon_deg, alt_amsl_m).
        """
        self._mission += 1
        number = self._mission
        stem = self.run_dir / "missions" / f"mission-{number:04d}"
        plan_path = stem.with_suffix(".plan")
        items_path = stem.with_suffix(".items.json")
        plan_text = qgc_plan_text(items, kind=kind, home=home, cruise_speed_m_s=cruise_speed_m_s).encode()
        items_doc = _dumps({"kind": kind, "home": list(home), "verified": verified, "note": note,
                            "items": [asdict(i) for i in items]})
        pointer = _dumps({"mission": number, "plan": plan_path.name, "items": items_path.name, "unix_s": self.clock()})

        def write() -> None:
            write_atomic(plan_path, plan_text)
            write_atomic(items_path, items_doc)
            if verified:
                write_atomic(self.run_dir / "verified_mission.json", pointer)

        self._write(f"mission-{number:04d}", write)
        self._bounded_files("mission-")
        return plan_path

    def save_autopilot_limits(self, doc: dict) -> Path:
        """Write the autopilot's limits as read over MAVLink (autopilot/limits.py) as autopilot_limits.json."""
        path = self.run_dir / "autopilot_limits.json"
        write_atomic(path, _dumps({"unix_s": self.clock(), **doc}))
        return path

    def finish(self, summary: dict) -> None:
        """Mark the run finished (it will not be resumed) and clear the current-run pointer.

        On a full disk finished.json waits in memory like any write, but the pointer is removed at
        once (an unlink needs no space), so that a finished run is not resumed; if it is still not
        written at `close()`, the summary goes to the journal instead (`finished_on_disk`).
        """
        data = _dumps({"unix_s": self.clock(), **summary})
        self._summary = data

        def write() -> None:
            write_atomic(self.run_dir / "finished.json", data)
            current = self.run_dir.parent / CURRENT
            try:
                ours = json.loads(current.read_text()).get("run_id") == self.run_dir.name
            except (OSError, ValueError, AttributeError):
                ours = False
            if ours:
                current.unlink()
                fsync_dir(self.run_dir.parent)

        self._write("finished", write)
        if "finished" in self._deferred and not self.catch_up(force=True):  # the end is worth one more try
            self._release_current()

    @property
    def finished_on_disk(self) -> bool:
        """`finish()` was called and finished.json is written."""
        return self._summary is not None and "finished" not in self._deferred

    def _release_current(self) -> None:
        """Remove `<data_dir>/current.json` if it names this run (no space needed); quiet if it cannot."""
        current = self.run_dir.parent / CURRENT
        try:
            if json.loads(current.read_text()).get("run_id") == self.run_dir.name:
                current.unlink()
        except (OSError, ValueError, AttributeError):
            pass

    def close(self) -> None:
        """Write what is still held in memory, if the disk lets us (never raises for a full disk).

        A finished run whose finished.json still cannot be written leaves its summary in the
        journal, as one JSON line on one ERROR line.
        """
        if not self.catch_up(force=True):
            log.error("%s: closing with writes still in memory only (%s)", self.run_dir, self._degraded_detail)
            if self._summary is not None and "finished" in self._deferred:
                log.error("%s: the run ended but finished.json could not be written (%s); the events written before "
                          "are in events.jsonl; the run's summary, as finished.json would hold it: %s",
                          self.run_dir, self._degraded_detail, self._summary.decode().strip())
        self._observations.close()
        self._events.close()

    def __enter__(self) -> "RunStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- reading ----------------------------------------------------------------------------

    @staticmethod
    def _numbers(directory: Path, pattern: re.Pattern) -> list[int]:
        if not directory.is_dir():
            return []
        return [int(m.group(1)) for p in directory.iterdir() if (m := pattern.match(p.name))]

    def _latest_snapshot(self) -> tuple[int, dict | None]:
        for n in sorted(set(self._numbers(self.run_dir / "belief", _ANY_SNAPSHOT)), reverse=True):
            name = f"belief-{n:06d}.npz"
            if not (self.run_dir / "belief" / name).exists():
                name = f"belief-{n:06d}.plan.npz"  # pruned, but kept for a plan
            try:
                with np.load(self.run_dir / "belief" / name) as z:
                    return n, {"prob": z["prob"].copy(), "geometry": json.loads(str(z["geometry"])),
                               "applied_through_seq": int(z["applied_through_seq"]),
                               "budget_used_m": float(z["budget_used_m"]),
                               "team_ledger": json.loads(str(z["team_ledger"])) if "team_ledger" in z else None,
                               "log_odds": z["log_odds"].copy() if "log_odds" in z else None}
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
        observations = [r for r in _read_lines(self.run_dir / "observations.jsonl")
                        if isinstance(r, dict) and isinstance(r.get("seq"), int) and r["seq"] > applied]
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
            team_ledger=snap["team_ledger"] if snap else None,
            belief_log_odds=snap["log_odds"] if snap else None,
            plans=self._plan,
            missions=self._mission,
            events=self._event_count,
        )
