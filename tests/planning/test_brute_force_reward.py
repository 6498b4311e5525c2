"""Plan rewards (piece evaluator) against the brute force of brute_force.py: frames every metre from the camera corners."""

from __future__ import annotations

import pytest

from tests.planning.brute_force import brute_force_reward
from tigris_companion.bench import iros2022
from tigris_companion.planning.evaluate import evaluate_path
from tigris_companion.planning.plan import run_planner
from tigris_companion.planning.problem import Problem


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
