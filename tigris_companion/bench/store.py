"""A bench's output folder: bench.json (what was asked), results.csv and anytime.csv, appended per trial.

`ResultStore` is the folder logic, shared with `campaign` (closed_loop/campaign_store.py).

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


def read_rows(path: Path, fields: tuple[str, ...]) -> list[dict]:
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


def write_rows(path: Path, fields: tuple[str, ...], rows: list[dict]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=fields, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


class ResultStore:
    """Results of one run in `folder`, keyed by (seed, planner): what is done, and appending what arrives.

    A subclass names its files, its columns and the manifest keys that must match to resume.
    """

    kind = "bench"
    manifest_name, results_name, curve_name = "bench.json", "results.csv", "anytime.csv"
    result_fields, curve_fields, manifest_keys = RESULT_FIELDS, ANYTIME_FIELDS, MANIFEST_KEYS

    def __init__(self, folder: Path, manifest: dict):
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)
        self.manifest_path = folder / self.manifest_name
        self.results_path = folder / self.results_name
        self.curve_path = folder / self.curve_name
        if self.manifest_path.exists():
            try:
                old = json.loads(self.manifest_path.read_text(encoding="utf-8"))
            except (json.JSONDecodeError, UnicodeDecodeError) as err:
                raise BenchStoreError(folder, f"{self.manifest_name} is not readable JSON ({err}); choose another --out") from None
            diff = [k for k in self.manifest_keys if old.get(k) != manifest.get(k)]
            if diff:
                raise BenchStoreError(folder, f"holds a {self.kind} with other settings ("
                                      + ", ".join(f"{k}: {old.get(k)!r} here, {manifest.get(k)!r} asked" for k in diff)
                                      + "); choose another --out")
        self.manifest_path.write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
        results = read_rows(self.results_path, self.result_fields)
        self.done = {(int(r["seed"]), r["planner"]) for r in results}
        curve = [r for r in read_rows(self.curve_path, self.curve_fields) if (int(r["seed"]), r["planner"]) in self.done]
        # Rewrite both so that a torn line or orphan curve rows never stay in the files.
        write_rows(self.results_path, self.result_fields, results)
        write_rows(self.curve_path, self.curve_fields, curve)

    def append_rows(self, row: dict, curve: list[dict]) -> None:
        """One finished trial: its curve rows first, then its results row (which marks it done)."""
        with open(self.curve_path, "a", newline="", encoding="utf-8") as f:
            csv.DictWriter(f, fieldnames=self.curve_fields, lineterminator="\n").writerows(curve)
        with open(self.results_path, "a", newline="", encoding="utf-8") as f:
            csv.DictWriter(f, fieldnames=self.result_fields, lineterminator="\n").writerow(row)
        self.done.add((int(row["seed"]), row["planner"]))


class BenchStore(ResultStore):
    """A bench's results.csv and anytime.csv."""

    def append(self, result: TrialResult) -> None:
        row = result.row
        self.append_rows(row, [{"seed": row["seed"], "planner": row["planner"], "at": at, "reward": r}
                               for at, r in result.anytime])


def load_results(folder: Path) -> list[dict]:
    """results.csv as dicts with numbers parsed (empty cells become NaN)."""
    rows = read_rows(folder / "results.csv", RESULT_FIELDS)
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
            for r in read_rows(folder / "anytime.csv", ANYTIME_FIELDS)]
