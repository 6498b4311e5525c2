"""The plan.json writer (planning/plan.py) and its reader (autopilot/plan_file.py) share one format."""

from __future__ import annotations

import numpy as np

from tigris_companion.autopilot.plan_file import plan_from_dict
from tigris_companion.plan_format import PLAN_FORMAT, PLAN_VERSION
from tigris_companion.planning.plan import plan_json, run_planner
from tigris_companion.planning.problem import Problem


def test_a_written_plan_reads_back(default_mission):
    problem = Problem.from_mission(default_mission)
    plan = run_planner(problem, "lawnmower", seed=0)
    doc = plan_json(plan, problem, "plan.prior.npy", "mission.yaml")
    assert (doc["format"], doc["version"]) == (PLAN_FORMAT, PLAN_VERSION) == ("tigris-companion/plan", 1)
    read = plan_from_dict(doc, "plan.json")
    assert read.planner == "lawnmower" and read.mission_file == "mission.yaml"
    assert np.allclose(read.poses_enu[[0, -1]], plan.poses_enu[[0, -1]], atol=1e-4)


def test_a_plan_says_what_it_maximised(default_mission):
    """The reward's objective and the confirmation threshold it aims at are in the plan (docs/plan-file.md)."""
    found = default_mission.model_copy(update={"reward": default_mission.reward.model_copy(
        update={"objective": "find_probability"})})
    for mission, threshold, objective in ((default_mission, 0.9, "entropy"), (found, 0.8, "find_probability")):
        problem = Problem.from_mission(mission, confirm_threshold=threshold)
        doc = plan_json(run_planner(problem, "lawnmower", seed=0), problem, "plan.prior.npy", "mission.yaml")
        assert doc["reward_objective"] == {"objective": objective, "confirm_threshold": threshold}
