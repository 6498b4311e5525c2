"""Run a planner on a problem and describe the result as a `Plan` (the `plan.json` contents).

The schema is docs/plan-file.md. Planners: `tigris`, `rig-tree`, `lawnmower`, `survey`.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from tigris_companion.angles import wrap_pi
from tigris_companion.atomic import write_atomic
from tigris_companion.plan_format import PLAN_FORMAT, PLAN_VERSION
from tigris_companion.geometry import arc_length_m
from tigris_companion.planning.evaluate import evaluate_frames, evaluate_path
from tigris_companion.planning.lawnmower import lawnmower_path
from tigris_companion.planning.limit import PlanningLimit, mission_planning_limit
from tigris_companion.planning.planners import PLANNERS, TREE_SEARCHES
from tigris_companion.planning.problem import Problem
from tigris_companion.planning.reuse import reroot
from tigris_companion.planning.survey import survey_path
from tigris_companion.planning.tigris import SearchResult, TreeSearch

COVERAGE_PATHS = {"lawnmower": lawnmower_path, "survey": survey_path}  # planners.COVERAGE_PATTERNS: no search


@dataclass
class Plan:
    planner: str
    seed: int
    limit: PlanningLimit  # what the planner was given
    iterations: int
    tree_size: int
    planning_time_s: float
    budget_m: float
    poses_enu: np.ndarray  # (N, 4) dense poses
    nodes_enu: np.ndarray  # (M, 4) the planner's own vertices
    reward: float
    internal_reward: float  # the planner's own estimate (tree planners); equals `reward` for a coverage pattern
    anytime: list[tuple[float, int, float]] = field(default_factory=list)
    reused_nodes: int = 0  # nodes of the previous plan's tree it started from
    search: SearchResult | None = field(default=None, repr=False, compare=False)  # tree planners only
    frame_reward: float | None = None  # the frame evaluator's (planning/evaluate.py): the figure the service logs

    @property
    def length_m(self) -> float:
        return float(arc_length_m(self.poses_enu)[-1])


def run_planner(problem: Problem, planner: str, *, seed: int, limit: PlanningLimit | None = None,
                clock: Callable[[], float] = time.monotonic, progress: Callable[[float], None] | None = None,
                reuse: Plan | None = None) -> Plan:
    """Plan with `planner` within `limit` (None: the mission's planner limit); score the path with both
    evaluators (pieces: `reward`; frames: `frame_reward`).

    `reuse`: the previous plan of the same planner; its tree is re-rooted at this problem's
    start (`planning/reuse.py`) and grown on, when the start lies on its best path.
    """
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; choose one of {', '.join(PLANNERS)}")
    limit = mission_planning_limit(problem.mission) if limit is None else limit
    t0 = clock()
    if planner in COVERAGE_PATHS:
        poses, nodes = COVERAGE_PATHS[planner](problem)
        reward = evaluate_path(problem, poses)
        return Plan(planner, seed, limit, 0, 0, clock() - t0, problem.budget_m, poses, nodes, reward, reward,
                    frame_reward=evaluate_frames(problem, poses))
    flags = TREE_SEARCHES[planner]
    tree, kept = None, 0
    if reuse is not None and reuse.search is not None and reuse.planner == planner:
        tree, kept = reroot(reuse.search.tree, reuse.search.best_node, problem, flags.edge_reward)
    search = TreeSearch(problem, informed=flags.informed, edge_reward=flags.edge_reward, rng=np.random.default_rng(seed),
                        tree=tree)
    result: SearchResult = search.run(limit, clock=clock, progress=progress)
    tree = result.tree
    poses = tree.dense_path(result.best_node)
    nodes = tree.pose[tree.path_nodes(result.best_node)]
    elapsed = clock() - t0
    return Plan(planner, seed, limit, result.iterations, tree.size, elapsed,
                problem.budget_m, poses, nodes, evaluate_path(problem, poses), float(tree.reward[result.best_node]),
                result.anytime, kept, result, evaluate_frames(problem, poses))


def _resolved(problem: Problem) -> dict:
    m = problem.mission
    p = m.planner
    return {
        "vehicle": {
            "airspeed_m_s": m.vehicle.airspeed_m_s,
            "min_turn_radius_m": m.vehicle.min_turn_radius_m,
            "altitude_agl_m": {"min": m.vehicle.altitude_agl_m.min_m, "max": m.vehicle.altitude_agl_m.max_m},
            "max_climb_angle_deg": m.vehicle.max_climb_angle_deg,
        },
        "camera": m.camera.model_dump(),
        "sensor": m.sensor.model_dump(),
        "reward_weights": problem.weights.to_json(),
        "reward_objective": {"objective": problem.objective, "confirm_threshold": problem.confirm_threshold},
        "planner_params": {
            "extend_distance_m": p.extend_distance_m,
            "near_radius_m": p.near_radius_m,
            "prune_radius_m": p.prune_radius_m,
            "eval_piece_m": m.eval_piece_m,
            "viewpoint_v": p.viewpoint_v,
        },
    }


def plan_json(plan: Plan, problem: Problem, prior_file: str, mission_file: str | None) -> dict:
    """The `plan.json` object for a plan (see docs/plan-file.md)."""
    m = problem.mission
    origin = m.origin.geo()
    e, n, u, _ = plan.poses_enu.T
    lat, lon, _ = origin.to_geodetic(e, n, u)
    alt = m.origin.alt_amsl_m + u  # flat ground at the origin's altitude
    start = problem.start
    return {
        "format": PLAN_FORMAT,
        "version": PLAN_VERSION,
        "mission_name": m.name,
        "mission_file": mission_file,
        "mission_sha256": m.source_sha256,  # the operator's file: mission/upload take their limits from it
        "planner": plan.planner,
        "seed": plan.seed,
        "planning_limit": {"time_s": plan.limit.time_s, "iterations": plan.limit.iterations},
        "iterations": plan.iterations,
        "tree_size": plan.tree_size,
        "planning_time_s": round(plan.planning_time_s, 4),
        "budget_m": plan.budget_m,
        "length_m": round(plan.length_m, 3),
        "reward": plan.reward,
        "internal_reward": plan.internal_reward,
        "reused_nodes": plan.reused_nodes,
        "origin": m.origin.model_dump(),
        "area": {"polygon_en_m": problem.area_en_m.tolist(), "margin_m": m.area.margin_m},
        **_resolved(problem),
        "grid": {"prior_file": prior_file, **problem.belief.geometry.to_json()},
        "start": {"east_m": float(start[0]), "north_m": float(start[1]), "up_m": float(start[2]), "yaw_rad": float(start[3])},
        **({"wind_en_m_s": list(problem.wind_en_m_s)} if problem.wind_en_m_s != (0.0, 0.0) else {}),
        "path": {
            "spacing_m": problem.spacing_m,
            "poses_enu": np.round(plan.poses_enu, 4).tolist(),
            "geodetic": np.column_stack([np.round(lat, 8), np.round(lon, 8), np.round(alt, 3)]).tolist(),
            "nodes_enu": np.round(plan.nodes_enu, 4).tolist(),
        },
        "anytime": [{"elapsed_s": round(t, 4), "iteration": i, "internal_reward": r} for t, i, r in plan.anytime],
    }


def save_plan(plan: Plan, problem: Problem, out: Path, mission_file: str | None) -> Path:
    """Write `out` (plan.json) and the prior belief `.npy` next to it; returns the .npy path."""
    out.parent.mkdir(parents=True, exist_ok=True)
    prior_path = out.with_name(out.stem + ".prior.npy")
    problem.belief.save_npy(prior_path)
    doc = plan_json(plan, problem, prior_path.name, mission_file)
    write_atomic(out, (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode())
    return prior_path


def min_turn_radius_m(poses: np.ndarray) -> float:
    """The tightest turn radius [m] along dense poses: step length over heading change."""
    step = np.hypot(np.diff(poses[:, 0]), np.diff(poses[:, 1]))
    dyaw = np.abs(wrap_pi(np.diff(poses[:, 3])))
    turning = dyaw > 1e-9
    if not turning.any():
        return math.inf
    # For a circular arc, chord = 2 R sin(dyaw / 2).
    return float(np.min(step[turning] / (2 * np.sin(dyaw[turning] / 2))))
