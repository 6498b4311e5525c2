"""Pose history on the vehicle clock: interpolation, angles on the circle, refusals, bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tigris_companion.geo import Origin
from tigris_companion.service.pose_history import PoseHistory, Refusal
from tests.terrain.dems import ridge

ORIGIN = Origin(39.7, -74.6, 20.0)
BOOT_UNIX_S = 1_765_609_200.0  # SYSTEM_TIME: Unix time at boot


def latlon(east_m: float, north_m: float) -> tuple[float, float]:
    lat, lon, _ = ORIGIN.to_geodetic(east_m, north_m, 0.0)
    return float(lat), float(lon)


def history(**kw) -> PoseHistory:
    h = PoseHistory(ORIGIN, **kw)
    h.add_system_time(int(BOOT_UNIX_S * 1e6) + 1000 * 1_000_000, 1000 * 1000)  # at boot + 1000 s
    return h


def feed_straight_flight(h: PoseHistory, t0_ms: int, t1_ms: int, step_ms: int, *, speed_m_s=20.0,
                         heading_deg=45.0, alt_m=120.0) -> None:
    """Level flight from the origin at a compass heading, position and attitude every step."""
    for t_ms in range(t0_ms, t1_ms + 1, step_ms):
        d = speed_m_s * (t_ms - t0_ms) / 1000.0
        e, n = d * math.sin(math.radians(heading_deg)), d * math.cos(math.radians(heading_deg))
        h.add_position(t_ms, *latlon(e, n), alt_m)
        h.add_attitude(t_ms + 7, 0.0, 0.05, math.radians(heading_deg))  # attitude a little later


def unix(t_ms: float) -> float:
    return BOOT_UNIX_S + t_ms / 1000.0


def test_linear_position_between_samples_and_enu_yaw():
    h = history()
    feed_straight_flight(h, 1_000_000, 1_010_000, 100)
    look = h.at(unix(1_005_050))  # halfway between two position samples
    assert look.ok and look.refusal is None
    p = look.pose
    d = 20.0 * 5.05
    assert p.east_m == pytest.approx(d * math.sqrt(0.5), abs=0.01)
    assert p.north_m == pytest.approx(d * math.sqrt(0.5), abs=0.01)
    assert p.up_m == pytest.approx(120.0)
    assert p.yaw_rad == pytest.approx(math.radians(45.0))  # compass 45 = ENU 45 (north-east)
    assert p.pitch_rad == pytest.approx(0.05) and p.roll_rad == 0.0
    assert p.time_unix_s == unix(1_005_050)
    assert p.frame_pose == (p.east_m, p.north_m, p.up_m, p.yaw_rad)


def test_mavlink_yaw_becomes_enu_yaw():
    h = history()
    for t_ms, yaw_ned_deg in ((1_000_000, 0.0), (1_000_100, 90.0), (1_000_200, -90.0)):
        h.add_position(t_ms, *latlon(0, 0), 100.0)
        h.add_attitude(t_ms, 0.0, 0.0, math.radians(yaw_ned_deg))
    # Exact sample times stay exact although Unix seconds as doubles resolve only ~0.2 us.
    assert h.at(unix(1_000_000)).pose.yaw_rad == pytest.approx(math.pi / 2, abs=1e-12)  # north
    assert h.at(unix(1_000_100)).pose.yaw_rad == pytest.approx(0.0, abs=1e-12)  # east
    assert abs(h.at(unix(1_000_200)).pose.yaw_rad) == pytest.approx(math.pi, abs=1e-12)  # west


def test_angles_interpolate_on_the_circle():
    """Compass 179 deg -> -179 deg is a 2 deg turn through south, not 358 deg the other way."""
    h = history()
    h.add_position(1_000_000, *latlon(0, 0), 100.0)
    h.add_position(1_000_200, *latlon(0, 0), 100.0)
    h.add_attitude(1_000_000, math.radians(-3), 0.0, math.radians(179.0))
    h.add_attitude(1_000_200, math.radians(5), 0.0, math.radians(-179.0))
    p = h.at(unix(1_000_100)).pose
    assert p.yaw_rad == pytest.approx(-math.pi / 2, abs=1e-6)  # compass 180 = ENU -90
    assert p.roll_rad == pytest.approx(math.radians(1.0))
    q = h.at(unix(1_000_050)).pose
    assert q.yaw_rad == pytest.approx(math.radians(90 - 179.5))


def test_exact_sample_time_needs_no_neighbours():
    h = history()
    h.add_position(1_000_000, *latlon(100, 200), 90.0)
    h.add_attitude(1_000_000, 0.1, 0.2, 0.3)
    p = h.at(unix(1_000_000)).pose
    assert (round(p.east_m, 3), round(p.north_m, 3), p.up_m) == (100.0, 200.0, 90.0)


def test_relative_altitude_uses_home():
    h = history(home_alt_amsl_m=25.0)
    h.add_position(1_000_000, *latlon(0, 0), 100.0)
    h.set_home_alt_amsl_m(30.0)
    h.add_position(1_000_100, *latlon(0, 0), 100.0)
    h.add_attitude(1_000_000, 0, 0, 0)
    h.add_attitude(1_000_100, 0, 0, 0)
    assert h.at(unix(1_000_000)).pose.up_m == pytest.approx(105.0)
    assert h.at(unix(1_000_100)).pose.up_m == pytest.approx(110.0)


def test_over_terrain_up_is_the_height_above_the_dem_under_the_aircraft():
    """A mission with terrain: the camera's height is above the ground under it (a 100 m ridge east of the
    origin), and above the DEM's highest sample where the aircraft is beyond it (the smaller footprint)."""
    ground = ridge(ORIGIN.alt_amsl_m, 100.0, ridge_east_m=400.0, width_m=100.0, half_m=1000.0)
    h = history(home_alt_amsl_m=25.0, ground=ground)
    for k, east in enumerate((0.0, 400.0, 5000.0)):
        h.add_position(1_000_000 + 100 * k, *latlon(east, 0), 150.0)
        h.add_attitude(1_000_000 + 100 * k, 0, 0, 0)
    up = [h.at(unix(1_000_000 + 100 * k)).pose.up_m for k in range(3)]
    assert up == pytest.approx([155.0 - 100.0 * math.exp(-16.0), 55.0, 55.0], abs=0.05)


@pytest.mark.parametrize("t_ms, refusal", [
    (1_000_000 - 50, Refusal.STALE),  # before the oldest sample
    (1_010_007 + 501, Refusal.FUTURE),  # more than the gap after the newest telemetry
    (1_010_007 + 300, Refusal.PENDING),  # later than the newest, may still be posed
    (1_003_500, Refusal.GAP),  # inside a 2 s hole in the telemetry
])
def test_refusals(t_ms, refusal):
    h = history()
    feed_straight_flight(h, 1_000_000, 1_003_000, 100)
    feed_straight_flight(h, 1_004_000, 1_010_000, 100)
    look = h.at(unix(t_ms))
    assert look.pose is None and look.refusal == refusal and look.detail


def test_pending_is_resolved_when_telemetry_catches_up():
    h = history()
    feed_straight_flight(h, 1_000_000, 1_001_000, 100)
    t = unix(1_001_150)
    assert h.at(t).refusal == Refusal.PENDING
    feed_straight_flight(h, 1_001_000, 1_002_000, 100)
    assert h.at(t).ok


def test_gap_is_the_limit_on_both_sides():
    h = history(max_pose_gap_s=0.5)
    for t_ms in (1_000_000, 1_001_000):  # 1 s apart: the midpoint is exactly 0.5 s from each
        h.add_position(t_ms, *latlon(0, 0), 100.0)
        h.add_attitude(t_ms, 0, 0, 0)
    assert h.at(unix(1_000_500)).ok
    assert h.at(unix(1_000_400)).refusal == Refusal.GAP  # 0.6 s to the next sample
    h2 = history(max_pose_gap_s=0.5)
    for t_ms in (1_000_000, 1_001_200):
        h2.add_position(t_ms, *latlon(0, 0), 100.0)
        h2.add_attitude(t_ms, 0, 0, 0)
    assert h2.at(unix(1_000_600)).refusal == Refusal.GAP


def test_attitude_stream_is_checked_as_well_as_position():
    h = history()
    feed_straight_flight(h, 1_000_000, 1_002_000, 100)
    for t_ms in range(1_002_100, 1_004_000, 100):  # positions continue, attitude stops
        h.add_position(t_ms, *latlon(0, 0), 120.0)
    assert h.at(unix(1_003_000)).refusal == Refusal.PENDING  # attitude may arrive late
    h.add_attitude(1_003_900, 0, 0, 0)
    assert h.at(unix(1_003_000)).refusal == Refusal.GAP


def test_no_clock_and_no_telemetry():
    h = PoseHistory(ORIGIN)
    assert h.at(BOOT_UNIX_S).refusal == Refusal.NO_CLOCK
    h.add_system_time(0, 5000)  # no GPS time yet: ignored
    assert h.clock_offset_s is None
    h.add_system_time(int(BOOT_UNIX_S * 1e6) + 5_000_000, 5000)
    assert h.clock_offset_s == pytest.approx(BOOT_UNIX_S)
    assert h.at(BOOT_UNIX_S).refusal == Refusal.NO_TELEMETRY
    assert h.latest() is None and h.newest_unix_s is None


def test_clock_offset_follows_system_time():
    """A later SYSTEM_TIME (GPS clock correction) re-maps every capture time."""
    h = history()
    feed_straight_flight(h, 1_000_000, 1_010_000, 100)
    before = h.at(unix(1_005_000)).pose
    h.add_system_time(int((BOOT_UNIX_S + 1.0) * 1e6) + 1_010_000_000, 1_010_000)  # vehicle clock now 1 s ahead
    after = h.at(unix(1_005_000) + 1.0).pose
    assert after.east_m == pytest.approx(before.east_m)
    assert h.unix_s(1_005_000) == pytest.approx(unix(1_005_000) + 1.0)


def test_memory_is_bounded_and_old_times_become_stale():
    h = history(capacity=100)
    feed_straight_flight(h, 1_000_000, 1_100_000, 100)  # 1001 samples per stream
    assert len(h) == 200
    assert h.at(unix(1_000_500)).refusal == Refusal.STALE
    assert h.oldest_unix_s == pytest.approx(unix(1_100_000 - 99 * 100 + 7))
    assert h.at(unix(1_099_000)).ok


def test_out_of_order_samples_are_placed_in_order():
    h = history()
    for t_ms in (1_000_000, 1_000_200, 1_000_100, 1_000_300):
        h.add_position(t_ms, *latlon(t_ms - 1_000_000, 0), 100.0)
        h.add_attitude(t_ms, 0, 0, 0)
    assert h.at(unix(1_000_150)).pose.east_m == pytest.approx(150.0, abs=1e-3)


def test_reboot_clears_the_history():
    h = history()
    feed_straight_flight(h, 1_000_000, 1_002_000, 100)
    h.add_position(3_000, *latlon(0, 0), 0.0)  # boot clock restarted
    assert h.reboots == 1
    assert h.clock_offset_s is None
    assert h.at(unix(1_001_000)).refusal == Refusal.NO_CLOCK


def test_bad_samples_are_rejected_and_counted():
    h = history()
    h.add_position(1_000_000, float("nan"), 0.0, 100.0)
    h.add_position(1_000_000, 0.0, 0.0, 100.0)  # no fix yet: Null Island, 8000 km away
    h.add_attitude(1_000_000, 0.0, float("inf"), 0.0)
    assert h.rejected == 3 and len(h) == 0


def test_latest_and_json_round_trip():
    h = history()
    feed_straight_flight(h, 1_000_000, 1_001_000, 100)
    last = h.latest()
    assert last.east_m == pytest.approx(20.0 * math.sqrt(0.5), abs=0.01)
    assert type(last).from_json(last.to_json()) == last


@settings(max_examples=60, deadline=None)
@given(
    steps_ms=st.lists(st.integers(20, 400), min_size=3, max_size=40),
    velocity_en_m_s=st.tuples(st.floats(-40, 40), st.floats(-40, 40)),
    yaw0_rad=st.floats(-math.pi, math.pi), yaw_rate_rad_s=st.floats(-2.0, 2.0),
    where=st.floats(0.0, 1.0),
)
def test_uniform_motion_is_recovered_exactly_from_irregular_samples(steps_ms, velocity_en_m_s, yaw0_rad,
                                                                    yaw_rate_rad_s, where):
    """Straight flight at constant speed and turn rate: interpolation gives the true pose anywhere."""
    h = history()
    times_ms = list(np.cumsum([1_000_000] + steps_ms))
    ve, vn = velocity_en_m_s
    for t_ms in times_ms:
        s = (t_ms - times_ms[0]) / 1000.0
        h.add_position(int(t_ms), *latlon(ve * s, vn * s), 100.0)
        yaw_enu = yaw0_rad + yaw_rate_rad_s * s
        h.add_attitude(int(t_ms), 0.0, 0.0, math.pi / 2 - yaw_enu)  # as MAVLink sends it
    t_ms = times_ms[0] + where * (times_ms[-1] - times_ms[0])
    p = h.at(unix(t_ms)).pose
    s = (t_ms - times_ms[0]) / 1000.0
    assert p.east_m == pytest.approx(ve * s, abs=0.02)  # the geodetic round trip is good to mm
    assert p.north_m == pytest.approx(vn * s, abs=0.02)
    yaw_err = math.remainder(p.yaw_rad - (yaw0_rad + yaw_rate_rad_s * s), 2 * math.pi)
    assert abs(yaw_err) < 1e-5  # capture times are taken to the microsecond: 2 rad/s x 1 us
    assert -math.pi <= p.yaw_rad < math.pi


def test_over_terrain_the_odometer_counts_climbs():
    """Flat ground: horizontal metres, as before. Over terrain: the path's length with its climbs."""
    from tigris_companion.service.telemetry import Odometer

    flat, hills = Odometer(), Odometer(climbs=True)
    for o in (flat, hills):
        o.counting = True
        for k in range(11):
            o.add(30.0 * k, 40.0 * k, 12.0 * k)  # 50 m across and 12 m up a step
    assert flat.flown_m == pytest.approx(500.0) and hills.flown_m == pytest.approx(10 * math.hypot(50.0, 12.0))


def test_with_a_flight_time_budget_the_odometer_counts_air_metres():
    """A budget in flight time: the airspeed times the vehicle time between positions, whatever the ground
    speed (here 50 m a second into a headwind, or no motion at all); a clock that goes back adds nothing."""
    from tigris_companion.service.telemetry import Odometer

    o = Odometer(airspeed_m_s=20.0)
    o.counting = True
    for k in range(11):
        o.add(50.0 * k if k < 6 else 250.0, 0.0, 100.0, time_s=10.0 + k)
    o.add(250.0, 0.0, 100.0, time_s=3.0)  # the autopilot restarted
    o.add(250.0, 0.0, 100.0, time_s=4.0)
    assert o.flown_m == pytest.approx(20.0 * 11)
