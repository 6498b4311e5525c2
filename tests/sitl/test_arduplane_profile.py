"""The SITL's "arduplane" autopilot profile (sitl/arduplane.py), pinned against its sources.

Sources (ArduPilot/ardupilot): ``Tools/autotest/models/plane.parm`` (the parameters ArduPilot's own
SITL flies with), ``libraries/AP_TECS/AP_TECS.cpp`` and ``libraries/AP_L1_Control/AP_L1_Control.cpp``
var_info defaults, ``libraries/APM_Control/AP_RollController.cpp`` (``get_servo_out``: the roll-rate
limit RLL2SRV_RMAX), ``libraries/SITL/ServoModel.cpp`` (SIM_SERVO_SPEED 0.14 s),
``libraries/SITL/SIM_Plane.h`` coefficients and ``SIM_Plane.cpp`` (mass 2 kg): the sideslip ratio.
Reference figures: ArduPlane 4.7's own SITL on the standard square and the recorded default-mission
TIGRIS plan, measured in issue 28 part 4 (12.2 m square RMS; plan median 9.5 m, 90th percentile 21.6 m).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tigris_companion.bench.flight_check import (ARDUPILOT_BAND, ARDUPILOT_FIGURES, DEFAULT_PLAN, check_plan,
                                                 check_square, load_plan, pooled_rms_m, within_band)
from tigris_companion.config import load_mission
from tigris_companion.geo import Origin
from tigris_companion.sitl.arduplane import (ARDUPLANE, ArduPlaneLoops, RollController, ServoModel,
                                             sim_plane_bank_rad, sim_plane_sideslip_ratio)
from tigris_companion.sitl.flight import Aircraft, StartPose
from tigris_companion.sitl.flight_controller import AutopilotParams, FlightController
from tigris_companion.sitl.params import ParameterTable
from tigris_companion.sitl.runner import SitlSettings, autopilot_params

# name -> value, from plane.parm (line) or the library default it leaves alone
CITED = {
    "AIRSPEED_CRUISE": 22.0,  # plane.parm line 4
    "AIRSPEED_MIN": 10.0,  # line 14
    "AIRSPEED_MAX": 30.0,  # line 13
    "ROLL_LIMIT_DEG": 65.0,  # line 9, LIM_ROLL_CD 6500
    "WP_RADIUS": 50.0,  # line 51
    "WP_LOITER_RAD": 80.0,  # line 50
    "NAVL1_PERIOD": 15.0,  # line 66
    "NAVL1_DAMPING": 0.75,  # AP_L1_Control.cpp default
    "RLL2SRV_TCONST": 0.25,  # line 53
    "RLL2SRV_RMAX": 90.0,  # line 52
    "RLL_RATE_P": 0.3,  # line 57
    "RLL_RATE_I": 0.25,  # line 56
    "RLL_RATE_D": 0.01743,  # line 54
    "RLL_RATE_FF": 0.237212,  # line 55
    "TECS_CLMB_MAX": 5.0,  # AP_TECS.cpp default
    "TECS_SINK_MAX": 5.0,
    "TECS_TIME_CONST": 5.0,
    "TECS_INTEG_GAIN": 0.3,
    "SIM_SERVO_SPEED": 0.14,  # ServoModel.cpp default
}


def test_the_profiles_parameters_are_their_cited_values():
    mission = load_mission()
    table = ParameterTable(FlightController(autopilot_params(mission, ARDUPLANE)))
    for name, value in CITED.items():
        assert table.get(name) == pytest.approx(value), name
    airframe = ParameterTable(FlightController(autopilot_params(mission)))
    assert airframe.get("ROLL_LIMIT_DEG") == pytest.approx(45.0) and airframe.get("NAVL1_PERIOD") == 17.0
    assert autopilot_params(mission).profile == "airframe" and SitlSettings().profile == "airframe"


def test_an_unknown_profile_is_rejected():
    with pytest.raises(ValueError, match="profile 'px4'"):
        AutopilotParams(profile="px4")
    with pytest.raises(ValueError, match="profile 'px4'"):
        autopilot_params(load_mission(), "px4")


def test_sim_plane_sideslip_ratio_from_its_coefficients():
    """rho s |c_y_b| (|c_n_r| / c_n_b) b / (4 m) = 1.225 * 0.45 * 0.98 * 4 * 1.88 / 8 (SIM_Plane.h)."""
    assert sim_plane_sideslip_ratio() == pytest.approx(1.225 * 0.45 * 0.98 * 4.0 * 1.88 / 8.0)
    k = sim_plane_sideslip_ratio()
    for bank_deg in (5.0, 30.0, 65.0):
        b = math.radians(bank_deg)
        equivalent = sim_plane_bank_rad(b, k)
        # the same turn: g tan(equivalent) = g tan(bank) / (1 + k / cos(bank))
        assert math.tan(equivalent) == pytest.approx(math.tan(b) / (1.0 + k / math.cos(b)))
        assert sim_plane_bank_rad(-b, k) == pytest.approx(-equivalent)
    assert sim_plane_bank_rad(0.5, 0.0) == 0.5


def test_roll_controller_limits_the_demanded_rate_and_ramps_the_servo():
    loops = ArduPlaneLoops()
    c = RollController(loops)
    c.aileron(math.radians(60.0), 0.0, 0.7, 0.025, underspeed=False)
    assert c.desired_rate_rad_s == pytest.approx(math.radians(90.0)), "60 deg / 0.25 s = 240 deg/s, held at RMAX"
    c.aileron(math.radians(10.0), 0.0, 0.7, 0.025, underspeed=False)
    assert c.desired_rate_rad_s == pytest.approx(math.radians(40.0)), "below RMAX: error / TCONST"
    servo = ServoModel(0.14)
    servo.apply(0.0, 0.001)
    after = [servo.apply(1.0, 0.001) for _ in range(140)]  # 0.14 s of a unit step, in 1 ms steps
    assert after[-1] == pytest.approx(1.0 - math.exp(-1.0), abs=0.01), "a first-order lag of 0.14 s"


def _peak_roll_rate_deg_s(rmax_deg_s: float) -> float:
    """A 0 -> 60 deg bank step flown in JSBSim by the arduplane profile (sideslip mapping off)."""
    params = autopilot_params(load_mission(), ARDUPLANE)
    params = dataclasses.replace(params, arduplane=dataclasses.replace(params.arduplane, sideslip_ratio=0.0,
                                                                         roll_rmax_deg_s=rmax_deg_s))
    a = Aircraft(Origin(47.0, 8.0, 500.0), StartPose(0.0, 0.0, 300.0, 0.0), params=params)
    hold = lambda bank: (lambda ac: a.controller.hold(ac.nav, bank, 300.0, 22.0))  # noqa: E731
    for _ in range(80):  # 2 s wings level
        a.control_step(hold(0.0)(a))
    peak = 0.0
    for _ in range(120):  # 3 s of the step
        a.control_step(hold(math.radians(60.0))(a))
        peak = max(peak, abs(a.truth.roll_rate_rad_s))
    assert math.degrees(a.truth.roll_rad) == pytest.approx(60.0, abs=6.0), "the bank is reached"
    return math.degrees(peak)


def test_the_roll_rate_limit_limits_the_flown_roll_rate():
    limited = _peak_roll_rate_deg_s(30.0)
    free = _peak_roll_rate_deg_s(0.0)  # RMAX 0: no limit (get_servo_out)
    assert limited < 36.0, f"RMAX 30 deg/s flown at {limited:.0f} deg/s"
    assert free > 45.0, f"without a limit the step rolls at {free:.0f} deg/s"


def test_the_profile_tracks_the_square_like_ardupilots_sitl_and_worse_than_the_airframe():
    """Calm air: the square's pooled cross-track RMS within 0.67-1.5x ArduPlane 4.7 SITL's 12.2 m,
    and at least 3x the airframe profile's."""
    mission = load_mission()
    ap = pooled_rms_m(check_square(mission, autopilot_params(mission, ARDUPLANE), (0.0, 0.0)))
    own = pooled_rms_m(check_square(mission, autopilot_params(mission), (0.0, 0.0)))
    assert within_band(ap, ARDUPILOT_FIGURES["square_rms_m"]), f"{ap:.1f} m not in {ARDUPILOT_BAND}"
    assert ap > 3.0 * own, f"arduplane {ap:.1f} m, airframe {own:.1f} m"


def test_the_profile_flies_the_recorded_plan_like_ardupilots_sitl():
    mission = load_mission()
    items, path = load_plan(DEFAULT_PLAN)
    r = check_plan(mission, autopilot_params(mission, ARDUPLANE), (0.0, 0.0), items, path)
    assert r["finished"]
    assert within_band(r["median_m"], ARDUPILOT_FIGURES["plan_median_m"]), r["median_m"]
    assert within_band(r["p90_m"], ARDUPILOT_FIGURES["plan_p90_m"]), r["p90_m"]
    assert np.isfinite(r["max_m"])


def test_live_loop_parameters_reach_the_roll_controller():
    c = FlightController(autopilot_params(load_mission(), ARDUPLANE))
    table = ParameterTable(c)
    assert table.set("RLL2SRV_RMAX", 45.0) == 45.0
    assert c.roll_controller.loops.roll_rmax_deg_s == 45.0
    assert table.set("SIM_SERVO_SPEED", 0.3) == 0.3 and all(s.speed_s == 0.3 for s in c._servos)


def test_the_profile_from_the_command_lines_reaches_the_session(capsys):
    import argparse

    from tigris_companion.bench import flight_check
    from tigris_companion.commands.sitl import configure
    from tigris_companion.sitl.runner import SitlSession

    parser = argparse.ArgumentParser()
    configure(parser)
    args = parser.parse_args(["--profile", "arduplane", "--param", "WP_RADIUS=60"])
    settings = SitlSettings(mavlink_url="udpin:127.0.0.1:0", params=tuple(args.param), profile=args.profile)
    with SitlSession(load_mission(), settings) as s:
        assert s.aircraft.controller.p.profile == ARDUPLANE
        assert s.aircraft.parameters.get("ROLL_LIMIT_DEG") == pytest.approx(65.0), "plane.parm"
        assert s.aircraft.parameters.get("WP_RADIUS") == 60.0, "--param on top of the profile"
    assert parser.parse_args([]).profile == "airframe"
    for main in (lambda argv: parser.parse_args(argv), flight_check.main):
        with pytest.raises(SystemExit) as exit_:
            main(["--profile", "px4"])
        assert exit_.value.code == 2
        assert "invalid choice: 'px4'" in capsys.readouterr().err
