"""Plan rewards (piece evaluator) against the brute force of brute_force.py: frames every metre from the camera corners."""

from __future__ import annotations

import functools

import pytest

from tests.planning.brute_force import brute_force_reward
from tigris_companion.bench import iros2022
from tigris_companion.planning.evaluate import evaluate_path
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import run_planner
from tigris_companion.planning.problem import Problem


@functools.cache
def scenario_problem(seed: int) -> Problem:
    return Problem.from_mission(iros2022.scenario(seed).mission())


@pytest.mark.slow
@pytest.mark.parametrize("planner, iterations, scenario", [
    ("tigris", 150, 4), ("tigris", 50, 9),
    ("rig-tree", 150, 4), ("rig-tree", 150, 8), ("rig-tree", 150, 9),
    # every lawnmower path starts in a turn; on 6 and 25 a start-footprint cell left unswept cost -0.4 / -0.6 %
    ("lawnmower", 0, 4), ("lawnmower", 0, 6), ("lawnmower", 0, 25),
])
def test_plan_rewards_agree_with_brute_force_frames_every_metre(planner, iterations, scenario):
    """Within 0.3 %: the sweep's chords and level trapezoids against true poses every metre."""
    problem = scenario_problem(scenario)
    plan = run_planner(problem, planner, seed=scenario, limit=PlanningLimit(iterations=iterations or 1))  # the lawnmower: no search
    assert plan.length_m > 0.8 * problem.budget_m  # a full-length plan, so turns and pieces are many
    reference = brute_force_reward(problem, plan.poses_enu, problem.mission.eval_piece_m)
    assert plan.reward == pytest.approx(reference, rel=3e-3)
    assert plan.reward == evaluate_path(problem, plan.poses_enu)
