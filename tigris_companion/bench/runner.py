"""Run a bench: every planner on the same seeded scenarios, resumable, on any executor, then the report."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from tigris_companion.bench import execute, report
from tigris_companion.bench.store import BenchStore, load_anytime, load_results
from tigris_companion.bench.trial import PROTOCOLS, TrialResult, TrialSpec, spec_key
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.progress import trial_bar

ANYTIME_POINTS_PER_LIMIT = 20  # checkpoints for an iteration count alone: every iterations/20
DEFAULT_PLANNING_LIMIT = PlanningLimit(time_s=5.0)  # the iros2022 protocol's (the paper's Table I)


@dataclass(frozen=True)
class BenchConfig:
    protocol: str
    trials: int
    first_seed: int
    planners: tuple[str, ...]
    limit: PlanningLimit
    anytime_step_s: float
    out: Path
    jobs: int = 1
    cluster: str | None = None
    cluster_timeout_s: float = 30.0
    clock: str = "wall"  # "wall" or "cpu" (see trial.py)
    near_loop: str = "paper"  # the tree searches' near loop (planning/tigris.py)
    evaluator: str = "pieces"  # what `reward` and the anytime curve are (planning/evaluate.py)

    def checkpoints(self) -> tuple[float, ...]:
        """In iterations for an iteration count alone (every iterations/20), else every anytime_step_s up to the time."""
        time_s, iterations = self.limit.time_s, self.limit.iterations
        if self.limit.counts_iterations:
            step = max(1, iterations // ANYTIME_POINTS_PER_LIMIT)
            return tuple(float(k) for k in range(step, iterations + 1, step))
        n = int(np.floor(time_s / self.anytime_step_s + 1e-9))
        points = [round(k * self.anytime_step_s, 6) for k in range(1, n + 1)]
        if not points or points[-1] < time_s - 1e-9:
            points.append(float(time_s))
        return tuple(points)

    def manifest(self) -> dict:
        return {"protocol": self.protocol, "time_limit_s": self.limit.time_s, "iterations": self.limit.iterations,
                "checkpoints": list(self.checkpoints()), "clock": self.clock, "near_loop": self.near_loop,
                "evaluator": self.evaluator, "first_seed": self.first_seed, "trials": self.trials,
                "planners": list(self.planners)}

    def specs(self) -> list[TrialSpec]:
        cps = self.checkpoints()
        return [TrialSpec(self.protocol, seed, planner, self.limit, cps, self.clock, self.near_loop, self.evaluator)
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
    per_trial_s = cfg.limit.time_s or 0.0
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
    clock = "" if cfg.limit.time_s is None else f" ({cfg.clock} clock)"
    title = f"{cfg.protocol}: reward at {cfg.limit}{clock} of planning, near loop {cfg.near_loop}"
    table = cfg.out / "table.md"
    groups = PROTOCOLS[cfg.protocol].GROUPS
    table.write_text(report.table_md(rows, planners, title, anytime, groups, cfg.evaluator), encoding="utf-8")
    plot = cfg.out / "anytime.png"
    report.anytime_png(plot, anytime, rows, planners, "iterations" if cfg.limit.counts_iterations else "s", title)
    return BenchSummary(ran, skipped, table, plot)
