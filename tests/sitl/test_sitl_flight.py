"""Flight tests of the JSBSim airframe under the FlightController (real JSBSim, lock-step).

Each flight is a few simulated minutes and runs in about a second.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.sitl.flying import airborne, along_m, crosstrack_m, fly, start_auto, waypoint
from tigris_companion.sitl.flight_controller import AutopilotParams, MissionStep, Mode, StepKind
from tigris_companion.sitl.flight import StartPose
from tigris_companion.sitl.jsbsim_model import AirframeError

SIDE_M = 800.0
ALT_M = 100.0
CORNERS = [(SIDE_M, 0.0), (SIDE_M, SIDE_M), (0.0, SIDE_M), (0.0, 0.0)]
ROLL_LIMIT_RAD = AutopilotParams().bank_limit_rad


def _square(wind):
    aircraft = airborne(wind_ne_m_s=wind)
    start_auto(aircraft, [waypoint(n, e, ALT_M) for n, e in CORNERS]
               + [MissionStep(StepKind.LOITER_UNLIM, alt_m=ALT_M, loiter_radius_m=150.0)])
    track = fly(aircraft, 200.0, until=lambda a: a.controller.current_seq == 5)
    return aircraft, track


@pytest.fixture(scope="module", params=[(0.0, 0.0), (4.0, -3.0)], ids=["still-air", "wind-5m_s"])
def square(request):
    return _square(request.param)


def _legs():
    starts = [(0.0, 0.0)] + CORNERS[:-1]
    return list(zip(range(1, 5), starts, CORNERS))


def test_square_crosstrack_rms_under_10_m_on_the_straights(square):
    """Straights: a leg's samples from 250 m after its start to 100 m before its end (the
    first 250 m are the recovery from a 90-degree corner flown at the minimum radius)."""
    _, track = square
    for seq, a, b in _legs():
        along = along_m(track, a, b)
        mask = (track.seq == seq) & (along > 250.0) & (along < SIDE_M - 100.0)
        assert mask.sum() > 200, f"leg {seq} has too few straight samples"
        xt = crosstrack_m(track, a, b, mask)
        assert math.sqrt(np.mean(xt**2)) < 10.0, f"leg {seq}"


def test_square_holds_altitude_and_airspeed_after_the_transient(square):
    _, track = square
    settled = track.t > 15.0
    assert track.seq[-1] == 5, "the square was not finished"
    assert np.max(np.abs(track.up[settled] - ALT_M)) < 5.0
    assert np.max(np.abs(track.airspeed[settled] - 20.0)) < 2.0


def _hairpin(roll_limit_deg: float | None = None):
    """A 150 deg turn at a waypoint with a 5 m acceptance radius: L1 asks for far more bank
    than 45 deg when the next leg starts."""
    aircraft = airborne()
    if roll_limit_deg is not None:
        assert aircraft.parameters.set("ROLL_LIMIT_DEG", roll_limit_deg) == pytest.approx(roll_limit_deg)
    back = (600.0 - 1000.0 * math.cos(math.radians(30.0)), 1000.0 * math.sin(math.radians(30.0)))
    start_auto(aircraft, [waypoint(600.0, 0.0, ALT_M, 5.0), waypoint(*back, ALT_M, 5.0)])
    return fly(aircraft, 75.0)


def test_turns_bank_to_roll_limit_deg():
    """ArduPlane limits the bank to ROLL_LIMIT_DEG only (ArduPilot/ardupilot ArduPlane/Attitude.cpp
    ``Plane::calc_nav_roll``: ``constrain(nav_controller->nav_roll_cd(), -roll_limit_cd,
    roll_limit_cd)``, then ``update_load_factor``, which at cruise allows 68 deg here). In the
    hairpin the demand sits at 45 deg and the airframe follows it; a cap below ROLL_LIMIT_DEG
    (the old 1.1 x minimum-turn-radius rule gave 22 deg) fails here."""
    track = _hairpin()
    assert np.max(np.abs(track.bank_demand)) == pytest.approx(ROLL_LIMIT_RAD, abs=1e-9)
    assert np.max(np.abs(track.roll)) > ROLL_LIMIT_RAD - math.radians(3.0)
    assert np.max(np.abs(track.roll)) < ROLL_LIMIT_RAD + math.radians(5.0)


def test_a_lower_roll_limit_set_live_caps_the_bank():
    """ROLL_LIMIT_DEG set through the parameter table applies from the next step: the same
    hairpin is then flown at 30 deg at most."""
    track = _hairpin(30.0)
    assert np.max(np.abs(track.bank_demand)) == pytest.approx(math.radians(30.0), abs=1e-9)
    assert math.radians(27.0) < np.max(np.abs(track.roll)) < math.radians(34.0)


@pytest.mark.parametrize("radius_m,clockwise", [(150.0, True), (250.0, False)])
def test_loiter_radius_within_10_percent(radius_m, clockwise):
    aircraft = airborne(wind_ne_m_s=(0.0, 3.0))
    signed = radius_m if clockwise else -radius_m
    start_auto(aircraft, [MissionStep(StepKind.LOITER_UNLIM, north_m=600.0, east_m=300.0, alt_m=120.0,
                                      loiter_radius_m=signed)])
    fly(aircraft, 90.0)  # capture
    track = fly(aircraft, 120.0)
    r = np.hypot(track.north - 600.0, track.east - 300.0)
    assert abs(r.mean() - radius_m) < 0.1 * radius_m
    assert np.all(np.abs(r - radius_m) < 0.1 * radius_m)
    rel_n, rel_e = track.north - 600.0, track.east - 300.0
    spin = np.mean(rel_n * track.v_east - rel_e * track.v_north)
    assert (spin > 0) == clockwise, "clockwise seen from above is north -> east"
    assert np.max(np.abs(track.up - 120.0)) < 5.0


def test_small_loiter_radius_is_flown_as_requested():
    """No radius floor: param3 = 60 m is circled at 60 m (34 deg of bank at 20 m/s). ArduPilot/
    ardupilot ArduPlane/navigation.cpp ``Plane::update_loiter`` uses the item's radius when it is
    over 1 m, and AP_L1_Control ``loiter_radius`` leaves it alone at sea level (NAVL1_LIM_BANK 0)."""
    aircraft = airborne()
    start_auto(aircraft, [MissionStep(StepKind.LOITER_UNLIM, north_m=500.0, alt_m=100.0, loiter_radius_m=60.0)])
    fly(aircraft, 90.0)
    track = fly(aircraft, 60.0)
    assert aircraft.controller.loiter_radius_m(60.0) == 60.0
    r = np.hypot(track.north - 500.0, track.east)
    assert abs(r.mean() - 60.0) < 6.0
    assert np.max(np.abs(track.roll)) < ROLL_LIMIT_RAD + math.radians(3.0)


def test_a_wide_corner_advances_by_the_finish_line():
    """ArduPilot/ardupilot ArduPlane/commands_logic.cpp ``Plane::verify_nav_wp``: a waypoint is
    done inside its acceptance radius OR once ``current_loc.past_interval_finish_line(prev_WP,
    next_WP)``. After a 90 deg corner onto a 120 m leg the aircraft overshoots and crosses the
    line through the next waypoint, perpendicular to the leg, well outside its 5 m radius: it
    must go on to the next item there rather than circle back."""
    aircraft = airborne()
    start_auto(aircraft, [waypoint(600.0, 0.0, ALT_M, 5.0), waypoint(600.0, 120.0, ALT_M, 5.0),
                          waypoint(600.0, 1500.0, ALT_M, 5.0)])
    reached = []
    track = fly(aircraft, 120.0, until=lambda a: reached.extend(a.controller.pop_reached()) or 2 in reached)
    assert 2 in reached
    assert track.east[-1] >= 120.0 - 1.0, "reached at the finish line"
    assert math.hypot(track.north[-1] - 600.0, track.east[-1] - 120.0) > 5.0, "outside the acceptance radius"


def test_loiter_turns_then_next_item_and_change_speed():
    aircraft = airborne()
    start_auto(aircraft, [
        MissionStep(StepKind.LOITER_TURNS, north_m=400.0, alt_m=100.0, loiter_radius_m=120.0, turns=2.0),
        MissionStep(StepKind.CHANGE_SPEED, airspeed_m_s=16.0),
        waypoint(400.0, 1500.0, 100.0),
    ])
    reached = []
    track = fly(aircraft, 240.0, until=lambda a: reached.extend(a.controller.pop_reached()) or a.controller.current_seq == 3)
    assert reached == [1]
    loop_s = 2 * math.pi * 120.0 / 20.0
    assert track.t[-1] > 2 * loop_s, "two turns take at least two loop periods"
    track = fly(aircraft, 40.0)
    assert aircraft.controller.airspeed_target_m_s == 16.0
    assert np.max(np.abs(track.airspeed[track.t > track.t[0] + 15.0] - 16.0)) < 2.0


def test_climb_on_a_leg_follows_the_slope_and_holds():
    aircraft = airborne()
    start_auto(aircraft, [waypoint(1200.0, 0.0, 140.0), waypoint(2400.0, 0.0, 140.0)])
    track = fly(aircraft, 130.0)
    assert np.max(np.abs(track.up[track.north > 1300.0] - 140.0)) < 5.0
    climb = np.diff(track.up) / np.diff(track.t)
    assert climb.max() < AutopilotParams().energy.max_climb_m_s + 1.0


def test_rtl_circles_home_at_rtl_altitude():
    aircraft = airborne(StartPose(east_m=1200.0, north_m=800.0, alt_agl_m=130.0, heading_rad=0.0))
    aircraft.control_step()
    aircraft.controller.set_mode(Mode.RTL)
    fly(aircraft, 150.0)
    track = fly(aircraft, 60.0)
    r = np.hypot(track.north, track.east)
    loiter = aircraft.controller.loiter_radius_m()
    assert loiter == abs(AutopilotParams().loiter_radius_m)
    assert np.all(np.abs(r - loiter) < 0.1 * loiter)
    assert np.max(np.abs(track.up - AutopilotParams().rtl_alt_m)) < 5.0


def test_mission_end_circles_the_last_waypoint_and_says_so():
    aircraft = airborne()
    start_auto(aircraft, [waypoint(600.0, 0.0, 100.0, acceptance_radius_m=20.0)])
    fly(aircraft, 40.0)
    assert aircraft.controller.mode == Mode.AUTO
    assert aircraft.controller.pop_messages() == ["Mission complete"]
    fly(aircraft, 60.0)
    track = fly(aircraft, 60.0)
    r = np.hypot(track.north - 600.0, track.east)
    assert np.all(np.abs(r - aircraft.controller.loiter_radius_m()) < 0.1 * aircraft.controller.loiter_radius_m())


def test_reupload_keeps_the_active_leg_until_set_current():
    """ArduPlane: after a re-upload the item in flight keeps its in-memory target."""
    aircraft = airborne()
    start_auto(aircraft, [waypoint(1500.0, 0.0, 100.0), waypoint(1500.0, 1500.0, 100.0)])
    fly(aircraft, 10.0)
    home = MissionStep(StepKind.HOME)
    aircraft.controller.set_mission([home, waypoint(0.0, 1500.0, 100.0), waypoint(1500.0, 1500.0, 100.0)])
    track = fly(aircraft, 20.0)
    assert np.max(np.abs(track.east)) < 5.0, "still flying the old leg north"
    assert aircraft.controller.jump_to_item(1)
    track = fly(aircraft, 40.0)
    assert track.east[-1] > 200.0, "now heading for the new item 1 (east)"
    assert aircraft.controller.current_seq == 1


def _turbulent_leg(seed: int):
    aircraft = airborne(wind_ne_m_s=(2.0, -3.0))
    aircraft.model.set_turbulence(5.0, seed)
    start_auto(aircraft, [waypoint(2000.0, 0.0, ALT_M)])
    return fly(aircraft, 80.0)


def test_turbulence_is_seeded_and_flown_through():
    """Dryden turbulence (5 m/s at 20 ft): the same seed gives the same flight, another seed
    another; the autopilot still holds the leg, the height and the airspeed."""
    a, b, c = _turbulent_leg(1), _turbulent_leg(1), _turbulent_leg(2)
    assert np.array_equal(a.east, b.east)
    assert not np.array_equal(a.east, c.east)
    settled = a.t > 15.0
    assert 0.05 < math.sqrt(np.mean(a.east[settled] ** 2)) < 10.0, "gusts push it about, a little"
    assert np.max(np.abs(a.up[settled] - ALT_M)) < 5.0
    assert np.max(np.abs(a.airspeed[settled] - 20.0)) < 3.0


def test_loiter_time_circles_for_its_time_then_goes_on():
    """The time counts from reaching the circle (ArduPilot/ardupilot ArduPlane/commands_logic.cpp
    ``verify_loiter_time``: the timer starts once ``reached_loiter_target()``, which is
    AP_L1_Control ``update_loiter``'s ``_WPcircle``: the circle law, not the capture, flies it)."""
    aircraft = airborne()
    start_auto(aircraft, [
        MissionStep(StepKind.LOITER_TIME, north_m=400.0, alt_m=100.0, loiter_radius_m=-130.0, loiter_time_s=45.0),
        waypoint(400.0, 1500.0, 100.0),
    ])
    reached = []
    capture = fly(aircraft, 100.0, until=lambda a: a.controller.reached_loiter_target)
    assert aircraft.controller.reached_loiter_target
    r0 = math.hypot(capture.north[-1] - 400.0, capture.east[-1])
    # heading for the centre, the PD circle demand turns toward the circle once the radial
    # error is below V * 2 damping / omega = 20 * 1.5 * 17 / (2 pi) = 81 m
    assert 130.0 + 70.0 < r0 < 130.0 + 85.0, "the circle law takes over 81 m outside the circle"
    track = fly(aircraft, 200.0, until=lambda a: reached.extend(a.controller.pop_reached()) or a.controller.current_seq == 2)
    assert reached == [1]
    assert abs((track.t[-1] - capture.t[-1]) - 45.0) < 0.1, "timed from reaching the circle"
    r = np.hypot(track.north - 400.0, track.east)
    assert np.mean(np.abs(r - 130.0) < 13.0) > 0.6, "and mostly on it"


def test_flying_into_the_ground_ends_with_an_error():
    aircraft = airborne(StartPose(east_m=0.0, north_m=0.0, alt_agl_m=30.0, heading_rad=0.0))
    start_auto(aircraft, [waypoint(3000.0, 0.0, -50.0)])
    with pytest.raises(AirframeError, match="hit the ground"):
        fly(aircraft, 120.0)
