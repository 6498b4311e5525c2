"""A bench's output folder: bench.json (what was asked), results.csv and anytime.csv, appended per trial.

Every finished trial is appended (and flushed) as soon as it arrives, anytime rows first and the
results row last, so an interrupted bench leaves at most one torn line. Opening the folder again
drops a torn last line and any anytime rows of a trial without a results row, and reports which
(seed, planner) pairs are done, so the bench resumes without redoing them.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from tigris_companion.bench.trial import RESULT_FIELDS, TrialResult
from tigris_companion.errors import ExitCode, TigrisError

ANYTIME_FIELDS = ("seed", "planner", "at", "reward")
MANIFEST_KEYS = ("protocol", "time_limit_s", "iterations", "checkpoints", "clock", "near_loop", "evaluator")  # must match to resume


class BenchStoreError(TigrisError):
    """The output folder holds a bench with other settings, or unreadable files."""

    exit_code = ExitCode.USAGE

    def __init__(self, folder: Path, message: str):
        self.folder = folder
        super().__init__(f"{folder}: {message}")


def _read_rows(path: Path, fields: tuple[str, ...]) -> list[dict]:
    """The complete rows of a CSV written by this module; a torn or foreign last line is dropped."""
    if not path.exists():
        return []
    with open(path, newline="", encoding="utf-8") as f:
        text = f.read()
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]  # torn by an interruption mid-write
    rows = list(csv.DictReader(lines))
    if lines and tuple(csv.reader(lines[:1]).__next__()) != fields:
        raise BenchStoreError(path.parent, f"{path.name} has unexpected columns")
    return [r for r in rows if None not in r and all(v is not None for v in r.values())]


def _write_rows(path: Path, fields: tuple[str, ...], rows: list[dict]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=fields, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


class BenchStore:
    """Results of one bench in `folder`: what is done, and appending what arrives."""

    def __init__(self, folder: Path, manifest: dict):
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)
        self.manifest_path = folder / "bench.json"
        self.results_path = folder / "results.csv"
        self.anytime_path = folder / "anytime.csv"
        if self.manifest_path.exists():
            old = json.loads(self.manifest_path.read_text(encoding="utf-8"))
            diff = [k for k in MANIFEST_KEYS if old.get(k) != manifest.get(k)]
            if diff:
                raise BenchStoreError(folder, "holds a bench with other settings ("
                                      + ", ".join(f"{k}: {old.get(k)!r} here, {manifest.get(k)!r} asked" for k in diff)
                                      + "); choose another --out")
        self.manifest_path.write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
        results = _read_rows(self.results_path, RESULT_FIELDS)
        self.done = {(int(r["seed"]), r["planner"]) for r in results}
        anytime = [r for r in _read_rows(self.anytime_path, ANYTIME_FIELDS) if (int(r["seed"]), r["planner"]) in self.done]
        # Rewrite both so that a torn line or orphan anytime rows never stay in the files.
        _write_rows(self.results_path, RESULT_FIELDS, results)
        _write_rows(self.anytime_path, ANYTIME_FIELDS, anytime)

    def append(self, result: TrialResult) -> None:
        row = result.row
        with open(self.anytime_path, "a", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=ANYTIME_FIELDS, lineterminator="\n")
            w.writerows({"seed": row["seed"], "planner": row["planner"], "at": at, "reward": r} for at, r in result.anytime)
        with open(self.results_path, "a", newline="", encoding="utf-8") as f:
            csv.DictWriter(f, fieldnames=RESULT_FIELDS, lineterminator="\n").writerow(row)
        self.done.add((int(row["seed"]), row["planner"]))


def load_results(folder: Path) -> list[dict]:
    """results.csv as dicts with numbers parsed (empty cells become NaN)."""
    rows = _read_rows(folder / "results.csv", RESULT_FIELDS)
    out = []
    for r in rows:
        parsed = {}
        for k, v in r.items():
            if k in ("planner", "group", "clock", "near_loop", "evaluator"):
                parsed[k] = v
            elif k in ("seed", "n_centroids", "iterations", "tree_size"):
                parsed[k] = int(v)
            else:
                parsed[k] = float(v) if v != "" else math.nan
        out.append(parsed)
    return out


def load_anytime(folder: Path) -> list[dict]:
    return [{"seed": int(r["seed"]), "planner": r["planner"], "at": float(r["at"]), "reward": float(r["reward"])}
            for r in _read_rows(folder / "anytime.csv", ANYTIME_FIELDS)]
