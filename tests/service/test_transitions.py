"""The state transitions the other flights do not reach, each against the real Supervisor.

Over real UDP on loopback: the Supervisor in this process, its planner in its worker process,
the independent test vehicle (ArduPilot flavour) placed inside the mission's area. Which test
holds which transition is listed in docs/service.md ("Inside the service").
"""

from __future__ import annotations

from concurrent.futures import Future

import pytest

from tests.service.fake_flight import ARDUPLANE_AUTO, ARDUPLANE_LOITER, FakeFlight
from tests.service.sitl_flight import events
from tigris_companion.autopilot.mavlink_ids import MavCmd
from tigris_companion.service.planner_worker import PlannerWorker
from tigris_companion.service.supervisor import State

pytestmark = pytest.mark.slow
REPLAN_OFTEN = {"replanning__period_s": 2.0, "replanning__min_interval_s": 1.0}


def _inside(mission) -> tuple[float, float]:
    area = mission.area_en_m
    return float(area[:, 0].mean()), float(area[:, 1].mean())


def _states(flight: FakeFlight) -> list[tuple[str, str, str]]:
    """(previous, state, why) of every transition, in order."""
    return [(e["previous"], e["state"], e["why"]) for e in events(flight.data_dir) if e["event"] == "state"]


class FailingPlans:
    """The real planner worker, except that the plans numbered in `fail` (1 = the first) fail as the worker reports it."""

    def __init__(self, mission, fail: set[int]):
        self.real = PlannerWorker(mission, "tigris")
        self.warm = self.real.warm
        self.fail = fail
        self.submitted = 0

    def submit(self, request):
        self.submitted += 1
        if self.submitted not in self.fail:
            return self.real.submit(request)
        failed = Future()
        failed.set_exception(RuntimeError("planner failed"))
        return failed

    def close(self, timeout_s: float = 10.0) -> None:
        self.real.close(timeout_s)


def test_a_budget_too_small_for_one_edge_finishes_from_waiting(tmp_path, default_mission):
    """WAITING_FOR_VEHICLE -> FINISHING -> DONE: 50 m of budget is less than a fifth of an edge
    (extend_distance_m 500): no plan, no upload; the end action puts the aircraft, still in AUTO
    over a mission it was never given, in LOITER."""
    east, north = _inside(default_mission)
    flight = FakeFlight(tmp_path, east_m=east, north_m=north, budget_m=50.0)
    final = flight.fly(until=lambda sup: False)
    assert final is State.DONE, flight.sup.summary()
    assert _states(flight)[1:] == [("WAITING_FOR_VEHICLE", "FINISHING", "no budget to plan with"),
                                   ("FINISHING", "DONE", "loiter after 0 m")]
    assert flight.sup.counters.plans == 0 and flight.vehicle.uploads_accepted == 0
    assert flight.vehicle.custom_mode == ARDUPLANE_LOITER


def test_failed_plans_retry_without_a_mission_and_keep_the_verified_one(tmp_path, default_mission):
    """PLANNING -> PLANNING (retry after FIRST_PLAN_RETRY_S) when the first plan fails, and
    REPLANNING -> SEARCHING (the verified mission kept, nothing uploaded) when a replan fails."""
    east, north = _inside(default_mission)
    flight = FakeFlight(tmp_path, east_m=east, north_m=north, worker=FailingPlans(default_mission, {1, 3}),
                        **REPLAN_OFTEN)
    final = flight.fly(until=lambda sup: sup.counters.plan_failures >= 2 and sup.state is State.SEARCHING)
    sup = flight.sup
    assert final is State.SEARCHING and sup.counters.plan_failures == 2 and sup.counters.uploads == 1, sup.summary()
    states = _states(flight)
    assert ("PLANNING", "PLANNING", "retry") in states
    assert states[-1] == ("REPLANNING", "SEARCHING", "keeping the last verified mission")
    assert flight.vehicle.uploads_accepted == 1 and flight.vehicle.custom_mode == ARDUPLANE_AUTO


def test_a_refused_replan_upload_keeps_the_verified_mission(tmp_path, default_mission):
    """UPLOADING -> SEARCHING: the vehicle denies the second upload (MISSION_ACK DENIED to the
    count, so it keeps the old mission): the service says so and flies the verified mission on."""
    east, north = _inside(default_mission)
    flight = FakeFlight(tmp_path, east_m=east, north_m=north, **REPLAN_OFTEN)

    def hook(sup):
        if sup.counters.uploads >= 1:
            flight.vehicle.faults.deny_upload = True

    flight.fly(until=lambda sup: sup.counters.upload_failures >= 1 and sup.state is State.SEARCHING, hook=hook)
    sup = flight.sup
    assert sup.counters.uploads == 1 and sup.counters.upload_failures == 1, sup.summary()
    assert _states(flight)[-1] == ("UPLOADING", "SEARCHING", "keeping the last verified mission")
    failed = [e for e in events(flight.data_dir) if e["event"] == "upload_failed"]
    assert failed and failed[0]["vehicle_mission"] == "old"
    assert sup.counters.safe_mode_switches == 0 and flight.vehicle.custom_mode == ARDUPLANE_AUTO


def test_a_plan_back_while_the_operator_holds_the_vehicle_is_kept_not_uploaded(tmp_path, default_mission):
    """REPLANNING -> SEARCHING: the operator switches to LOITER while a replan is being made; the
    plan comes back and is not uploaded, and no mode is commanded over the operator."""
    east, north = _inside(default_mission)
    flight = FakeFlight(tmp_path, east_m=east, north_m=north, **REPLAN_OFTEN)
    seen = {}

    def hook(sup):
        if sup.state is State.REPLANNING and sup.counters.uploads >= 1 and not seen:
            flight.vehicle.custom_mode = ARDUPLANE_LOITER  # the operator's switch, as the next HEARTBEAT shows it
            seen["mode_commands"] = flight.vehicle.commands.count(MavCmd.DO_SET_MODE)

    flight.fly(until=lambda sup: sup.counters.plans >= 2 and sup.state is State.SEARCHING, hook=hook)
    sup = flight.sup
    assert sup.operator_has_control and sup.counters.uploads == 1 and sup.counters.plans == 2, sup.summary()
    assert _states(flight)[-1] == ("REPLANNING", "SEARCHING", "operator has control: plan kept, not uploaded")
    assert flight.vehicle.uploads_accepted == 1 and flight.vehicle.custom_mode == ARDUPLANE_LOITER
    assert flight.vehicle.commands.count(MavCmd.DO_SET_MODE) == seen["mode_commands"]


def test_too_little_budget_after_the_committed_path_is_the_final_leg(tmp_path, default_mission):
    """SEARCHING -> SEARCHING (final leg): 60 m of budget left, less than a fifth of an edge even
    before the committed path is taken off: no more replans, the verified mission is flown out."""
    east, north = _inside(default_mission)
    flight = FakeFlight(tmp_path, east_m=east, north_m=north, **REPLAN_OFTEN)

    def hook(sup):
        if sup.counters.uploads >= 1 and sup.odometer.flown_m < 100.0:
            sup.odometer.flown_m = sup.mission.vehicle.budget_m - 60.0  # as if it had flown that far

    flight.fly(until=lambda sup: sup.planner.final_leg, hook=hook)
    sup = flight.sup
    assert sup.counters.plans == 1 and sup.counters.uploads == 1, sup.summary()
    assert _states(flight)[-1] == ("SEARCHING", "SEARCHING", "final leg: no more replans")
    assert sup.planner.due() is None  # no trigger counts any more


def test_finish_ends_the_search_from_planning(tmp_path, default_mission):
    """PLANNING -> FINISHING -> DONE through `Supervisor.finish` (the demo's simulated time limit):
    the plan being made is abandoned and the end action is LOITER (the vehicle is in AUTO)."""
    east, north = _inside(default_mission)
    flight = FakeFlight(tmp_path, east_m=east, north_m=north)

    def hook(sup):
        if sup.state is State.PLANNING:
            sup.finish("asked to stop")

    final = flight.fly(until=lambda sup: False, hook=hook)
    assert final is State.DONE and flight.sup.counters.uploads == 0, flight.sup.summary()
    assert ("PLANNING", "FINISHING", "asked to stop") in _states(flight)
    assert flight.vehicle.custom_mode == ARDUPLANE_LOITER
