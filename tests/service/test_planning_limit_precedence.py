"""Which planning limit the service plans with: the settings' replanning.* when given, else the mission file's planner.*;
and the confirmation threshold it hands the planner (the find objective's aim) is its own."""

from __future__ import annotations

import math

import pytest
import yaml

from tests.service.fake_flight import FakeFlight
from tigris_companion.config import DEFAULT_MISSION, parse_mission
from tigris_companion.errors import ConfigError
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.problem import Problem
from tigris_companion.service.planner_worker import PlannerWorker, problem_for
from tigris_companion.service.settings import check_against_mission, parse_settings, planning_limit

MINIMAL = "link:\n  url: udpin:127.0.0.1:14551\nmission_file: m.yaml\ndata_dir: runs\n"


def _mission(**planner):
    data = yaml.safe_load(DEFAULT_MISSION.read_text())
    data["planner"].update(planner)
    return parse_mission(yaml.safe_dump(data))


@pytest.mark.parametrize("replanning, mission, expected", [
    ("", {}, PlanningLimit(5.0)),  # both null: the mission's
    ("", {"planning_iterations": 80}, PlanningLimit(5.0, 80)),
    ("replanning: {planning_time_s: 2.0}\n", {"planning_iterations": 80}, PlanningLimit(2.0)),  # whole, not per key
    ("replanning: {planning_time_s: 2.0, planning_iterations: 40}\n", {}, PlanningLimit(2.0, 40)),
])
def test_the_settings_override_the_mission_whole(replanning, mission, expected):
    assert planning_limit(parse_settings(MINIMAL + replanning), _mission(**mission)) == expected


def test_the_service_refuses_an_iteration_count_alone():
    """On the wall clock the service must know how long a plan may take (the lookahead of a replan)."""
    settings = parse_settings(MINIMAL + "replanning: {planning_iterations: 40}\n")
    with pytest.raises(ConfigError, match="replanning.planning_iterations alone") as info:
        check_against_mission(settings, _mission(), "s.yaml")
    assert [p.path for p in info.value.problems] == ["replanning.planning_time_s"]
    with pytest.raises(ConfigError, match="mission's planner.planning_iterations alone"):
        check_against_mission(parse_settings(MINIMAL), _mission(planning_time_s=None, planning_iterations=40), "s.yaml")


class RecordingPlans:
    """The real planner worker, recording each request's planning limit and the problem it plans."""

    def __init__(self, mission):
        self.real = PlannerWorker(mission, "tigris")
        self.warm = self.real.warm
        self.limits: list[PlanningLimit] = []
        self.problems: list[Problem] = []

    def submit(self, request):
        self.limits.append(request.limit)
        self.problems.append(problem_for(request))
        return self.real.submit(request)

    def close(self, timeout_s: float = 10.0) -> None:
        self.real.close(timeout_s)


@pytest.mark.slow
def test_serve_plans_with_the_missions_limit_when_the_settings_leave_it_null(tmp_path, default_mission):
    area = default_mission.area_en_m
    worker = RecordingPlans(default_mission)
    flight = FakeFlight(tmp_path, east_m=float(area[:, 0].mean()), north_m=float(area[:, 1].mean()), worker=worker,
                        replanning__planning_time_s=None, observations__confirm_threshold=0.8)
    assert flight.settings.replanning.planning_time_s is None
    flight.fly(until=lambda sup: bool(worker.limits))
    assert worker.limits == [PlanningLimit(flight.mission.planner.planning_time_s)]
    (problem,) = worker.problems
    assert problem.confirm_threshold == 0.8 and problem.look_args.confirm_logit == pytest.approx(math.log(0.8 / 0.2))
