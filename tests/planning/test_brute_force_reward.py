"""Plan rewards against an evaluator written from the paper's definitions alone (numpy, no compiled code).

The brute force re-implements the piece evaluator's model (paper, "Estimating Edge Rewards"): the
path is cut into pieces of `eval_piece_m`; the start pose's frame is scored first; along each
piece the camera takes a frame every metre (the footprint projected from the four image corners
at the pose's own yaw and height), each cell keeps its minimum range over the piece, and gets one
update at that range unless the piece's end frame sees it; the end frame then updates its cells
at their ranges from the end pose. Updates are the optimistic measurement of equation (3).
"""

from __future__ import annotations

import numpy as np
import pytest

from tigris_companion.belief.camera import in_convex
from tigris_companion.belief.reward import optimistic_look
from tigris_companion.bench import iros2022
from tigris_companion.planning.evaluate import arc_length_m, evaluate_path, pieces
from tigris_companion.planning.plan import run_planner
from tigris_companion.planning.problem import Problem


def _resample_every_metre(poses: np.ndarray) -> np.ndarray:
    """Poses at every metre of arc length (and the last pose), interpolated linearly (yaw unwrapped)."""
    s = arc_length_m(poses)
    at = np.append(np.arange(0.0, s[-1], 1.0), s[-1])
    yaw = np.unwrap(poses[:, 3])
    return np.column_stack([np.interp(at, s, poses[:, k]) for k in range(3)] + [np.interp(at, s, yaw)])


def _frame(problem: Problem, pose: np.ndarray) -> dict[int, float]:
    """{cell: slant range} of one level frame: cell centres inside the corner polygon and the cutoff."""
    g = problem.belief.geometry
    cutoff = problem.sensor.cutoff_m
    # The image's corners on the ground, not cut at the cutoff (which would shave the disc's edge).
    corners = problem.camera.footprint_en_m(pose[0], pose[1], pose[2], pose[3], cutoff_m=1e6)
    (lo_e, lo_n), (hi_e, hi_n) = corners.min(axis=0), corners.max(axis=0)
    sw_e, sw_n = g.south_west_en_m
    cols = np.arange(max(int((lo_e - sw_e) // g.cell_size_m) - 1, 0), min(int((hi_e - sw_e) // g.cell_size_m) + 2, g.shape[1]))
    rows = np.arange(max(int((lo_n - sw_n) // g.cell_size_m) - 1, 0), min(int((hi_n - sw_n) // g.cell_size_m) + 2, g.shape[0]))
    jj, ii = np.meshgrid(cols, rows)
    east, north = sw_e + (jj.ravel() + 0.5) * g.cell_size_m, sw_n + (ii.ravel() + 0.5) * g.cell_size_m
    idx = ii.ravel() * g.shape[1] + jj.ravel()
    rng = np.sqrt((east - pose[0]) ** 2 + (north - pose[1]) ** 2 + pose[2] ** 2)
    ok = in_convex(corners, east, north) & (rng <= cutoff) & problem.belief.inside.ravel()[idx]
    return dict(zip(idx[ok].tolist(), rng[ok].tolist()))


def _look(problem: Problem, belief: np.ndarray, seen: dict[int, float]) -> float:
    if not seen:
        return 0.0
    cells = np.fromiter(seen, dtype=np.int64)
    ranges = np.array([seen[c] for c in cells.tolist()])
    after, reward = optimistic_look(belief[cells], problem.sensor.tpr(ranges), problem.weights)
    belief[cells] = after
    return float(reward.sum())


def brute_force_reward(problem: Problem, poses: np.ndarray, piece_m: float) -> float:
    """The piece model, evaluated from frames every metre (module docstring).

    The path is cut where the evaluator cuts it (`pieces`: the cut is part of the model's
    definition, and the reward depends on it), then each piece is resampled every metre.
    """
    belief = problem.belief.prob.ravel().astype(float).copy()
    total = _look(problem, belief, _frame(problem, poses[0]))
    for piece in pieces(poses, piece_m):
        fine = _resample_every_metre(piece)
        end_frame = _frame(problem, fine[-1])
        swept: dict[int, float] = {}
        for pose in fine:
            for c, r in _frame(problem, pose).items():
                if r < swept.get(c, np.inf):
                    swept[c] = r
        total += _look(problem, belief, {c: r for c, r in swept.items() if c not in end_frame})
        total += _look(problem, belief, end_frame)
    return total


@pytest.fixture(scope="module")
def scenario_problem():
    return Problem.from_mission(iros2022.scenario(4).mission())


@pytest.mark.slow
@pytest.mark.parametrize("planner, iterations", [("tigris", 150), ("rig-tree", 150), ("lawnmower", 0)])
def test_plan_rewards_agree_with_brute_force_frames_every_metre(scenario_problem, planner, iterations):
    """Within 0.3 %: the sweep's chords and level trapezoids against true poses every metre."""
    problem = scenario_problem
    plan = run_planner(problem, planner, seed=4, iterations=iterations or None)
    assert plan.length_m > 0.8 * problem.budget_m  # a full-length plan, so turns and pieces are many
    reference = brute_force_reward(problem, plan.poses_enu, problem.mission.eval_piece_m)
    assert plan.reward == pytest.approx(reference, rel=3e-3)
    assert plan.reward == evaluate_path(problem, plan.poses_enu)
