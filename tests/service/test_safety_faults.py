"""The service keeps the aircraft safe, and itself running, when a mission cannot be verified or planned.

End to end over real UDP: the Supervisor in this process, its planner in its worker process, the
independent test vehicle (ArduPilot flavour) placed about the mission. Each fault must leave the
loop running (heartbeats heard by the vehicle, WATCHDOG=1 on a real sd_notify socket at least
every WatchdogSec) and the aircraft in a safe mode.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.service.fake_flight import ARDUPLANE_AUTO, ARDUPLANE_LOITER, EXTEND_S, UNIT_WATCHDOG_S, FakeFlight
from tests.service.sitl_flight import events
from tigris_companion import geometry
from tigris_companion.autopilot.limits import default_params
from tigris_companion.autopilot.mavlink_ids import MavCmd
from tigris_companion.service import limits_check
from tigris_companion.service.supervisor import State
from tigris_companion.testing.fake_vehicle import Faults

pytestmark = pytest.mark.slow


def _alive(flight: FakeFlight) -> None:
    """The loop ran to the end: until READY=1 each start-timeout extension renewed before the last
    ran out, from then on WATCHDOG=1 never further apart than the unit's WatchdogSec (a parameter
    read or an upload blocks the loop for a few seconds), and our HEARTBEAT at about 1 Hz."""
    assert flight.max_start_gap_s() < EXTEND_S, (flight.max_start_gap_s(), flight.extend_s, flight.ready_s)
    assert flight.max_watchdog_gap_s() < UNIT_WATCHDOG_S, flight.max_watchdog_gap_s()
    assert len(flight.watchdog_s) >= flight.watched_s / 4  # one every 0.5 s while the loop is not blocked
    ours = [h for h in flight.vehicle.peer_heartbeats if h[1] == 191]
    assert len(ours) >= 0.5 * flight.wall_s


def _inside(mission) -> tuple[float, float]:
    area = mission.area_en_m
    return float(area[:, 0].mean()), float(area[:, 1].mean())


def test_a_vehicle_whose_verification_keeps_failing_is_put_in_loiter_and_the_service_retries(tmp_path, default_mission):
    """The vehicle stores every upload but returns item 3 with a different altitude (a storage rule
    the compare does not know): no verification ever succeeds. In AUTO, the vehicle is put in LOITER
    once, before the first transfer (ArduPilot writes an upload into the mission it flies, item by
    item: MissionItemProtocol.cpp handle_mission_item -> replace_item), stays there while the
    service keeps retrying, and AUTO is never set."""
    east, north = _inside(default_mission)
    flight = FakeFlight(tmp_path, east_m=east, north_m=north, faults=Faults(corrupt_download_seq=3))
    final = flight.fly(until=lambda sup: sup.counters.upload_failures >= 3)
    sup = flight.sup
    assert final not in (State.DONE, State.SEARCHING), sup.summary()
    assert sup.counters.upload_failures >= 3 and sup.counters.uploads == 0
    assert flight.vehicle.uploads_accepted >= 3  # it did take every upload; only the read-back differs
    first_loiter = flight.modes.index(ARDUPLANE_LOITER)
    assert ARDUPLANE_AUTO not in flight.modes[first_loiter:], "AUTO set over an unverified mission"
    assert flight.vehicle.custom_mode == ARDUPLANE_LOITER
    assert flight.vehicle.commands.count(176) == 1  # DO_SET_MODE once: LOITER for the first transfer
    kinds = [e["event"] for e in events(flight.data_dir)]
    assert kinds.count("upload_failed") >= 3
    assert "STATUSTEXT" in flight.vehicle.received
    _alive(flight)


def test_without_may_set_auto_an_unknown_mission_in_auto_is_only_reported(tmp_path, default_mission):
    east, north = _inside(default_mission)
    flight = FakeFlight(tmp_path, east_m=east, north_m=north, faults=Faults(corrupt_download_seq=3),
                        control__may_set_auto=False)
    flight.fly(until=lambda sup: sup.counters.upload_failures >= 2)
    assert flight.sup.counters.safe_mode_switches == 0
    assert MavCmd.DO_SET_MODE not in flight.vehicle.commands
    assert set(flight.modes) == {ARDUPLANE_AUTO}
    assert "mission_unknown_in_auto" in [e["event"] for e in events(flight.data_dir)]
    _alive(flight)


def test_an_aircraft_2_km_outside_the_area_transits_in_and_searches(tmp_path, default_mission):
    """Outside the area's margin the tree has no edge; the plan is a Dubins transit to the nearest
    pose inside followed by the search, the transit charged to the budget."""
    mission = default_mission
    area = mission.area_en_m
    west = float(area[:, 0].min())
    north = float(np.median(area[:, 1]))
    east = west - 2000.0
    assert geometry.distance_outside_m(area, east, north)[0] == pytest.approx(2000.0)
    flight = FakeFlight(tmp_path, east_m=east, north_m=north, budget_m=5000.0, start_mode=11)  # RTL
    final = flight.fly(until=lambda sup: sup.counters.uploads >= 1)
    sup = flight.sup
    assert final is State.SEARCHING and sup.counters.uploads == 1, sup.summary()
    assert flight.vehicle.custom_mode == ARDUPLANE_AUTO  # verified, so AUTO is set
    plan = json.loads(sorted((flight.store.run_dir / "plans").glob("*.json"))[0].read_text())
    poses = np.array(plan["path"]["poses_enu"])
    out = geometry.distance_outside_m(area, poses[:, 0], poses[:, 1])
    assert out[0] > 1900.0 and out[-1] <= mission.area.margin_m
    inside_from = int(np.argmax(out <= 0.0))
    assert np.all(out[inside_from:] <= mission.area.margin_m)  # the search part stays within the margin
    transit_m = float(np.sum(np.hypot(*np.diff(poses[: inside_from + 1, :2], axis=0).T)))
    assert transit_m > 1900.0
    assert plan["budget_m"] <= 5000.0 - transit_m + 1e-6  # the search got the budget the transit left
    _alive(flight)


def test_a_budget_that_runs_out_mid_plan_finishes_with_the_end_action(tmp_path, default_mission):
    """The aircraft speeds up while a replan is being made: the budget is spent before the plan
    is back, so the plan is dropped and the search ends with `end_action` (LOITER), not an upload."""
    east, north = _inside(default_mission)
    flight = FakeFlight(tmp_path, east_m=east, north_m=north, budget_m=1500.0,
                        replanning__period_s=2.0, replanning__min_interval_s=1.0, replanning__planning_time_s=6.0)

    def hook(sup):
        if sup.state is State.REPLANNING and sup.counters.uploads >= 1:
            flight.vehicle.velocity_en_m_s = (0.0, 400.0)  # ~1500 m in under 4 s of a 6 s plan

    final = flight.fly(until=lambda sup: False, hook=hook)
    sup = flight.sup
    assert final is State.DONE and sup.counters.uploads == 1, sup.summary()
    ev = events(flight.data_dir)
    kinds = [e["event"] for e in ev]
    assert "plan_dropped" in kinds and kinds.index("plan_dropped") < kinds.index("finished")
    assert flight.vehicle.custom_mode == ARDUPLANE_LOITER
    assert sup.odometer.flown_m >= 1500.0
    _alive(flight)


def test_a_mission_the_roll_limit_cannot_fly_is_not_uploaded_until_the_limit_allows_it(tmp_path, default_mission,
                                                                                        monkeypatch):
    """ROLL_LIMIT_DEG 25: the mission's 100 m turns at 20 m/s need 131 m. The service records the
    limits, says so, uploads nothing and keeps checking; once the parameter is 45 it plans and flies.
    NAVL1_PERIOD does not answer: its default (17 s, libraries/AP_L1_Control/AP_L1_Control.cpp
    `AP_GROUPINFO("PERIOD", 0, AP_L1_Control, _L1_period, 17)`) is used and the warning names it."""
    monkeypatch.setattr(limits_check, "LIMITS_RECHECK_S", 1.0)
    east, north = _inside(default_mission)
    params = {**default_params("ardupilot"), "ROLL_LIMIT_DEG": 25.0}
    del params["NAVL1_PERIOD"]  # does not answer: named in a warning, its default used
    flight = FakeFlight(tmp_path, east_m=east, north_m=north, params=params)
    seen = {}

    def hook(sup):
        if sup.autopilot_limits is not None and "refused" not in seen:
            seen["refused"] = (sup.state, sup.counters.uploads, flight.vehicle.uploads_accepted)
            flight.vehicle.params.store.set("ROLL_LIMIT_DEG", 45.0)  # the operator fixes it

    flight.fly(until=lambda sup: sup.counters.uploads >= 1, hook=hook)
    assert seen["refused"] == (State.WAITING_FOR_VEHICLE, 0, 0)
    ev = events(flight.data_dir)
    refusals = [e for e in ev if e["event"] == "mission_not_flyable"]
    assert len(refusals) == 1 and "roll limit is 25 deg" in refusals[0]["refusals"][0]
    limits = json.loads((flight.store.run_dir / "autopilot_limits.json").read_text())
    assert limits["params"]["ROLL_LIMIT_DEG"] == 45.0  # the last reading
    assert limits["defaulted"] == {"l1_period_s": "NAVL1_PERIOD"} and limits["values"]["l1_period_s"] == 17.0
    warnings = [e["warning"] for e in ev if e["event"] == "autopilot_warning"]
    assert len(warnings) == 1 and warnings[0].startswith("NAVL1_PERIOD did not answer")  # logged once
    assert flight.sup.counters.uploads == 1 and "STATUSTEXT" in flight.vehicle.received
    _alive(flight)


def test_a_mission_changed_on_the_vehicle_during_a_link_loss_stops_auto(tmp_path, default_mission):
    """The search flies a verified mission in AUTO; the vehicle goes silent for 4 s (link_timeout_s
    3) and comes back holding a mission that differs from the verified one: LOITER until a
    verified upload, which this vehicle no longer allows."""
    import threading

    east, north = _inside(default_mission)
    flight = FakeFlight(tmp_path, east_m=east, north_m=north)
    cut = {}

    def hook(sup):
        if not cut and sup.state is State.SEARCHING and sup.counters.uploads >= 1:
            flight.vehicle.faults.corrupt_download_seq = 3
            cut["thread"] = threading.Thread(target=flight.vehicle.restart, args=(4.0,))
            cut["thread"].start()

    flight.fly(until=lambda sup: sup.counters.upload_failures >= 1, hook=hook)
    cut["thread"].join()
    kinds = [e["event"] for e in events(flight.data_dir)]
    assert kinds.index("link_lost") < kinds.index("link_restored") < kinds.index("reverify_differs")
    assert kinds.index("reverify_differs") < kinds.index("safe_mode")
    assert flight.sup.counters.safe_mode_switches == 1 and flight.vehicle.custom_mode == ARDUPLANE_LOITER
    # (the first LOITER is the one held for the first, whole, transfer: AUTO follows it once verified)
    last_auto = max(k for k, mode in enumerate(flight.modes) if mode == ARDUPLANE_AUTO)
    assert set(flight.modes[last_auto + 1:]) == {ARDUPLANE_LOITER}
    _alive(flight)
