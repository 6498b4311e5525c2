"""The flyability check: the mission's turn radius and airspeed against the autopilot's own limits."""

from __future__ import annotations

import math

import pytest

from tigris_companion.autopilot.errors import SafetyError
from tigris_companion.autopilot.limits import (
    TURN_MARGIN,
    AutopilotLimits,
    check_flyable,
    default_params,
    enforce_flyable,
    tightest_turn_radius_m,
)
from tigris_companion.autopilot.mavlink_ids import MavCmd
from tigris_companion.autopilot.messages import MissionItem


def test_documented_defaults():
    """Defaults as the autopilots' sources define them.

    ArduPlane (ArduPilot/ardupilot): ArduPlane/Parameters.cpp `ASCALAR(roll_limit, "ROLL_LIMIT_DEG",
    ROLL_LIMIT_DEG)`, `ASCALAR(airspeed_cruise, "AIRSPEED_CRUISE", AIRSPEED_CRUISE)`,
    `ASCALAR(airspeed_min, "AIRSPEED_MIN", AIRSPEED_FBW_MIN)`, `GSCALAR(loiter_radius, "WP_LOITER_RAD",
    LOITER_RADIUS_DEFAULT)`, `GSCALAR(waypoint_radius, "WP_RADIUS", WP_RADIUS_DEFAULT)`; ArduPlane/config.h
    AIRSPEED_CRUISE 12 m/s, AIRSPEED_FBW_MIN 9 m/s; libraries/AP_L1_Control NAVL1_PERIOD 17 s;
    `GSCALAR(RTL_altitude, "RTL_ALTITUDE", ALT_HOLD_HOME)` [m above home] (before 4.5
    `GSCALAR(RTL_altitude_cm, "ALT_HOLD_RTL", ALT_HOLD_HOME_CM)` [cm], "If this is negative (usually -1)
    then the plane will use the current altitude at the time of entering RTL").
    PX4 (PX4/PX4-Autopilot): src/modules/fw_pos_control/fw_path_navigation_params.c
    `PARAM_DEFINE_FLOAT(FW_R_LIM, 50.0f)` [deg]; the FW performance parameters FW_AIRSPD_TRIM 15 m/s,
    FW_AIRSPD_MIN 10 m/s; src/modules/navigator/navigator_params.c `NAV_ACC_RAD 10.0f`,
    `NAV_LOITER_RAD 80.0f` [m]; src/modules/navigator/rtl_params.c `PARAM_DEFINE_FLOAT(RTL_RETURN_ALT, 60)` [m].
    """
    assert default_params("ardupilot") == {"ROLL_LIMIT_DEG": 45.0, "AIRSPEED_CRUISE": 12.0, "AIRSPEED_MIN": 9.0,
                                           "WP_RADIUS": 90.0, "WP_LOITER_RAD": 60.0, "NAVL1_PERIOD": 17.0,
                                           "RTL_ALTITUDE": 100.0}
    assert default_params("px4") == {"FW_R_LIM": 50.0, "FW_AIRSPD_TRIM": 15.0, "FW_AIRSPD_MIN": 10.0,
                                     "NAV_ACC_RAD": 10.0, "NAV_LOITER_RAD": 80.0, "RTL_RETURN_ALT": 60.0}


def test_tightest_turn_is_the_level_turn_formula():
    # a level turn at bank phi: R = v^2 / (g tan phi); 22 m/s at 45 deg -> 49.35 m
    assert tightest_turn_radius_m(22.0, 45.0) == pytest.approx(22.0**2 / 9.80665)
    assert tightest_turn_radius_m(20.0, 60.0) == pytest.approx(400.0 / (9.80665 * math.sqrt(3.0)))


def test_a_40_m_turn_at_22_m_s_with_a_45_degree_roll_limit_is_refused_naming_both_numbers():
    limits = AutopilotLimits.from_params("ardupilot", {**default_params("ardupilot"), "ROLL_LIMIT_DEG": 45.0})
    result = check_flyable(limits, turn_radius_m=40.0, airspeed_m_s=22.0)
    assert len(result.refusals) == 1
    text = result.refusals[0]
    assert "turn radius 40 m" in text and "22 m/s" in text and "roll limit is 45 deg" in text
    assert "at least 74 m" in text  # 1.5 * 49.35
    with pytest.raises(SafetyError, match="turn radius 40 m"):
        enforce_flyable(result)


def test_the_default_mission_passes_the_default_limits(default_mission):
    v = default_mission.vehicle
    for kind in ("ardupilot", "px4"):
        result = check_flyable(AutopilotLimits.from_params(kind, default_params(kind)),
                               turn_radius_m=v.min_turn_radius_m, airspeed_m_s=v.airspeed_m_s)
        assert result.refusals == [] and result.warnings == []
        enforce_flyable(result)


def test_the_margin_is_the_boundary():
    r = TURN_MARGIN * tightest_turn_radius_m(20.0, 45.0)
    limits = AutopilotLimits.from_params("px4", {"FW_R_LIM": 45.0, "FW_AIRSPD_MIN": 10.0})
    assert check_flyable(limits, turn_radius_m=r + 0.01, airspeed_m_s=20.0).refusals == []
    assert len(check_flyable(limits, turn_radius_m=r - 0.01, airspeed_m_s=20.0).refusals) == 1


def test_airspeed_below_the_autopilots_minimum_is_refused():
    limits = AutopilotLimits.from_params("px4", {**default_params("px4"), "FW_AIRSPD_MIN": 16.0})
    result = check_flyable(limits, turn_radius_m=200.0, airspeed_m_s=14.0)
    assert result.refusals == ["airspeed 14 m/s is below the autopilot's minimum airspeed 16 m/s"]


def test_a_parameter_that_did_not_answer_is_named_and_its_default_used():
    answered = default_params("ardupilot")
    del answered["ROLL_LIMIT_DEG"]
    limits = AutopilotLimits.from_params("ardupilot", answered)
    assert limits.roll_limit_deg == 45.0 and limits.defaulted == {"roll_limit_deg": "ROLL_LIMIT_DEG"}
    result = check_flyable(limits, turn_radius_m=100.0, airspeed_m_s=20.0)
    assert result.refusals == [] and any("ROLL_LIMIT_DEG did not answer" in w for w in result.warnings)


def test_a_final_loiter_tighter_than_the_turn_radius_is_a_warning():
    limits = AutopilotLimits.from_params("ardupilot", default_params("ardupilot"))
    loiter = MissionItem(seq=5, command=MavCmd.NAV_LOITER_UNLIM, param3=-80.0)
    result = check_flyable(limits, turn_radius_m=100.0, airspeed_m_s=20.0, items=[loiter])
    assert result.refusals == [] and result.warnings == ["the final loiter radius 80 m is smaller than the turn radius 100 m"]
    # radius 0: the autopilot circles at WP_LOITER_RAD (60 m by default)
    zero = MissionItem(seq=5, command=MavCmd.NAV_LOITER_UNLIM, param3=0.0)
    assert "60 m" in check_flyable(limits, turn_radius_m=100.0, airspeed_m_s=20.0, items=[zero]).warnings[0]
    wide = MissionItem(seq=5, command=MavCmd.NAV_LOITER_UNLIM, param3=120.0)
    assert check_flyable(limits, turn_radius_m=100.0, airspeed_m_s=20.0, items=[wide]).warnings == []
