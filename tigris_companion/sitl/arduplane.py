"""The "arduplane" autopilot profile: ArduPlane 4.7's SITL set-up, as far as it shapes the track (pure).

The SITL has two autopilot profiles (``AutopilotParams.profile``):

- ``airframe`` (the default): the project's own loops, tuned for the tigris_uav airframe (roll time
  constant 0.4 s, 45 deg bank, L1 and mission logic every 40 Hz step, 30 ms servos). It tracks a plan
  better than ArduPilot's own SITL does (docs/sitl.md, "Autopilot profiles").
- ``arduplane``: what ArduPilot's SITL flies with ``sim_vehicle.py -v ArduPlane`` (the ``plane`` model
  and ``Tools/autotest/models/plane.parm``), carried over where it is a property of the autopilot or
  of the SITL harness rather than of the SIM_Plane airframe:

  * the parameters ``plane.parm`` sets (``PLANE_PARM`` below) and the library defaults it leaves alone
    (TECS, NAVL1_DAMPING, NAVL1_XTRACK_I, SCALING_SPEED);
  * navigation (L1, waypoint sequencing) at 10 Hz, its lateral demand held in between
    (``ArduPlane/Plane.cpp`` ``scheduler_tasks[]``: ``SCHED_TASK(navigate, 10, 150, 36)``);
  * ArduPlane's roll controller (``RollController`` below: angle error / RLL2SRV_TCONST limited to
    RLL2SRV_RMAX, then the AC_PID rate loop with plane.parm's RLL_RATE_* gains, speed-scaled);
  * the SITL's servo model: every surface through a first-order lag of SIM_SERVO_SPEED (0.14 s),
    on top of the airframe's own servos (``ServoModel`` below).

Units: angles in radians and rates in rad/s inside, except where a name says deg (ArduPilot's
controllers work in degrees and notional centidegrees of surface; the conversion is at one place each).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

AIRFRAME = "airframe"
ARDUPLANE = "arduplane"
PROFILES = (AIRFRAME, ARDUPLANE)

# Tools/autotest/models/plane.parm (ArduPilot/ardupilot), under the names sitl/params.py knows, in its
# units. plane.parm's line, and for the names it leaves alone the library default, is cited on each.
PLANE_PARM: tuple[tuple[str, float], ...] = (
    ("AIRSPEED_CRUISE", 22.0),  # plane.parm line 4: AIRSPEED_CRUISE 22.00
    ("AIRSPEED_MIN", 10.0),  # plane.parm line 14: AIRSPEED_MIN 10
    ("AIRSPEED_MAX", 30.0),  # plane.parm line 13: AIRSPEED_MAX 30
    ("ROLL_LIMIT_DEG", 65.0),  # plane.parm line 9: LIM_ROLL_CD 6500 (ROLL_LIMIT_DEG in 4.7)
    ("PTCH_LIM_MAX_DEG", 15.0),  # plane.parm line 8 LIM_PITCH_MAX 2500, overridden in auto by TECS_PITCH_MAX 15
    #   (AP_TECS.cpp var_info "PITCH_MAX" default 15; AP_TECS::_update_pitch_limits uses it when set)
    ("PTCH_LIM_MIN_DEG", -20.0),  # plane.parm line 7: LIM_PITCH_MIN -2000 (TECS_PITCH_MIN 0: "uses LIM_PITCH_MIN")
    ("WP_RADIUS", 50.0),  # plane.parm line 51: WP_RADIUS 50
    ("WP_LOITER_RAD", 80.0),  # plane.parm line 50: WP_LOITER_RAD 80
    ("NAVL1_PERIOD", 15.0),  # plane.parm line 66: NAVL1_PERIOD 15
    ("NAVL1_DAMPING", 0.75),  # AP_L1_Control.cpp var_info "DAMPING" default 0.75 (plane.parm leaves it)
    ("NAVL1_XTRACK_I", 0.02),  # AP_L1_Control.cpp var_info "XTRACK_I" default 0.02
    ("TECS_CLMB_MAX", 5.0),  # AP_TECS.cpp var_info "CLMB_MAX" default 5.0
    ("TECS_SINK_MAX", 5.0),  # AP_TECS.cpp var_info "SINK_MAX" default 5.0
    ("TECS_TIME_CONST", 5.0),  # AP_TECS.cpp var_info "TIME_CONST" default 5.0
    ("TECS_THR_DAMP", 0.5),  # AP_TECS.cpp var_info "THR_DAMP" default 0.5
    ("TECS_PTCH_DAMP", 0.3),  # AP_TECS.cpp var_info "PTCH_DAMP" default 0.3
    ("TECS_INTEG_GAIN", 0.3),  # AP_TECS.cpp var_info "INTEG_GAIN" default 0.3
)


@dataclass(frozen=True)
class ArduPlaneLoops:
    """ArduPlane's roll controller, navigation rate and the SITL servo model (used by the arduplane
    profile only; the airframe profile ignores this)."""

    nav_rate_hz: float = 10.0  # ArduPlane/Plane.cpp scheduler_tasks[]: SCHED_TASK(navigate, 10, 150, 36)
    roll_tconst_s: float = 0.25  # plane.parm line 53: RLL2SRV_TCONST 0.250000
    roll_rmax_deg_s: float = 90.0  # plane.parm line 52: RLL2SRV_RMAX 90 (AP_RollController::get_servo_out limit)
    rate_p: float = 0.3  # plane.parm line 57: RLL_RATE_P 0.3
    rate_i: float = 0.25  # plane.parm line 56: RLL_RATE_I 0.25
    rate_d: float = 0.017430  # plane.parm line 54: RLL_RATE_D 0.017430
    rate_ff: float = 0.237212  # plane.parm line 55: RLL_RATE_FF 0.237212
    rate_imax: float = 0.666  # AP_RollController constructor AC_PID::Defaults .imax = 0.666
    rate_filt_t_hz: float = 3.0  # AP_RollController constructor .filt_T_hz = 3.0 (target filter)
    rate_filt_d_hz: float = 12.0  # AP_RollController constructor .filt_D_hz = 12.0 (derivative filter)
    scaling_speed_m_s: float = 15.0  # SCALING_SPEED default (ArduPlane/config.h); Plane::calc_speed_scaler
    servo_speed_s: float = 0.14  # SIM_SERVO_SPEED default 0.14 (libraries/SITL/ServoModel.cpp var_info "SPEED")
    sideslip_ratio: float | None = None  # None: SIM_Plane's (sim_plane_sideslip_ratio()); 0: coordinated turns


# libraries/SITL/SIM_Plane.h, struct coefficient (the last_letter skywalker_2013 set), and the mass the
# SIM_Plane constructor sets (SIM_Plane.cpp Plane::Plane: mass = 2.0f).
SIM_PLANE = {"s": 0.45, "b": 1.88, "c_y_b": -0.98, "c_n_b": 0.25, "c_n_r": -1.0, "mass_kg": 2.0,
             "air_density": 1.225}


def sim_plane_sideslip_ratio(k: dict = SIM_PLANE) -> float:
    """How much of a turn's lateral acceleration SIM_Plane's sideslip takes back, per unit of it.

    ArduPlane's rudder in a steady turn is only KFF_RDDRMIX x aileron (plane.parm line 15: 0.5;
    ``Plane::calc_nav_yaw_coordinated``), since AP_YawController's YAW2SRV_DAMP and YAW2SRV_INT default
    to 0; the aileron holding a steady bank is near 0. So SIM_Plane's yaw moment balance
    (``Plane::getTorque``: c_n_b beta + c_n_r b r / (2 V) = 0) sets the sideslip beta =
    -(c_n_r / c_n_b) b r / (2 V), and its side force (``Plane::getForce``: qbar s c_y_b beta) pushes
    out of the turn: |Y| / m = k a with a = V r the turn's acceleration and
    k = rho s |c_y_b| (|c_n_r| / c_n_b) b / (4 m), independent of speed (0.51 for the plane model)."""
    return (k["air_density"] * k["s"] * abs(k["c_y_b"]) * abs(k["c_n_r"]) / k["c_n_b"] * k["b"]
            / (4.0 * k["mass_kg"]))


def sim_plane_bank_rad(bank_rad: float, ratio: float) -> float:
    """The coordinated bank [rad] that turns as SIM_Plane turns at bank_rad: with the side force k a
    outward, L sin(bank) - |Y| cos(bank) = m a and L cos(bank) + |Y| sin(bank) = m g give
    a = g tan(bank) / (1 + k / cos(bank)); the tigris airframe (coordinated) needs atan(a / g)."""
    if ratio <= 0.0:
        return bank_rad
    c = max(math.cos(bank_rad), 1e-3)
    return math.atan(math.tan(bank_rad) / (1.0 + ratio / c))


def _alpha(cutoff_hz: float, dt_s: float) -> float:
    """A first-order low-pass's step gain (AP_Math ``calc_lowpass_alpha_dt``): dt / (dt + 1 / (2 pi fc))."""
    if cutoff_hz <= 0.0:
        return 1.0
    return dt_s / (dt_s + 1.0 / (2.0 * math.pi * cutoff_hz))


def speed_scaler(loops: ArduPlaneLoops, airspeed_m_s: float, airspeed_min_m_s: float, airspeed_max_m_s: float) -> float:
    """``Plane::calc_speed_scaler`` (ArduPlane/Attitude.cpp): SCALING_SPEED / airspeed, within
    [min(0.5, SCALING_SPEED / (2 AIRSPEED_MAX)), max(2, SCALING_SPEED / (0.7 AIRSPEED_MIN))]."""
    s = loops.scaling_speed_m_s
    lo = min(0.5, s / (2.0 * airspeed_max_m_s))
    hi = max(2.0, s / (0.7 * max(airspeed_min_m_s, 5.0)))
    v = s / airspeed_m_s if airspeed_m_s > 1e-4 else hi
    return min(max(v, lo), hi)


class RollController:
    """ArduPlane's roll controller: ``AP_RollController::get_servo_out`` (desired rate = angle error /
    RLL2SRV_TCONST within +-RLL2SRV_RMAX) and ``AP_FW_Controller::run_rate_control`` (AC_PID on the
    rate, target and measurement scaled by scaler^2; FF scaled back to scaler; the integrator frozen
    while the output is at +-45 deg or the aircraft is below AIRSPEED_MIN). ``aileron`` returns the
    surface in [-1, 1] (ArduPilot's +-4500 notional centidegrees)."""

    def __init__(self, loops: ArduPlaneLoops):
        self.loops = loops
        self.desired_rate_rad_s = 0.0  # after the RMAX limit (what the rate loop is asked for)
        self._target = None  # AC_PID's filtered target (scaled)
        self._last_error = None
        self._derivative = 0.0
        self._integrator = 0.0
        self._last_out_deg = 0.0

    def aileron(self, bank_err_rad: float, roll_rate_rad_s: float, scaler: float, dt_s: float,
                underspeed: bool) -> float:
        lp = self.loops
        rate = bank_err_rad / max(lp.roll_tconst_s, 0.05)
        rmax = math.radians(lp.roll_rmax_deg_s)
        if rmax > 0:
            rate = min(max(rate, -rmax), rmax)
        self.desired_rate_rad_s = rate
        s2 = scaler * scaler
        target, measured = rate * s2, roll_rate_rad_s * s2
        # AC_PID::update_all: filter the target (FLTT), error unfiltered (FLTE 0), derivative filtered (FLTD)
        if self._target is None:
            self._target, self._last_error = target, target - measured
        else:
            self._target += _alpha(lp.rate_filt_t_hz, dt_s) * (target - self._target)
        error = self._target - measured
        d_raw = (error - self._last_error) / dt_s
        self._derivative += _alpha(lp.rate_filt_d_hz, dt_s) * (d_raw - self._derivative)
        self._last_error = error
        # AC_PID::update_i: integrate unless limited and the step would grow the integrator
        limit = abs(self._last_out_deg) >= 45.0 or underspeed
        step = error * lp.rate_i * dt_s
        if not limit or step * self._integrator < 0:
            self._integrator = min(max(self._integrator + step, -lp.rate_imax), lp.rate_imax)
        ff = lp.rate_ff * self._target / scaler  # get_ff_component / (scaler * eas2tas), EAS2TAS 1
        out_deg = math.degrees(ff + lp.rate_p * error + self._integrator + lp.rate_d * self._derivative)
        self._last_out_deg = out_deg
        return min(max(out_deg, -45.0), 45.0) / 45.0


class ServoModel:
    """The SITL's servo (``ServoModel::apply_simple_filter``, used when SIM_SERVO_DELAY and
    SIM_SERVO_FILTER are 0, their defaults): a first-order low-pass with cutoff 1 / (2 pi
    SIM_SERVO_SPEED), i.e. a lag of SIM_SERVO_SPEED seconds."""

    def __init__(self, speed_s: float):
        self.speed_s = speed_s
        self._value: float | None = None

    def apply(self, value: float, dt_s: float) -> float:
        if self.speed_s <= 0.0:
            return value
        if self._value is None:
            self._value = value
        else:
            self._value += _alpha(1.0 / (2.0 * math.pi * self.speed_s), dt_s) * (value - self._value)
        return self._value
