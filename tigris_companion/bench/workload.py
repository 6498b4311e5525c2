"""Benchmark: CPU time of a fixed planner workload, the same trees on any code that plans the same.

Run: python -m tigris_companion.bench.workload [--planning-iterations 300] [--seeds 3 7 11] [--repeats 3]

Each planner grows its tree for a fixed iteration count on iros2022 scenarios, after a 2-iteration
warm-up (compiles or loads the kernels). With an iteration count the trees are deterministic, so
two commits can be compared on identical work: the tree size and best reward printed must agree.
Prints the fastest of `repeats` CPU times per planner and seed.
"""

from __future__ import annotations

import argparse
import time


from tigris_companion.bench import iros2022
from tigris_companion.bench.trial import warmed_search
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.planners import TREE_SEARCHES
from tigris_companion.planning.problem import Problem

PLANNERS = tuple(TREE_SEARCHES)


def cpu_time_s(problem: Problem, planner: str, seed: int, iterations: int) -> tuple[float, int, float]:
    """(CPU seconds, tree size, best internal reward) of one run of `iterations` iterations."""
    search = warmed_search(problem, planner, seed)
    t0 = time.process_time()
    result = search.run(PlanningLimit(iterations=iterations))
    return time.process_time() - t0, result.tree.size, float(result.tree.reward[result.best_node])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--planning-iterations", type=int, default=300)
    ap.add_argument("--seeds", type=int, nargs="+", default=[3, 7, 11])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--planners", nargs="+", default=list(PLANNERS), choices=PLANNERS)
    args = ap.parse_args(argv)
    for planner in args.planners:
        total_s = 0.0
        for seed in args.seeds:
            problem = Problem.from_mission(iros2022.scenario(seed).mission())
            runs = [cpu_time_s(problem, planner, seed, args.planning_iterations) for _ in range(args.repeats)]
            best_s = min(r[0] for r in runs)
            total_s += best_s
            _, size, reward = runs[0]
            print(f"{planner:8s} seed {seed:3d}: {best_s:6.3f} s CPU for {args.planning_iterations} iterations, "
                  f"{size} nodes, best reward {reward:.4f}", flush=True)
        print(f"{planner:8s} total {total_s:.3f} s CPU")


if __name__ == "__main__":
    main()
