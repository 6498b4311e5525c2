"""Benchmark: the three planners on one mission file (the default mission unless given), a few seeds.

Run: python -m tigris_companion.bench.default_mission [--mission M] [--seeds 5] [--planning-time 5]
Prints each seed's common-evaluator reward, iterations and tree size, then mean +/- SD.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from tigris_companion.config import load_mission
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import PLANNERS, run_planner
from tigris_companion.planning.problem import Problem


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", type=Path)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--planning-time", type=float, default=5.0)
    args = ap.parse_args(argv)
    problem = Problem.from_mission(load_mission(args.mission))
    rewards: dict[str, list[float]] = {p: [] for p in PLANNERS}
    for seed in range(args.seeds):
        cells = []
        for planner in PLANNERS:
            plan = run_planner(problem, planner, seed=seed, limit=PlanningLimit(args.planning_time))
            rewards[planner].append(plan.reward)
            cells.append(f"{planner} {plan.reward:.1f} ({plan.iterations} it, {plan.tree_size} nodes)")
        print(f"seed {seed}: " + ", ".join(cells), flush=True)
    for planner, values in rewards.items():
        v = np.array(values)
        print(f"{planner:10s} {v.mean():7.1f} +/- {v.std(ddof=1) if len(v) > 1 else 0.0:5.1f}")


if __name__ == "__main__":
    main()
