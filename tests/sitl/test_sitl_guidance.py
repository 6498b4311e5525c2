"""The SITL's guidance and mission rules against ArduPlane's source, without the airframe (pure).

Sources (ArduPilot/ardupilot): libraries/AP_L1_Control/AP_L1_Control.cpp (``update_waypoint``,
``update_loiter``, ``turn_distance``, ``nav_roll_cd``), ArduPlane/commands_logic.cpp
(``verify_nav_wp``, ``verify_loiter_time``), ArduPlane/navigation.cpp (``update_loiter``,
``update_loiter_update_nav``), ArduPlane/Attitude.cpp (``calc_nav_roll``, ``update_load_factor``),
libraries/AP_Mission/AP_Mission.cpp (``mavlink_int_to_mission_cmd``: NAV_WAYPOINT param2 ->
low byte of p1, LOITER_UNLIM |param3| and ``loiter_ccw``).
"""

from __future__ import annotations

import math

import pytest

from tigris_companion.sitl.flight_controller import FlightController, MissionStep, Mode, NavState, StepKind
from tigris_companion.sitl.guidance import L1Controller, L1Params, nav_roll_rad, turn_distance_m
from tigris_companion.sitl.params import ParameterError, ParameterTable

V = 20.0
L1_AT_V = 0.75 * 17.0 * V / math.pi  # 81.2 m
K_L1 = 4.0 * 0.75**2


def nav(north_m=0.0, east_m=0.0, heading_deg=0.0, speed_m_s=V, airspeed_m_s=V, pitch_rad=0.0) -> NavState:
    h = math.radians(heading_deg)
    return NavState(north_m=north_m, east_m=east_m, up_m=100.0, north_m_s=speed_m_s * math.cos(h),
                    east_m_s=speed_m_s * math.sin(h), up_m_s=0.0, airspeed_m_s=airspeed_m_s, roll_rad=0.0,
                    pitch_rad=pitch_rad, heading_rad=h, roll_rate_rad_s=0.0, pitch_rate_rad_s=0.0,
                    yaw_rate_rad_s=0.0, beta_rad=0.0)


def wp(north_m, east_m, acceptance_m=0.0) -> MissionStep:
    return MissionStep(StepKind.WAYPOINT, north_m=north_m, east_m=east_m, alt_m=100.0, acceptance_radius_m=acceptance_m)


def auto(steps, state: NavState) -> FlightController:
    """A controller in AUTO whose first item is a waypoint where the aircraft is, so that the
    following legs are flown with crosstrack (``set_next_WP``: prev_WP = the last waypoint)."""
    c = FlightController()
    c.set_mission([MissionStep(StepKind.HOME), wp(state.north_m, state.east_m)] + steps)
    c.set_mode(Mode.AUTO)
    c.update(state)
    assert c.pop_reached() == [1]
    return c


# --- AP_L1_Control --------------------------------------------------------------------------

def test_defaults_are_arduplanes_navl1():
    """NAVL1_PERIOD 17, NAVL1_DAMPING 0.75, NAVL1_XTRACK_I 0.02 (ArduPlane's defaults)."""
    assert L1Params() == L1Params(period_s=17.0, damping=0.75, xtrack_i_gain=0.02)


@pytest.mark.parametrize("wp_radius,angle,expected", [
    (90.0, 90.0, L1_AT_V), (90.0, 135.0, L1_AT_V), (50.0, 90.0, 50.0), (90.0, 45.0, L1_AT_V / 2),
    (90.0, -45.0, L1_AT_V / 2), (90.0, 0.0, 0.0),
])
def test_turn_distance(wp_radius, angle, expected):
    """``turn_distance(wp_radius, turn_angle)``: min(wp_radius, L1) for turns of 90 deg or more,
    scaled by |angle| / 90 below."""
    assert turn_distance_m(L1Params(), V, wp_radius, angle) == pytest.approx(expected)


def test_update_waypoint_right_of_the_leg_turns_left_with_the_l1_law():
    """Parallel to a north leg 20 m east of it: Nu = asin(20 / L1), a = K V^2 / L1 sin(Nu)
    to the left."""
    lat = L1Controller(L1Params(xtrack_i_gain=0.0)).update_waypoint((500.0, 20.0), (V, 0.0), 0.0, (0.0, 0.0),
                                                                   (2000.0, 0.0), 0.025)
    assert lat.crosstrack_m == pytest.approx(20.0)
    assert lat.accel_m_s2 == pytest.approx(-K_L1 * V * V / L1_AT_V * (20.0 / L1_AT_V))


def test_update_waypoint_capture_angle_is_limited_to_45_deg():
    """Far off the leg, sin(Nu1) is held at 0.7071: flying along the leg 500 m west of it the
    demand is K V^2 / L1 sin(45 deg) to the right."""
    lat = L1Controller(L1Params(xtrack_i_gain=0.0)).update_waypoint((500.0, -500.0), (V, 0.0), 0.0, (0.0, 0.0),
                                                                   (2000.0, 0.0), 0.025)
    assert lat.accel_m_s2 == pytest.approx(K_L1 * V * V / L1_AT_V * 0.7071, rel=1e-4)


def test_update_waypoint_behind_a_flies_to_a_and_past_b_flies_to_b():
    """Behind a +-135 deg arc about A and farther than L1: head for A; more than 3 s of ground
    speed past B: head for B. Here both are dead ahead, so the demand is 0, where the leg law
    would turn toward the line 300 m to the east."""
    for pos, target in (((-400.0, 300.0), (0.0, 0.0)), ((1100.0, 300.0), (1000.0, 0.0))):
        d = (target[0] - pos[0], target[1] - pos[1])
        u = (d[0] / math.hypot(*d), d[1] / math.hypot(*d))
        lat = L1Controller().update_waypoint(pos, (V * u[0], V * u[1]), math.atan2(u[1], u[0]), (0.0, 0.0),
                                             (1000.0, 0.0), 0.025)
        assert lat.accel_m_s2 == pytest.approx(0.0, abs=1e-9), pos


def test_crosstrack_integrator_builds_within_5_deg_and_is_clamped():
    """NAVL1_XTRACK_I: Nu1 is integrated while |Nu1| < 5 deg, within +-0.1 rad."""
    l1 = L1Controller()
    args = ((500.0, 2.0), (V, 0.0), 0.0, (0.0, 0.0), (2000.0, 0.0))
    first = l1.update_waypoint(*args, 0.1).accel_m_s2
    for _ in range(5000):
        last = l1.update_waypoint(*args, 0.1).accel_m_s2
    assert last < first < 0.0, "the integrator pushes harder toward the leg"
    nu1 = math.asin(-2.0 / L1_AT_V)
    assert last == pytest.approx(K_L1 * V * V / L1_AT_V * math.sin(nu1 - 0.1))


def test_update_loiter_on_the_circle_flies_the_circle_law():
    """On a 150 m circle, tangent, clockwise: ``_WPcircle`` and a = V^2 / R to the right."""
    lat = L1Controller().update_loiter((0.0, -150.0), (V, 0.0), 0.0, (0.0, 0.0), 150.0, clockwise=True)
    assert lat.on_circle
    assert lat.accel_m_s2 == pytest.approx(V * V / 150.0)
    ccw = L1Controller().update_loiter((0.0, 150.0), (V, 0.0), 0.0, (0.0, 0.0), 150.0, clockwise=False)
    assert ccw.on_circle and ccw.accel_m_s2 == pytest.approx(-V * V / 150.0)


def test_update_loiter_far_outside_captures():
    """Far outside, flying past the circle: the capture law (turn toward the centre), not the circle."""
    lat = L1Controller().update_loiter((0.0, -1000.0), (V, 0.0), 0.0, (0.0, 0.0), 150.0, clockwise=True)
    assert not lat.on_circle
    assert lat.accel_m_s2 > 0.0


def test_nav_roll_is_atan_of_the_demand_times_cos_pitch():
    assert nav_roll_rad(9.80665, 0.0) == pytest.approx(math.radians(45.0))
    assert nav_roll_rad(9.80665, math.radians(10.0)) == pytest.approx(math.radians(45.0) * math.cos(math.radians(10.0)))


# --- the bank limit (calc_nav_roll, update_load_factor) -------------------------------------

@pytest.mark.parametrize("limit_deg", [45.0, 30.0, 20.0])
def test_bank_demand_is_held_at_roll_limit_deg_and_nothing_lower(limit_deg):
    """Flying away from the next waypoint, L1 asks for its most, K V^2 / L1 = 11.1 m/s^2
    (48.5 deg) at 20 m/s: the bank demand is exactly ROLL_LIMIT_DEG (a cap below it, such as a
    minimum-turn-radius rule, fails here)."""
    state = nav(0.0, 0.0, heading_deg=180.0)
    c = auto([wp(0.0, 2000.0)], state)
    ParameterTable(c).set("ROLL_LIMIT_DEG", limit_deg)
    c.update(state)
    assert abs(c.bank_demand_rad) == pytest.approx(math.radians(limit_deg))


@pytest.mark.parametrize("airspeed,expected_deg", [(13.0, math.degrees(math.acos((12.0 / 13.0) ** 2))), (11.0, 25.0)])
def test_stall_prevention_limits_the_bank_at_low_airspeed(airspeed, expected_deg):
    """``update_load_factor``: the load factor may reach V / AIRSPEED_MIN (12 m/s), so the bank is
    held within acos((AIRSPEED_MIN / V)^2), at least 25 deg; below AIRSPEED_MIN, 25 deg."""
    state = nav(0.0, 0.0, heading_deg=180.0, speed_m_s=airspeed, airspeed_m_s=airspeed)
    c = auto([wp(0.0, 2000.0)], state)
    c.update(state)
    assert abs(c.bank_demand_rad) == pytest.approx(math.radians(expected_deg))


# --- verify_nav_wp ---------------------------------------------------------------------------

def test_waypoint_is_reached_inside_its_acceptance_radius():
    c = auto([wp(1000.0, 0.0, acceptance_m=10.0), wp(1000.0, 1000.0)], nav())
    c.update(nav(989.0, 0.0))
    assert c.pop_reached() == []
    c.update(nav(991.0, 0.0))
    assert c.pop_reached() == [2] and c.current_seq == 3


def test_a_wide_waypoint_is_reached_at_the_finish_line():
    """``past_interval_finish_line(prev_WP, next_WP)``: 200 m beside the waypoint, far outside its
    10 m radius, the item is done as soon as the aircraft crosses the line through it
    perpendicular to the leg (and not before)."""
    c = auto([wp(1000.0, 0.0, acceptance_m=10.0), wp(1000.0, 1000.0)], nav())
    c.update(nav(999.0, 200.0))
    assert c.pop_reached() == []
    c.update(nav(1000.5, 200.0))
    assert c.pop_reached() == [2] and c.current_seq == 3


@pytest.mark.parametrize("next_ne,turn_m", [((1000.0, 1000.0), L1_AT_V), ((1000.0 + 1000.0 * math.cos(math.radians(30.0)),
                                                                           1000.0 * math.sin(math.radians(30.0))), L1_AT_V / 3)])
def test_acceptance_radius_0_anticipates_the_turn(next_ne, turn_m):
    """param2 = 0: the next leg starts ``turn_distance(WP_RADIUS, next_turn_angle)`` before the
    waypoint, the angle from ``setup_turn_angle`` (90 deg here: min(90, L1) = 81 m; 30 deg: 27 m)."""
    c = auto([wp(1000.0, 0.0), wp(*next_ne)], nav())
    c.update(nav(1000.0 - turn_m - 1.0, 0.0))
    assert c.pop_reached() == []
    c.update(nav(1000.0 - turn_m + 1.0, 0.0))
    assert c.pop_reached() == [2]


def test_wp_radius_smaller_than_l1_sets_the_turn_distance():
    c = auto([wp(1000.0, 0.0), wp(1000.0, 1000.0)], nav())
    ParameterTable(c).set("WP_RADIUS", 30.0)
    c.update(nav(969.0, 0.0))
    assert c.pop_reached() == []
    c.update(nav(971.0, 0.0))
    assert c.pop_reached() == [2]


# --- loiters ---------------------------------------------------------------------------------

def test_loiter_far_ahead_is_flown_to_along_the_leg_then_circled():
    """``update_loiter_update_nav``: in AUTO with crosstrack, a loiter not yet reached and more
    than 3 radii away is flown to with ``update_waypoint(prev_WP, next_WP)``; nearer, the circle law."""
    loiter = MissionStep(StepKind.LOITER_UNLIM, north_m=2000.0, east_m=0.0, alt_m=100.0, loiter_radius_m=150.0)
    far = nav(1000.0, 30.0)
    c = auto([loiter], nav())
    c.update(far)
    leg = L1Controller().update_waypoint((1000.0, 30.0), (V, 0.0), 0.0, (0.0, 0.0), (2000.0, 0.0), c.dt_s)
    assert c.crosstrack_m == pytest.approx(leg.crosstrack_m)
    near = nav(2000.0, -150.0)
    c.update(near)
    assert c.reached_loiter_target
    assert c.crosstrack_m == pytest.approx(0.0)


@pytest.mark.parametrize("param3,wp_loiter_rad,radius,clockwise", [
    (-150.0, 60.0, 150.0, False), (150.0, -60.0, 150.0, True), (0.0, 80.0, 80.0, True), (0.0, -80.0, 80.0, False),
    (-0.5, 80.0, 80.0, False),
])
def test_loiter_radius_and_direction(param3, wp_loiter_rad, radius, clockwise):
    """Radius |param3|, or |WP_LOITER_RAD| when at most 1 m; counter-clockwise when param3 < 0
    (``loiter_ccw``) or, for the default radius, when WP_LOITER_RAD < 0 (``Plane::update_loiter``)."""
    c = FlightController()
    ParameterTable(c).set("WP_LOITER_RAD", wp_loiter_rad)
    c.set_mission([MissionStep(StepKind.HOME), MissionStep(StepKind.LOITER_UNLIM, north_m=500.0, loiter_radius_m=param3)])
    c.set_mode(Mode.AUTO)
    c.update(nav())
    # on the circle's east (clockwise) or west (counter-clockwise) edge, flying south along it:
    # the circle law turns right (clockwise) or left at V^2 / R
    east = radius if clockwise else -radius
    c.update(nav(500.0, east, heading_deg=180.0))
    assert c.reached_loiter_target
    assert c.crosstrack_m == pytest.approx(0.0, abs=1e-6)
    assert c.bank_demand_rad == pytest.approx(math.atan(V * V / radius / 9.80665) * (1 if clockwise else -1))
    assert c.loiter_radius_m(param3) == radius


# --- the parameter table ---------------------------------------------------------------------

def test_parameter_table_reads_sets_and_rejects():
    c = FlightController()
    table = ParameterTable(c)
    assert {"ROLL_LIMIT_DEG", "NAVL1_PERIOD", "NAVL1_DAMPING", "WP_RADIUS", "WP_LOITER_RAD",
            "AIRSPEED_CRUISE", "AIRSPEED_MIN"} <= set(table.names())
    assert table.get("ROLL_LIMIT_DEG") == pytest.approx(45.0)
    assert table.get("NAVL1_PERIOD") == 17.0
    assert table.set("NAVL1_PERIOD", 15) == 15.0
    assert c.l1.p.period_s == 15.0, "applied live to the L1 controller"
    assert table.set("TECS_CLMB_MAX", 4.0) == 4.0 and c.energy.p.max_climb_m_s == 4.0
    assert table.set("AIRSPEED_CRUISE", 22.0) == 22.0 and c.airspeed_target_m_s == 22.0
    with pytest.raises(ParameterError, match="unknown parameter 'ROLL_LIMIT'"):
        table.set("ROLL_LIMIT", 45.0)
    with pytest.raises(ParameterError, match=r"NAVL1_DAMPING: 2.0 is outside \[0.6, 1\]"):
        table.set("NAVL1_DAMPING", 2.0)
    with pytest.raises(ParameterError, match="unknown parameter"):
        table.get("NOPE")
    assert table.get("NAVL1_DAMPING") == 0.75, "a rejected value changes nothing"
    for name in table.names():
        assert table.set(name, table.get(name)) == pytest.approx(table.get(name)), name
