"""Over a mission's terrain, no upload may fly a leg, a waypoint or the loiter below the clearance
(autopilot/safety.py): a ridge across the path refuses the mission, naming the leg, the point and the
clearance; ground the path clears passes. The autopilot's RTL must clear the area's highest ground
(autopilot/limits.py)."""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest

from tigris_companion.autopilot.errors import SafetyError
from tigris_companion.autopilot.limits import AutopilotLimits, ReturnClearance, check_flyable
from tigris_companion.autopilot.mission_items import MissionOptions, plan_to_items
from tigris_companion.autopilot.plan_file import plan_from_dict
from tigris_companion.autopilot.safety import SafetyLimits, enforce, violations
from tigris_companion.terrain.ground import Terrain
from tigris_companion.testing.plan_builders import ORIGIN, plan_dict
from tests.terrain.dems import ridge

STEP_M = 20.0
HALF_M = 2000.0


def _ground(ridge_m: float, ridge_east_m: float = 0.0, width_m: float = 60.0) -> Terrain:
    """Flat ground at the origin's altitude, with a north-south ridge `ridge_m` high at `ridge_east_m`."""
    return ridge(ORIGIN.alt_amsl_m, ridge_m, ridge_east_m, width_m, HALF_M, STEP_M)


def _items_and_limits(ground: Terrain):
    """The test plan (a straight east from (-300, -200) at 120 m above home, a half turn, a straight back),
    as ArduPilot items, and limits with the ground and a 50 m clearance."""
    plan = plan_from_dict(plan_dict())
    items = plan_to_items(plan, MissionOptions(kind="ardupilot"))
    limits = SafetyLimits(polygon_en_m=plan.polygon_en_m, origin=plan.origin, alt_min_agl_m=plan.alt_min_agl_m,
                          alt_max_agl_m=plan.alt_max_agl_m, margin_m=50.0, skip_seq0=True, ground=ground,
                          min_clearance_m=50.0)
    return items, limits


def test_a_ridge_across_the_path_refuses_the_upload_naming_the_leg():
    items, limits = _items_and_limits(_ground(ridge_m=200.0))
    with pytest.raises(SafetyError) as info:
        enforce(items, limits)
    (problem, *_) = info.value.violations
    passes = re.search(r"the leg from seq \d+ passes (-?[\d.]+) m above the ground at .* \((-?\d+) E", problem)
    assert passes and float(passes[1]) == pytest.approx(-80.0, abs=1.0) and abs(int(passes[2])) <= STEP_M  # the crest
    assert "clearance is 50 m" in problem and "aircraft 608 m, ground 688 m AMSL" in problem


def test_ground_the_path_clears_passes_and_flat_ground_checks_nothing():
    items, limits = _items_and_limits(_ground(ridge_m=65.0))  # 120 - 65 = 55 m of clearance
    assert violations(items, limits) == []
    assert violations(items, replace(limits, ground=None, min_clearance_m=0.0)) == []
    items, limits = _items_and_limits(_ground(ridge_m=75.0))  # 45 m: below the clearance
    assert any("passes 45.0 m above the ground" in v for v in violations(items, limits))


def test_a_ridge_under_the_loiter_circle_is_caught():
    items, limits = _items_and_limits(_ground(ridge_m=0.0))
    loiter = items[-1]
    e, n, _ = ORIGIN.to_enu(loiter.lat_deg, loiter.lon_deg, ORIGIN.alt_amsl_m)
    r = abs(loiter.param3)
    items, limits = _items_and_limits(_ground(ridge_m=300.0, ridge_east_m=float(e) + r, width_m=30.0))
    found = violations(items, limits)
    assert any(v.startswith(f"seq {loiter.seq}: loiter circle passes") for v in found), found


def test_ground_beyond_the_terrain_is_a_violation():
    items, limits = _items_and_limits(_ground(ridge_m=0.0))
    small = Terrain((-100.0, -100.0), STEP_M, np.full((11, 11), ORIGIN.alt_amsl_m), 0, "small")
    found = violations(items, replace(limits, ground=small))
    assert found and all("is not in the mission's terrain" in v for v in found)


def _rtl(highest_m: float) -> ReturnClearance:
    return ReturnClearance(highest_ground_amsl_m=ORIGIN.alt_amsl_m + highest_m, home_alt_amsl_m=ORIGIN.alt_amsl_m,
                           min_clearance_m=50.0)


@pytest.mark.parametrize("kind, params, highest_m, refused", [
    ("ardupilot", {"RTL_ALTITUDE": 100.0}, 40.0, False),  # 100 >= 40 + 50
    ("ardupilot", {"RTL_ALTITUDE": 100.0}, 60.0, True),
    ("ardupilot", {"ALT_HOLD_RTL": 20000.0}, 160.0, True),  # before 4.5: cm
    ("ardupilot", {"ALT_HOLD_RTL": 20000.0}, 140.0, False),
    ("ardupilot", {"RTL_ALTITUDE": -1.0}, 60.0, False),  # the current altitude: the plan's lowest, 120 m
    ("ardupilot", {"RTL_ALTITUDE": -1.0}, 80.0, True),
    ("px4", {"RTL_RETURN_ALT": 60.0}, 20.0, True),  # PX4's default 60 m against 20 m of hills + 50 m
])
def test_an_rtl_lower_than_the_hills_is_refused(kind, params, highest_m, refused):
    """RTL flies straight home at its altitude above home (ArduPlane RTL_ALTITUDE / ALT_HOLD_RTL, PX4
    RTL_RETURN_ALT; tests/autopilot/test_limits.py cites their sources): from anywhere in the area it
    may cross the highest ground there, so it must clear that by the clearance."""
    items = plan_to_items(plan_from_dict(plan_dict()), MissionOptions(kind=kind))
    limits = AutopilotLimits.from_params(kind, params)
    result = check_flyable(limits, turn_radius_m=100.0, airspeed_m_s=20.0, items=items, rtl=_rtl(highest_m))
    assert bool(result.refusals) == refused, result.refusals
    if refused:
        assert "set the RTL altitude to at least" in result.refusals[0]
    assert not check_flyable(limits, turn_radius_m=100.0, airspeed_m_s=20.0, items=items).refusals  # flat ground
