"""Footprints with crab: edges flown in wind against frames every metre at the heading, and the calm-air limit.

In wind a pose's yaw is the heading (planning/trochoid.py): the camera looks along it while the ground
track runs at the crab angle to it. The brute force (tests/planning/brute_force.py) takes a frame at
every metre at the interpolated heading, so it needs no idea of crab; the sweep derives the crab
angle from each piece's course and the wind (belief/coverage.py, `_r2_seen_crabbed`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.planning.brute_force import brute_force_reward, frame, resample
from tests.planning.test_relief_coverage import _compare
from tests.terrain.dems import SLOPED, over, sampled
from tigris_companion.bench import iros2022
from tigris_companion.planning import trochoid
from tigris_companion.planning.evaluate import evaluate_path
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import run_planner
from tigris_companion.planning.problem import Problem

WIND_EN_M_S = (6.0, -8.0)  # 10 m/s, half the default mission's airspeed


def _reference(problem: Problem, poses: np.ndarray) -> dict[int, float]:
    best: dict[int, float] = {}
    for pose in resample(poses, 1.0):
        for c, r in frame(problem, pose).items():
            best[c] = min(r, best.get(c, math.inf))
    end = frame(problem, poses[-1])
    return {c: r for c, r in best.items() if c not in end}


@pytest.mark.parametrize("ground", ["flat", "ridge"])
def test_crabbed_edges_equal_frames_every_metre_at_the_heading(default_mission, ground):
    """Trochoid edges in a 10 m/s wind (crab up to 30 degrees): the cells seen within 1 %, 95 % of their
    ranges within 1 % (on flat ground the largest within 2 %), as the calm sweep meets the same reference."""
    mission = default_mission if ground == "flat" else over(default_mission, sampled(SLOPED[ground]))
    problem = Problem.from_mission(mission, wind_en_m_s=WIND_EN_M_S)
    re, rn = problem.wind_ratio_en
    rng = np.random.default_rng(4)
    pairs = []
    for _ in range(6):
        a = np.array([*rng.uniform(-1200, 1200, 2), 120.0, rng.uniform(-math.pi, math.pi)])
        b = np.array([*(a[:2] + rng.uniform(-700, 700, 2)), 120.0, rng.uniform(-math.pi, math.pi)])
        poses = trochoid.sample(a, b, problem.spacing_m, problem.dubins.turn_radius_m, re, rn)
        pairs.append((problem.coverage.edge(poses), _reference(problem, poses)))
    differ, p95, worst = _compare(pairs)
    # Over the ridge two of about 1400 cells, on the hillside some 220 m aside, come out 3 % and 18 % near:
    # the same pieces flown with no crab at all (the calm kernel) see them at those ranges too.
    assert differ <= 0.01 and p95 <= 0.01 and worst <= (0.02 if ground == "flat" else 0.2), (differ, p95, worst)
    calm = Problem.from_mission(mission)
    assert calm.coverage.edge(poses).cells.tolist() != pairs[-1][0].cells.tolist()  # the crab moved the footprint


@pytest.mark.slow
def test_plan_rewards_in_wind_agree_with_frames_every_metre():
    """TIGRIS in a 10 m/s wind on the paper's protocol (iros2022 scenario 4, half its budget): its reward
    within 1 % of the brute force, and the evaluator's equal to it."""
    mission = iros2022.scenario(4).mission()
    problem = Problem.from_mission(mission, budget_m=3000.0, wind_en_m_s=WIND_EN_M_S)
    plan = run_planner(problem, "tigris", seed=3, limit=PlanningLimit(iterations=40))
    assert plan.search.tree.cost_m[plan.search.best_node] > 0.9 * problem.budget_m  # air metres
    reference = brute_force_reward(problem, plan.poses_enu, problem.mission.eval_piece_m)
    assert plan.reward == pytest.approx(reference, rel=0.01)
    assert plan.reward == evaluate_path(problem, plan.poses_enu)


def test_calm_air_is_the_dubins_planner_and_a_vanishing_wind_nearly_so():
    """The calm-air reduction. In calm air TIGRIS plans exactly what it planned before it knew of wind: the
    reward and path of 3816c48 (before issues 26 and 28) on iros2022 scenario 9. A wind of 1e-9 m/s takes
    the wind's code paths (the root scan, the sweep at the crab angle, headings from the poses) and lands
    within 0.1 % of that reward (a step half on an arc, half on a straight, flies its mean heading there)."""
    mission = iros2022.scenario(9).mission()
    calm = run_planner(Problem.from_mission(mission, wind_en_m_s=(0.0, 0.0)), "tigris", seed=9,
                       limit=PlanningLimit(iterations=30))
    assert (calm.reward, float(calm.poses_enu.sum()), len(calm.poses_enu)) == (658.9700780564829, 455867.47421223094, 594)
    faint = run_planner(Problem.from_mission(mission, wind_en_m_s=(1e-9, 0.0)), "tigris", seed=9,
                        limit=PlanningLimit(iterations=30))
    assert faint.reward == pytest.approx(calm.reward, rel=1e-3)


@pytest.mark.parametrize("wind", [(20.0, 0.0), (float("nan"), 0.0), (15.0, -15.0)])
def test_a_wind_the_aircraft_cannot_fly_against_is_refused_by_the_problem(default_mission, wind):
    """The service's wind rule never passes one on (autopilot/wind.py); a caller that does gets a clear error,
    not a planner that scans for ever."""
    with pytest.raises(ValueError, match="at or above the airspeed"):
        Problem.from_mission(default_mission, wind_en_m_s=wind)
