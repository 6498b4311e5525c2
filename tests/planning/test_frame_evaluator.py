"""The frame evaluator: a property of the path alone, and equal to the brute force of brute_force.py."""

from __future__ import annotations

import numpy as np
import pytest

from tests.planning.brute_force import brute_force_frames, resample
from tigris_companion.bench import iros2022
from tigris_companion.planning.evaluate import FRAME_RATE_HZ, evaluate, evaluate_frames, evaluate_path
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import run_planner
from tigris_companion.planning.problem import Problem


@pytest.fixture(scope="module")
def problem():
    return Problem.from_mission(iros2022.scenario(4).mission())


def _straight(problem: Problem, length_m: float, step_m: float) -> np.ndarray:
    x0, y0, up, yaw = problem.start
    s = np.linspace(0.0, length_m, int(round(length_m / step_m)) + 1)
    return np.column_stack([x0 + s * np.cos(yaw), y0 + s * np.sin(yaw), np.full_like(s, up), np.full_like(s, yaw)])


def test_a_straight_scores_the_same_however_it_is_cut(problem):
    """The issue's case: 1000 m as one piece or as twenty 50 m pieces. The piece evaluator's figure
    depends on the cut (cells seen from two pieces count twice); the frame evaluator's does not."""
    coarse, fine = _straight(problem, 1000.0, 1000.0), _straight(problem, 1000.0, 10.0)
    assert evaluate_frames(problem, coarse) == pytest.approx(evaluate_frames(problem, fine), rel=1e-12)
    assert evaluate_path(problem, fine, piece_m=50.0) > 1.2 * evaluate_path(problem, fine, piece_m=1000.0)


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["tigris", "rig-tree", "lawnmower"])
def test_plans_score_as_the_brute_force_camera_sees_them(problem, planner):
    plan = run_planner(problem, planner, seed=4, limit=PlanningLimit(iterations=60))
    reference = brute_force_frames(problem, plan.poses_enu, FRAME_RATE_HZ)
    assert plan.frame_reward == pytest.approx(reference, rel=1e-9)
    # the same path given as poses every 2 m instead of the planner's: nearly the same frames (the 2 m
    # polyline cuts the 10 m one's corners on arcs, so its arc length, and the frames' places, shift a little)
    assert evaluate(problem, resample(plan.poses_enu, 2.0), "frames") == pytest.approx(plan.frame_reward, rel=1e-3)


def test_more_frames_see_more_but_with_diminishing_returns(problem):
    """Each frame is one more look: 4 frames/s earn more than 2, less than twice as much."""
    poses = _straight(problem, 2000.0, 10.0)
    two, four = evaluate_frames(problem, poses, 2.0), evaluate_frames(problem, poses, 4.0)
    assert two < four < 2 * two


def test_an_unknown_evaluator_is_named():
    with pytest.raises(ValueError, match="unknown evaluator 'camera'"):
        evaluate(None, np.zeros((2, 4)), "camera")
