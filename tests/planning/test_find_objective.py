"""The find objective (`reward.objective: find_probability`, belief/reward.py) in the tree search.

What a search team wants of it: a sighting not yet confirmed draws the plan back over it, close;
the plan's reward is a probability (the expected targets it confirms, at most the belief's mass);
and the paper's reward stays the default.
"""

from __future__ import annotations

import numpy as np
import pytest

from tigris_companion.bench import iros2022
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import run_planner
from tigris_companion.planning.planners import arm_mission
from tigris_companion.planning.problem import Problem

SIGHTING_EN_M = (600.0, -1100.0)  # 2.1 km from the start, 40 degrees right of its heading
ITERATIONS = 40


def _problem(mission, arm: str, sighting_p: float | None) -> Problem:
    problem = Problem.from_mission(arm_mission(mission, arm))
    if sighting_p is not None:
        problem.belief.prob[_cell(problem)] = sighting_p
    return problem


def _cell(problem: Problem) -> int:
    b = problem.belief
    return int(np.argmin(np.hypot(b.centres_east_m - SIGHTING_EN_M[0], b.centres_north_m - SIGHTING_EN_M[1])))


def _closest_look_m(problem: Problem, poses: np.ndarray) -> float:
    """The slant range [m] at which the path's footprint sweeps the sighting's cell (inf: never)."""
    seen = problem.coverage.edge(poses)
    frame = problem.coverage.frame(poses[-1])
    cell = _cell(problem)
    ranges = [seen.range_m[seen.cells == cell], frame.range_m[frame.cells == cell]]
    return float(min((r.min() for r in ranges if r.size), default=np.inf))


def test_the_paper_reward_stays_the_default(default_mission):
    """The mission files and the iros2022 benchmark keep the paper's entropy reward."""
    assert default_mission.reward.objective == "entropy"
    assert Problem.from_mission(default_mission).look_args.find is False
    assert iros2022.scenario(0).mission().reward.objective == "entropy"


def test_a_sighting_draws_the_find_plan_over_it_close(default_mission):
    """One detection has the cell at P = 0.6, short of the 0.9 that confirms: the find plan flies over it
    within the sensor's good range (TPR >= 0.85 there), a look worth more than most of the flight."""
    problem = _problem(default_mission, "tigris+find", 0.6)
    plan = run_planner(problem, "tigris", seed=0, limit=PlanningLimit(time_s=None, iterations=ITERATIONS))
    range_m = _closest_look_m(problem, plan.poses_enu)
    assert range_m <= 400.0, f"the plan sees the sighting at {range_m:.0f} m"
    assert float(problem.sensor.tpr(range_m)) >= 0.85


def test_the_find_reward_is_a_probability(default_mission):
    """The plan's reward is the expected number of targets it confirms: positive, and below the prior's
    mass in the cells its footprint sweeps."""
    problem = _problem(default_mission, "tigris+find", None)
    plan = run_planner(problem, "tigris", seed=1, limit=PlanningLimit(time_s=None, iterations=ITERATIONS))
    seen = problem.coverage.edge(plan.poses_enu)
    swept = np.union1d(seen.cells, problem.coverage.frame(plan.poses_enu[-1]).cells)
    assert 0 < plan.internal_reward <= problem.belief.prob[swept].sum() + 1e-12
    assert plan.internal_reward == pytest.approx(plan.reward, rel=0.05)  # the pieces evaluator, cut elsewhere
