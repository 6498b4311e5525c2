"""The wind estimate: ArduPilot's WIND and PX4's WIND_COV read with each autopilot's convention, and the rule
that never plans on a missing, stale, non-finite or implausible estimate (autopilot/wind.py)."""

from __future__ import annotations

import math

import pytest

from tigris_companion.autopilot.messages import Message
from tigris_companion.autopilot.vehicle_state import VehicleState
from tigris_companion.autopilot.wind import Wind, WindRule, wind_from_ardupilot, wind_from_px4


def test_ardupilot_sends_where_the_wind_comes_from():
    """GCS_MAVLINK_Plane::send_wind: direction = degrees(atan2(-wind.y, -wind.x)), speed = |wind| (3-D).
    A wind blowing to the east (wind.y = 8 m/s NED) comes from the west: direction -90, speed 8."""
    wind_ned = (0.0, 8.0, 1.0)
    direction = math.degrees(math.atan2(-wind_ned[1], -wind_ned[0]))
    speed = math.sqrt(sum(v * v for v in wind_ned))
    w = wind_from_ardupilot(direction, speed, wind_ned[2])
    assert direction == pytest.approx(-90.0)
    assert (w.north_m_s, w.east_m_s) == pytest.approx((0.0, 8.0), abs=1e-9)  # the horizontal part only
    assert w.from_deg == pytest.approx(270.0)


def test_px4_sends_where_the_wind_blows_to():
    """MavlinkStreamWindCov: wind_x = windspeed_north, wind_y = windspeed_east (the air's velocity, NED)."""
    w = wind_from_px4(-5.0, 0.0)  # blowing to the south: from the north
    assert (w.north_m_s, w.east_m_s) == (-5.0, 0.0) and w.from_deg == pytest.approx(0.0)


def test_the_vehicle_state_keeps_the_last_finite_estimate():
    st = VehicleState()
    st.update(Message("WIND", {"direction": 180.0, "speed": 6.0, "speed_z": 0.0}), 1.0)
    assert st.wind.north_m_s == pytest.approx(6.0) and st.age_s("wind", 3.0) == pytest.approx(2.0)
    st.update(Message("WIND_COV", {"wind_x": math.nan, "wind_y": 1.0}), 2.0)
    assert st.wind.source == "WIND" and st.nan_values == 1  # NaN ignored; the estimate ages instead


AIRSPEED = 20.0
GOOD = Wind(3.0, -4.0, "WIND")


@pytest.mark.parametrize("estimate, age_s, problem", [
    (None, 0.0, "missing"),
    (Wind(math.nan, 1.0, "WIND"), 0.0, "not a number"),
    (Wind(math.inf, 1.0, "WIND_COV"), 0.0, "not a number"),
    (GOOD, 30.0, "stale"),
    (Wind(20.0, 0.0, "WIND"), 0.0, "implausible"),
    (Wind(16.0, 15.0, "WIND"), 0.0, "implausible"),
])
def test_a_bad_estimate_falls_back_to_the_forecast_or_calm(estimate, age_s, problem):
    """Never NaN, never an estimate the aircraft could not fly against: the forecast if the mission gives
    one, else calm air; said once."""
    forecast = Wind.from_direction(270.0, 8.0, "forecast")
    for rule, want in ((WindRule(AIRSPEED, forecast), forecast), (WindRule(AIRSPEED), Wind(0.0, 0.0, "calm"))):
        wind, said = rule.choose(estimate, 100.0 - age_s, 100.0)
        assert wind == want and said is not None and problem in said
        assert all(math.isfinite(v) for v in (wind.north_m_s, wind.east_m_s))
        assert rule.choose(estimate, 101.0 - age_s, 101.0)[1] is None  # the same reason is not said again


def test_a_good_estimate_is_used_and_held_when_the_estimates_stop():
    rule = WindRule(AIRSPEED, Wind.from_direction(0.0, 2.0, "forecast"), stale_s=10.0, hold_s=120.0)
    wind, said = rule.choose(GOOD, 0.0, 0.5)
    assert wind == GOOD and "5.0 m/s" in said
    wind, said = rule.choose(GOOD, 0.0, 60.0)  # no estimate since t = 0: stale, the last good one held
    assert (wind.north_m_s, wind.east_m_s, wind.source) == (3.0, -4.0, "held") and "stale" in said
    wind, said = rule.choose(GOOD, 0.0, 200.0)  # held too long: the forecast
    assert wind.source == "forecast" and said is not None
    wind, said = rule.choose(Wind(1.0, 1.0, "WIND"), 200.0, 200.5)  # estimates again
    assert wind.source == "WIND" and said is not None
