"""Benchmark: does keeping the tree between replans (IA-TIGRIS's re-rooting) give better replans?

For each seed: plan the default mission with TIGRIS, fly `--flown-m` of it (the belief takes the
optimistic measurements of that stretch), then replan from there with the remaining budget,
once from a fresh tree and once from the old tree re-rooted, at each time limit. Both are
scored by the common evaluator. Run: python -m tigris_companion.bench.reuse_bench
"""

from __future__ import annotations

import argparse

import numpy as np

from tigris_companion.config import load_mission
from tigris_companion.geometry import arc_length_m
from tigris_companion.planning.evaluate import pieces
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import run_planner
from tigris_companion.planning.problem import Problem
from tigris_companion.planning.tree import Tree


def belief_after(problem: Problem, flown: np.ndarray):
    """The belief after flying `flown` (dense poses) with optimistic measurements."""
    tree = Tree(problem)
    node = 0
    for piece in pieces(flown, problem.mission.eval_piece_m):
        node = tree.add_edge(node, piece, 0.0, edge_reward=True)
    belief = problem.belief.copy()
    cells = np.flatnonzero(belief.inside)
    belief.prob[cells] = tree.belief(node, cells)
    return belief


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--first-s", type=float, default=3.0, help="time limit of the first plan [s]")
    ap.add_argument("--flown-m", type=float, default=1000.0)
    ap.add_argument("--limits", default="0.5,1,2", help="replanning time limits [s]")
    args = ap.parse_args(argv)
    mission = load_mission()
    limits = [float(x) for x in args.limits.split(",")]
    rows = {lim: [] for lim in limits}
    kept_counts = []
    for seed in range(args.seeds):
        problem = Problem.from_mission(mission)
        first = run_planner(problem, "tigris", seed=seed, limit=PlanningLimit(args.first_s))
        s = arc_length_m(first.poses_enu)
        k = int(np.searchsorted(s, args.flown_m))
        belief = belief_after(problem, first.poses_enu[: k + 1])
        replan = Problem.from_mission(mission, start=first.poses_enu[k], belief=belief, budget_m=problem.budget_m - s[k])
        for lim in limits:
            fresh = run_planner(replan, "tigris", seed=1000 + seed, limit=PlanningLimit(lim))
            reused = run_planner(replan, "tigris", seed=1000 + seed, limit=PlanningLimit(lim), reuse=first)
            rows[lim].append((fresh.reward, reused.reward, fresh.iterations, reused.iterations))
            kept_counts.append(reused.reused_nodes)
        print(f"seed {seed}: first plan {first.reward:.1f} ({first.tree_size} nodes); replans " + ", ".join(
            f"{lim:g}s fresh {rows[lim][-1][0]:.1f} reused {rows[lim][-1][1]:.1f}" for lim in limits), flush=True)
    print(f"\nnodes kept by re-rooting: median {np.median(kept_counts):.0f} (min {min(kept_counts)}, max {max(kept_counts)})")
    print("| limit [s] | fresh reward | reused reward | reused - fresh | reused better | iterations fresh / reused |")
    print("|---|---|---|---|---|---|")
    for lim in limits:
        a = np.array(rows[lim])
        d = a[:, 1] - a[:, 0]
        print(f"| {lim:g} | {a[:, 0].mean():.1f} +/- {a[:, 0].std(ddof=1):.1f} | {a[:, 1].mean():.1f} +/- {a[:, 1].std(ddof=1):.1f} "
              f"| {d.mean():+.1f} ({100 * d.mean() / a[:, 0].mean():+.1f} %) | {int((d > 0).sum())}/{len(d)} "
              f"| {a[:, 2].mean():.0f} / {a[:, 3].mean():.0f} |")


if __name__ == "__main__":
    main()
