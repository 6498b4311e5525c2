"""Run a bench: every planner on the same seeded scenarios, resumable, on any executor, then the report."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from tigris_companion.bench import execute, report
from tigris_companion.bench.store import BenchStore, load_anytime, load_results
from tigris_companion.bench.trial import PROTOCOLS, TrialResult, TrialSpec, spec_key
from tigris_companion.progress import trial_bar

ANYTIME_POINTS_PER_LIMIT = 20  # checkpoints in iteration mode: every iterations/20


@dataclass(frozen=True)
class BenchConfig:
    protocol: str
    trials: int
    first_seed: int
    planners: tuple[str, ...]
    time_limit_s: float | None
    iterations: int | None
    anytime_step_s: float
    out: Path
    jobs: int = 1
    cluster: str | None = None
    cluster_timeout_s: float = 30.0
    clock: str = "wall"  # "wall" or "cpu" (see trial.py)
    near_loop: str = "paper"  # the tree searches' near loop (planning/tigris.py)
    evaluator: str = "pieces"  # what `reward` and the anytime curve are (planning/evaluate.py)

    def checkpoints(self) -> tuple[float, ...]:
        if self.iterations is not None:
            step = max(1, self.iterations // ANYTIME_POINTS_PER_LIMIT)
            return tuple(float(k) for k in range(step, self.iterations + 1, step))
        n = int(np.floor(self.time_limit_s / self.anytime_step_s + 1e-9))
        points = [round(k * self.anytime_step_s, 6) for k in range(1, n + 1)]
        if not points or points[-1] < self.time_limit_s - 1e-9:
            points.append(float(self.time_limit_s))
        return tuple(points)

    def manifest(self) -> dict:
        return {"protocol": self.protocol, "time_limit_s": self.time_limit_s, "iterations": self.iterations,
                "checkpoints": list(self.checkpoints()), "clock": self.clock, "near_loop": self.near_loop,
                "evaluator": self.evaluator, "first_seed": self.first_seed, "trials": self.trials,
                "planners": list(self.planners)}

    def specs(self) -> list[TrialSpec]:
        cps = self.checkpoints()
        return [TrialSpec(self.protocol, seed, planner, self.time_limit_s, self.iterations, cps, self.clock, self.near_loop,
                          self.evaluator)
                for seed in range(self.first_seed, self.first_seed + self.trials) for planner in self.planners]


@dataclass(frozen=True)
class BenchSummary:
    ran: int
    skipped: int  # already in results.csv
    table_path: Path
    plot_path: Path


def run_bench(cfg: BenchConfig, show_progress: bool | None = None,
              on_result: Callable[[TrialResult], None] | None = None) -> BenchSummary:
    """Run the trials not yet in `cfg.out`/results.csv, then write table.md and anytime.png."""
    store = BenchStore(cfg.out, cfg.manifest())
    specs = cfg.specs()
    todo = [s for s in specs if spec_key(s) not in store.done]
    # Slow planners first, so that the pool is not left waiting on one long trial at the end.
    todo.sort(key=lambda s: (s.planner == "lawnmower", s.seed))
    per_trial_s = cfg.time_limit_s or 0.0
    with trial_bar(len(specs), len(specs) - len(todo), f"bench {cfg.protocol}", show_progress,
                   f"{per_trial_s:g} s/trial" if per_trial_s else None) as bar:
        def consume(result: TrialResult) -> None:
            store.append(result)
            if on_result is not None:
                on_result(result)
            bar.update(1)

        execute.drain(execute.run_all(todo, cfg.jobs, cfg.cluster, cfg.cluster_timeout_s), consume)
    return write_report(cfg, ran=len(todo), skipped=len(specs) - len(todo))


def write_report(cfg: BenchConfig, ran: int = 0, skipped: int = 0) -> BenchSummary:
    rows = load_results(cfg.out)
    planners = [p for p in cfg.planners if any(r["planner"] == p for r in rows)]
    anytime = load_anytime(cfg.out)
    limit = f"{cfg.time_limit_s:g} s ({cfg.clock} clock)" if cfg.iterations is None else f"{cfg.iterations} iterations"
    title = f"{cfg.protocol}: reward at {limit} of planning, near loop {cfg.near_loop}"
    table = cfg.out / "table.md"
    groups = PROTOCOLS[cfg.protocol].GROUPS
    table.write_text(report.table_md(rows, planners, title, anytime, groups, cfg.evaluator), encoding="utf-8")
    plot = cfg.out / "anytime.png"
    report.anytime_png(plot, anytime, rows, planners, "s" if cfg.iterations is None else "iterations", title)
    return BenchSummary(ran, skipped, table, plot)
