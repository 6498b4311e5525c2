"""Which of TIGRIS's two ingredients earns its lead: informed sampling, edge rewards, or both.

    python -m tigris_companion.bench.ablation --max-centroids 3 --trials 200 --planning-time 5 --jobs 2 [--clock cpu]
        [--variants rig-tree tigris] [--sigma-m 200 300] [--background 1e-6]

Runs the tree search with each of the four (sampler, reward rule) combinations on the iros2022
scenarios with at most `--max-centroids` centroids among seeds 0..trials-1, and prints the mean
common-evaluator reward of each, relative to RIG-tree (uniform sampling, node rewards). TIGRIS is
(informed, edge); RIG-tree is (uniform, node). `--sigma-m` and `--background` replace the
protocol's prior choices (same centroid counts, positions and peaks), to see how the gap depends
on them.
"""

from __future__ import annotations

import argparse
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from tigris_companion.bench import iros2022
from tigris_companion.bench.trial import CLOCKS, warmed_search
from tigris_companion.planning.evaluate import evaluate_path
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.planners import SEARCH_FLAGS
from tigris_companion.planning.problem import Problem


def _one(args: tuple[int, str, float, str, tuple[float, float], float]) -> tuple[int, str, float, int]:
    seed, variant, planning_time_s, clock, sigma_m, background = args
    problem = Problem.from_mission(iros2022.scenario(seed, sigma_m=sigma_m, background=background).mission())
    result = warmed_search(problem, variant, seed).run(PlanningLimit(planning_time_s), clock=CLOCKS[clock])
    return seed, variant, evaluate_path(problem, result.tree.dense_path(result.best_node)), result.iterations


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--max-centroids", type=int, default=3)
    parser.add_argument("--planning-time", type=float, default=5.0)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="cpu")
    parser.add_argument("--variants", nargs="+", choices=list(SEARCH_FLAGS), default=list(SEARCH_FLAGS))
    parser.add_argument("--sigma-m", type=float, nargs=2, default=iros2022.SIGMA_M, metavar=("LO", "HI"))
    parser.add_argument("--background", type=float, default=iros2022.BACKGROUND)
    args = parser.parse_args(argv)
    variants = ["rig-tree"] + [v for v in args.variants if v != "rig-tree"]  # the baseline is always run
    seeds = [s for s in range(args.trials) if iros2022.draw_gaussians(s)[1] <= args.max_centroids]
    sigma_m = tuple(args.sigma_m)
    work = [(s, v, args.planning_time, args.clock, sigma_m, args.background) for s in seeds for v in variants]
    with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        out = list(pool.map(_one, work))
    reward = {(s, v): r for s, v, r, _ in out}
    iters = {(s, v): i for s, v, _, i in out}
    base = np.array([reward[(s, "rig-tree")] for s in seeds])
    print(f"{len(seeds)} scenarios with <= {args.max_centroids} centroids, {args.planning_time:g} s ({args.clock} clock) each, "
          f"sigma {sigma_m[0]:g}-{sigma_m[1]:g} m, background {args.background:g}")
    print("| variant | mean reward | vs RIG-tree | scenarios won vs RIG-tree | mean iterations |")
    print("|---|---|---|---|---|")
    for v in variants:
        r = np.array([reward[(s, v)] for s in seeds])
        it = np.mean([iters[(s, v)] for s in seeds])
        print(f"| {v} | {r.mean():.2f} | {100 * (r.mean() / base.mean() - 1):+.1f} % | {int(np.sum(r > base))} / {len(seeds)} | {it:.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
