"""One benchmark trial: one planner on one seeded scenario, measured, and scored by the common evaluator.

`run_trial` is a pure function of its `TrialSpec` (apart from timing), so it can run in this
process, in a process pool or on a Dask worker with the same result. With an iteration count
alone as the planning limit every figure but the timings is deterministic.

The planning time and the anytime checkpoints run on one of two clocks: `wall` (time.monotonic, what
a flight gets) or `cpu` (this process's CPU time, time.process_time: what one dedicated core would
give, which keeps the figures honest on a machine other work shares).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tigris_companion.bench import ia_tigris, iros2022, memory
from tigris_companion.geometry import arc_length_m
from tigris_companion.planning.evaluate import evaluate, evaluate_frames, evaluate_path
from tigris_companion.planning.lawnmower import lawnmower_path
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import COVERAGE_PATHS
from tigris_companion.planning.planners import SEARCH_FLAGS, TREE_SEARCHES
from tigris_companion.planning.problem import Problem
from tigris_companion.planning.tigris import TreeSearch

PROTOCOLS = {iros2022.NAME: iros2022, ia_tigris.NAME: ia_tigris}
CLOCKS = {"wall": time.monotonic, "cpu": time.process_time}
WARM_UP_ITERATIONS = 2  # compiles (or loads) the numba kernels before the clock starts

RESULT_FIELDS = (
    "seed", "n_centroids", "group", "planner", "near_loop", "evaluator", "time_limit_s", "iterations_limit", "reward",
    "reward_pieces", "reward_frames", "internal_reward",
    "length_m", "iterations", "tree_size", "clock", "planning_time_s", "wall_time_s", "cpu_time_s", "iterations_per_s",
    "nodes_per_s", "peak_memory_mb",
)


@dataclass(frozen=True)
class TrialSpec:
    protocol: str
    seed: int  # the scenario's seed, also the planner's
    planner: str
    limit: PlanningLimit
    checkpoints: tuple[float, ...]  # anytime checkpoints, in seconds (in iterations for an iteration count alone)
    clock: str = "wall"  # the clock of the planning time and the checkpoints: "wall" or "cpu"
    near_loop: str = "paper"  # the tree searches' planner.near_loop (planning/tigris.py)
    evaluator: str = "pieces"  # what `reward` and the anytime rewards are: "pieces" or "frames" (planning/evaluate.py)


@dataclass(frozen=True)
class TrialResult:
    row: dict  # one results.csv row (RESULT_FIELDS); reward_pieces and reward_frames hold both evaluators
    anytime: tuple[tuple[float, float], ...]  # (checkpoint, best path's reward then, under spec.evaluator)


def warmed_search(problem: Problem, planner: str, seed: int, near_loop: str | None = None) -> TreeSearch:
    """A new search of `planner` (planners.SEARCH_FLAGS) seeded `seed`, after a WARM_UP_ITERATIONS
    run of the same search seeded `seed + 1`: the kernels are compiled (or loaded) before a clock starts."""
    informed, edge_reward = SEARCH_FLAGS[planner]
    TreeSearch(problem, informed, edge_reward, np.random.default_rng(seed + 1), near_loop=near_loop).run(
        PlanningLimit(iterations=WARM_UP_ITERATIONS))
    return TreeSearch(problem, informed, edge_reward, np.random.default_rng(seed), near_loop=near_loop)


def run_trial(spec: TrialSpec) -> TrialResult:
    """Plan scenario `spec.seed` with `spec.planner`; the anytime best paths are scored after the search."""
    memory.reset_peak()
    scenario = PROTOCOLS[spec.protocol].scenario(spec.seed)
    problem = Problem.from_mission(scenario.mission())
    clock = CLOCKS[spec.clock]
    tree_based = spec.planner in TREE_SEARCHES
    if not tree_based and spec.planner not in COVERAGE_PATHS:
        raise ValueError(f"unknown planner {spec.planner!r}")
    wall0, cpu0 = time.monotonic(), time.process_time()
    if tree_based:
        search = warmed_search(problem, spec.planner, spec.seed, spec.near_loop)
        wall0, cpu0 = time.monotonic(), time.process_time()
        result = search.run(spec.limit, clock=clock, checkpoints=spec.checkpoints)
        wall_s, cpu_s = time.monotonic() - wall0, time.process_time() - cpu0
        tree = result.tree
        poses = tree.dense_path(result.best_node)
        scored = {result.best_node: evaluate(problem, poses, spec.evaluator)}
        anytime = []
        for at, node in result.best_at:
            if node not in scored:
                scored[node] = evaluate(problem, tree.dense_path(node), spec.evaluator)
            anytime.append((float(at), scored[node]))
        iterations, tree_size, planning_s = result.iterations, tree.size, result.elapsed_s
        internal = float(tree.reward[result.best_node])
    else:
        t0 = clock()
        poses, _ = COVERAGE_PATHS[spec.planner](problem)
        planning_s = clock() - t0
        wall_s, cpu_s = time.monotonic() - wall0, time.process_time() - cpu0
        iterations = tree_size = 0
    pieces, frames = evaluate_path(problem, poses), evaluate_frames(problem, poses)
    reward = pieces if spec.evaluator == "pieces" else frames
    if not tree_based:
        internal = pieces  # the lawnmower has no estimate of its own
        anytime = [(float(at), reward) for at in spec.checkpoints]
    row = {
        "seed": spec.seed,
        "n_centroids": scenario.n_centroids,
        "group": PROTOCOLS[spec.protocol].group_of(scenario.n_centroids),
        "planner": spec.planner,
        "near_loop": spec.near_loop if tree_based else "",
        "evaluator": spec.evaluator,
        "time_limit_s": "" if spec.limit.time_s is None else spec.limit.time_s,
        "iterations_limit": "" if spec.limit.iterations is None else spec.limit.iterations,
        "reward": reward,
        "reward_pieces": pieces,
        "reward_frames": frames,
        "internal_reward": internal,
        "length_m": float(arc_length_m(poses)[-1]),
        "iterations": iterations,
        "tree_size": tree_size,
        "clock": spec.clock,
        "planning_time_s": planning_s,
        "wall_time_s": wall_s,
        "cpu_time_s": cpu_s,
        "iterations_per_s": iterations / planning_s if tree_based and planning_s > 0 else "",
        "nodes_per_s": tree_size / planning_s if tree_based and planning_s > 0 else "",
        "peak_memory_mb": memory.peak_mb(),
    }
    return TrialResult(row, tuple(anytime))


def warm_up(spec: TrialSpec) -> None:
    """Compile (or load) every planner kernel in this process, into the on-disk cache.

    Run once (in a process of its own) before spawning workers, so that they load the kernels
    instead of each compiling them: a compile costs about 15 s and 200 MB of peak memory, which
    would show in the trials' peak-memory figures.
    """
    warm_kernels(Problem.from_mission(PROTOCOLS[spec.protocol].scenario(spec.seed).mission()), spec.seed, spec.near_loop)


def warm_kernels(problem: Problem, seed: int = 0, near_loop: str = "paper") -> None:
    """Compile (or load) the tree search's, the coverage patterns' and the evaluators' kernels on `problem`."""
    TreeSearch(problem, True, True, np.random.default_rng(seed), near_loop=near_loop).run(
        PlanningLimit(iterations=WARM_UP_ITERATIONS))
    poses = lawnmower_path(problem)[0]
    evaluate_path(problem, poses)
    evaluate_frames(problem, poses)


def spec_key(spec: TrialSpec) -> tuple[int, str]:
    return spec.seed, spec.planner
