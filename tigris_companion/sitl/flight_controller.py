"""An ArduPlane-like flight controller over the airframe: modes, mission sequencing, loops (pure).

Layers, outermost first: mode / mission logic picks a leg or a circle and a height and
airspeed target (ArduPlane's ``verify_nav_wp``, ``update_loiter``, ``setup_turn_angle``); L1
guidance (``sitl/guidance.py``, after AP_L1_Control) turns that into a lateral acceleration,
hence a bank angle limited to ROLL_LIMIT_DEG and by stall prevention (``calc_nav_roll``,
``update_load_factor``); TECS turns height and speed into pitch and throttle; roll and pitch
rate loops drive the surfaces. Stepped at a fixed rate by the caller; no clocks, no I/O.

Two profiles (``AutopilotParams.profile``): "airframe" (the default: the loops here, navigation every
step) and "arduplane" (sitl/arduplane.py: ArduPlane SITL's plane.parm, navigation at 10 Hz, ArduPlane's
roll controller, the SITL servo model and SIM_Plane's uncoordinated turns).

Positions are local (north_m, east_m) about home (the mission origin); heights are metres
above home. Mission indices are MAVLink mission seq numbers: seq 0 is home, as on ArduPilot.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from tigris_companion.angles import wrap_pi
from tigris_companion.sitl.arduplane import (AIRFRAME, ARDUPLANE, PROFILES, ArduPlaneLoops, RollController, ServoModel,
                                             sim_plane_bank_rad, sim_plane_sideslip_ratio, speed_scaler)
from tigris_companion.sitl.energy import G_M_S2, EnergyController, EnergyParams
from tigris_companion.sitl.guidance import L1Controller, L1Params, LateralDemand, nav_roll_rad, turn_distance_m

ROLL_FLOOR_RAD = math.radians(25.0)  # update_load_factor always allows this much bank
LOITER_TRACK_FACTOR = 3.0  # update_loiter_update_nav: a loiter farther than 3 radii is flown to as a leg
NO_TURN_ANGLE_DEG = 90.0  # setup_turn_angle when the next leg is unknown


class Mode(enum.IntEnum):
    """ArduPlane custom_mode numbers of the modes this autopilot flies."""

    AUTO = 10
    RTL = 11
    LOITER = 12
    GUIDED = 15


class StepKind(enum.Enum):
    """What a mission item asks for, as far as this autopilot is concerned."""

    HOME = "home"  # seq 0
    WAYPOINT = "waypoint"  # MAV_CMD_NAV_WAYPOINT (16)
    LOITER_UNLIM = "loiter_unlim"  # MAV_CMD_NAV_LOITER_UNLIM (17)
    LOITER_TURNS = "loiter_turns"  # MAV_CMD_NAV_LOITER_TURNS (18)
    LOITER_TIME = "loiter_time"  # MAV_CMD_NAV_LOITER_TIME (19)
    RETURN_TO_LAUNCH = "rtl"  # MAV_CMD_NAV_RETURN_TO_LAUNCH (20)
    CHANGE_SPEED = "change_speed"  # MAV_CMD_DO_CHANGE_SPEED (178)
    IGNORED = "ignored"  # anything else: skipped, as ArduPlane skips what it cannot do


@dataclass(frozen=True)
class MissionStep:
    """One mission item in local coordinates.

    acceptance_radius_m 0 means ArduPlane's turn distance (from WP_RADIUS and the next turn);
    loiter_radius_m 0 means WP_LOITER_RAD, and its sign is the direction (negative
    counter-clockwise, as in MAVLink's param3).
    """

    kind: StepKind
    north_m: float = 0.0
    east_m: float = 0.0
    alt_m: float = 0.0  # above home; with `terrain`, above the terrain
    terrain: bool = False  # a terrain-frame item (MAV_FRAME_GLOBAL_TERRAIN_ALT(_INT))
    acceptance_radius_m: float = 0.0
    loiter_radius_m: float = 0.0
    turns: float = 0.0
    loiter_time_s: float = 0.0
    airspeed_m_s: float | None = None


@dataclass(frozen=True)
class NavState:
    """What the autopilot senses (true values in the SITL), local frame about home."""

    north_m: float
    east_m: float
    up_m: float
    north_m_s: float
    east_m_s: float
    up_m_s: float
    airspeed_m_s: float
    roll_rad: float
    pitch_rad: float
    heading_rad: float
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    yaw_rate_rad_s: float
    beta_rad: float


@dataclass(frozen=True)
class Controls:
    aileron: float
    elevator: float
    rudder: float
    throttle: float


@dataclass(frozen=True)
class AutopilotParams:
    """Limits and defaults; each field names the ArduPlane parameter it stands for (the
    parameter table in ``sitl/params.py`` reads and sets them under those names)."""

    airspeed_m_s: float = 20.0  # AIRSPEED_CRUISE
    airspeed_min_m_s: float = 12.0  # AIRSPEED_MIN: stall prevention limits the bank below airspeed / this
    airspeed_max_m_s: float = 28.0  # AIRSPEED_MAX: DO_CHANGE_SPEED is accepted within [MIN, MAX]
    bank_limit_rad: float = math.radians(45.0)  # ROLL_LIMIT_DEG
    wp_radius_m: float = 90.0  # WP_RADIUS: the turn distance when an item's acceptance radius is 0
    loiter_radius_m: float = 60.0  # WP_LOITER_RAD: radius when an item's is 0; negative: counter-clockwise
    rtl_alt_m: float = 100.0  # RTL_ALTITUDE above home
    terrain_lookahead_m: float = 2000.0  # TERRAIN_LOOKAHD (ArduPlane Parameters.cpp default)
    terrain_spacing_m: float = 100.0  # TERRAIN_SPACING, the terrain grid (AP_Terrain default)
    l1: L1Params = field(default_factory=L1Params)  # NAVL1_PERIOD, NAVL1_DAMPING, NAVL1_XTRACK_I
    energy: EnergyParams = field(default_factory=EnergyParams)  # TECS_*, PTCH_LIM_*
    # inner loops
    roll_time_const_s: float = 0.4
    roll_rate_max_rad_s: float = math.radians(60.0)
    roll_ff: float = 0.35  # aileron per rad/s of roll rate demand
    roll_p: float = 0.15
    roll_i: float = 0.1
    pitch_time_const_s: float = 0.5
    pitch_ff: float = 0.35  # elevator (nose-up) per rad/s of pitch rate demand
    pitch_p: float = 0.25
    pitch_i: float = 0.6  # elevator per rad of pitch error per second
    yaw_beta_gain: float = 2.0  # rudder per rad of sideslip
    yaw_rate_gain: float = 0.2  # rudder per rad/s of yaw-rate error from a coordinated turn
    # "airframe": the loops above, navigation every step; "arduplane": ArduPlane's SITL set-up
    # (sitl/arduplane.py: navigation at 10 Hz, AP_RollController, the SITL servo model)
    profile: str = AIRFRAME
    arduplane: ArduPlaneLoops = field(default_factory=ArduPlaneLoops)  # the arduplane profile's loops

    def __post_init__(self):
        if self.profile not in PROFILES:
            raise ValueError(f"profile {self.profile!r} is not one of {', '.join(PROFILES)}")


@dataclass
class _Loiter:
    north_m: float
    east_m: float
    alt_m: float
    radius_m: float
    clockwise: bool
    terrain: bool = False  # alt_m is above the terrain under the aircraft
    started: bool = False  # update_loiter's loiter.start_time_ms != 0: reached the circle (or passed the point)


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _line_proportion(pos, a, b) -> float:
    """``Location::line_path_proportion``: how far along a -> b pos is (0 at a, 1 at b; 1 when
    a and b coincide)."""
    ab = (b[0] - a[0], b[1] - a[1])
    d2 = ab[0] * ab[0] + ab[1] * ab[1]
    if d2 < 1e-3:
        return 1.0
    return ((pos[0] - a[0]) * ab[0] + (pos[1] - a[1]) * ab[1]) / d2


class FlightController:
    """Modes, mission sequencing and the control loops, stepped at ``rate_hz``."""

    def __init__(self, params: AutopilotParams = AutopilotParams(), rate_hz: float = 40.0,
                 initial_mode: Mode = Mode.LOITER, ground_up_m: Callable[[float, float], float] | None = None):
        """``ground_up_m(north_m, east_m)``: the terrain's height above home (the autopilot's terrain
        data); None: no terrain data, and terrain-frame items are flown as heights above home."""
        self.p = params
        self.ground_up_m = ground_up_m
        self.dt_s = 1.0 / rate_hz
        self.energy = EnergyController(params.energy)
        self.l1 = L1Controller(params.l1)
        self.mode = Mode(initial_mode)  # entered properly at the first update, when the position is known
        self.mission: list[MissionStep] = [MissionStep(StepKind.HOME)]
        self.current_seq = 1
        self.crosstrack_m = 0.0
        self.bank_demand_rad = 0.0
        self._new_airspeed_m_s: float | None = None  # DO_CHANGE_SPEED's target (new_airspeed_cm)
        self._reached: list[int] = []
        self._messages: list[str] = []
        self._active: MissionStep | None = None  # the item being flown (survives a re-upload)
        self._prev_ne: tuple[float, float] | None = None
        self._prev_alt_m = 0.0
        self._prev_terrain_alt_m = 0.0  # the previous waypoint's (or the leg start's) height above the terrain
        self._crosstrack = False  # auto_state.crosstrack: the leg runs from prev_WP (else from here)
        self._next_turn_angle_deg = NO_TURN_ANGLE_DEG
        self._loiter: _Loiter | None = None
        self._turns_angle_rad = 0.0
        self._turns_last_bearing: float | None = None
        self._loiter_time_s = 0.0
        self._guided: tuple[float, float, float] | None = None
        self._mission_done = False
        self._state: NavState | None = None
        self._roll_integ = 0.0
        self._pitch_integ = 0.0
        self._init_profile()

    def _init_profile(self) -> None:
        """The arduplane profile's state: navigation every nav_steps control steps (ArduPlane's 10 Hz
        ``navigate``), its demand held in between; the roll controller and the servo models."""
        self._nav_steps = 1
        self._nav_dt_s = self.dt_s
        self._nav_count = 0
        self._nav_held: tuple[LateralDemand, float] | None = None
        if self.p.profile == ARDUPLANE:
            self.roll_controller = RollController(self.p.arduplane)
            self._servos = tuple(ServoModel(self.p.arduplane.servo_speed_s) for _ in range(3))
            self._apply_loops()

    def _apply_loops(self) -> None:
        """The arduplane profile's loop settings, live (the loops keep their state)."""
        loops = self.p.arduplane
        self._nav_steps = max(1, int(round(1.0 / (self.dt_s * loops.nav_rate_hz))))
        self._nav_dt_s = self._nav_steps * self.dt_s
        self.roll_controller.loops = loops
        for servo in self._servos:
            servo.speed_s = loops.servo_speed_s
        self._sideslip_ratio = sim_plane_sideslip_ratio() if loops.sideslip_ratio is None else loops.sideslip_ratio

    def set_params(self, params: AutopilotParams) -> None:
        """Apply new parameters from the next step on (the loops keep their state)."""
        profile_changed = params.profile != self.p.profile
        self.p = params
        self.energy.p = params.energy
        self.l1.p = params.l1
        if profile_changed:
            self._init_profile()
        elif params.profile == ARDUPLANE:
            self._apply_loops()

    @property
    def airspeed_target_m_s(self) -> float:
        """AIRSPEED_CRUISE, or DO_CHANGE_SPEED's target, within [AIRSPEED_MIN, AIRSPEED_MAX]
        (``Plane::calc_airspeed_errors``)."""
        target = self._new_airspeed_m_s or self.p.airspeed_m_s
        return _clamp(target, self.p.airspeed_min_m_s, self.p.airspeed_max_m_s)

    # --- commands -------------------------------------------------------------------------

    def _here(self) -> tuple[float, float, float]:
        s = self._state
        return s.north_m, s.east_m, s.up_m

    def set_mode(self, mode: Mode) -> None:
        """Enter a mode (as MAV_CMD_DO_SET_MODE would); the mode's target is set from here
        (before the first update, from where the first update finds the aircraft)."""
        self.mode = Mode(mode)
        if self._state is None:
            return
        here = self._here()
        self._loiter = None
        if mode == Mode.AUTO:
            self._start_item(self.current_seq, here)
        elif mode == Mode.LOITER:
            self._loiter = self._circle(here[0], here[1], here[2], 0.0)
        elif mode == Mode.RTL:
            self._loiter = self._circle(0.0, 0.0, self.p.rtl_alt_m, 0.0)
        elif mode == Mode.GUIDED:
            target = self._guided or here
            self._loiter = self._circle(target[0], target[1], target[2], 0.0)

    def set_guided_target(self, north_m: float, east_m: float, alt_m: float) -> None:
        """Fly to a point and circle it (GUIDED); switches to GUIDED as ArduPlane does."""
        self._guided = (north_m, east_m, alt_m)
        self.set_mode(Mode.GUIDED)

    def set_mission(self, steps: list[MissionStep]) -> None:
        """Replace the stored mission. The item being flown keeps its target until it is
        reached or `jump_to_item` is called; the current index survives (as ArduPlane)."""
        if not steps or steps[0].kind is not StepKind.HOME:
            raise ValueError("a mission starts with the home item at seq 0")
        self.mission = list(steps)
        self._mission_done = False

    def jump_to_item(self, seq: int) -> bool:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT: fly item seq next (from here).

        Outside AUTO the index is only stored (and reported); AUTO starts from it.
        """
        if not 0 <= seq < len(self.mission):
            return False
        seq = max(seq, 1)
        self.current_seq = seq
        self._mission_done = False
        if self.mode == Mode.AUTO and self._state is not None:
            self._start_item(seq, self._here())
        else:
            self._active = None
        return True

    @property
    def reached_loiter_target(self) -> bool:
        """The circle being flown has been reached (the circle law flies it, or its centre was
        passed): ``Plane::reached_loiter_target`` / ``loiter.start_time_ms != 0``."""
        return self._loiter is not None and self._loiter.started

    @property
    def mission_complete(self) -> bool:
        """AUTO has flown past the last item (and circles there)."""
        return self._mission_done

    def pop_reached(self) -> list[int]:
        """Mission seqs reached since the last call (for MISSION_ITEM_REACHED)."""
        out, self._reached = self._reached, []
        return out

    def pop_messages(self) -> list[str]:
        """Operator messages since the last call (for STATUSTEXT)."""
        out, self._messages = self._messages, []
        return out

    # --- mission sequencing ---------------------------------------------------------------

    def loiter_radius_m(self, requested_m: float = 0.0) -> float:
        """The radius circled for a requested one [m]: |requested|, or |WP_LOITER_RAD| when that
        is at most 1 m (``Plane::update_loiter``). Nothing raises it: the bank limit is
        ROLL_LIMIT_DEG alone, and a radius the aircraft cannot fly is flown wide."""
        return abs(requested_m) if abs(requested_m) > 1.0 else abs(self.p.loiter_radius_m)

    def _circle(self, north_m: float, east_m: float, alt_m: float, signed_radius_m: float) -> _Loiter:
        """A circle about a point: counter-clockwise when the item's radius is negative
        (AP_Mission's ``loiter_ccw``) or, for a radius of at most 1 m, when WP_LOITER_RAD is."""
        ccw = signed_radius_m < 0 or (abs(signed_radius_m) <= 1.0 and self.p.loiter_radius_m < 0)
        return _Loiter(north_m, east_m, alt_m, self.loiter_radius_m(signed_radius_m), not ccw)

    def _start_item(self, seq: int, here: tuple[float, float, float]) -> None:
        """Make item seq active, skipping items that need no flying; the first leg runs from
        here straight to the item (``set_next_WP`` without crosstrack)."""
        self._prev_ne, self._prev_alt_m = (here[0], here[1]), here[2]
        self._prev_terrain_alt_m = here[2] - self._ground(here[0], here[1])
        self._crosstrack = False
        self.l1.reset()
        self._activate(seq)

    def _next_nav(self, seq: int) -> int:
        """The first item at or after seq that is flown, doing DO_CHANGE_SPEED on the way."""
        while 0 < seq < len(self.mission):
            step = self.mission[seq]
            if step.kind is StepKind.CHANGE_SPEED:
                self._change_speed(step.airspeed_m_s)
            elif step.kind not in (StepKind.IGNORED, StepKind.HOME):
                break
            seq += 1
        return seq

    def _change_speed(self, airspeed_m_s: float | None) -> None:
        """``Plane::do_change_speed``: -2 restores AIRSPEED_CRUISE; a speed within
        [AIRSPEED_MIN, AIRSPEED_MAX] becomes the target; anything else is ignored."""
        if airspeed_m_s == -2.0:
            self._new_airspeed_m_s = None
        elif airspeed_m_s is not None and self.p.airspeed_min_m_s <= airspeed_m_s <= self.p.airspeed_max_m_s:
            self._new_airspeed_m_s = airspeed_m_s

    def _turn_angle_deg(self, seq: int, step: MissionStep) -> float:
        """``Plane::setup_turn_angle``: the turn [deg, + right] from this leg onto the next
        nav item's course; 90 when there is none."""
        nxt = seq + 1
        while nxt < len(self.mission) and self.mission[nxt].kind in (StepKind.CHANGE_SPEED, StepKind.IGNORED):
            nxt += 1
        if nxt >= len(self.mission) or self.mission[nxt].kind in (StepKind.HOME, StepKind.RETURN_TO_LAUNCH):
            return NO_TURN_ANGLE_DEG
        after = self.mission[nxt]
        a = self._prev_ne or (step.north_m, step.east_m)
        leg = math.atan2(step.east_m - a[1], step.north_m - a[0])
        following = math.atan2(after.east_m - step.east_m, after.north_m - step.north_m)
        return math.degrees(wrap_pi(following - leg))

    def _activate(self, seq: int) -> None:
        seq = self._next_nav(seq)
        self.current_seq = min(seq, max(len(self.mission) - 1, 1))
        self._turns_angle_rad, self._turns_last_bearing, self._loiter_time_s = 0.0, None, 0.0
        if seq >= len(self.mission) or seq <= 0:
            self._finish_mission()
            return
        step = self.mission[seq]
        self._active = step
        if step.kind is StepKind.RETURN_TO_LAUNCH:
            self._reached.append(seq)
            self.mode = Mode.RTL
            self._loiter = self._circle(0.0, 0.0, self.p.rtl_alt_m, 0.0)
            self._active = None
        elif step.kind in (StepKind.LOITER_UNLIM, StepKind.LOITER_TURNS, StepKind.LOITER_TIME):
            self._loiter = self._circle(step.north_m, step.east_m, step.alt_m, step.loiter_radius_m)
            self._loiter.terrain = step.terrain and self.ground_up_m is not None
        else:
            self._loiter = None
            self._next_turn_angle_deg = self._turn_angle_deg(seq, step)

    def _finish_mission(self) -> None:
        """Past the last item: circle the last position, still in AUTO."""
        if not self._mission_done:
            self._messages.append("Mission complete")
        self._mission_done = True
        self._active = None
        ne = self._prev_ne or (0.0, 0.0)
        if self._loiter is None:
            self._loiter = self._circle(ne[0], ne[1], self._prev_alt_m, 0.0)

    def _advance(self, exit_ne: tuple[float, float] | None = None) -> None:
        """The active item is done: the next leg starts at its point (``set_next_WP`` with
        crosstrack), or at exit_ne when leaving a loiter."""
        step = self._active
        self._reached.append(self.current_seq)
        if exit_ne is not None:
            self._prev_ne = exit_ne
        elif step is not None:
            self._prev_ne = (step.north_m, step.east_m)
        if step is not None:  # its altitude above home and above the terrain, whichever frame it came in
            ground = self._ground(step.north_m, step.east_m)
            self._prev_alt_m = step.alt_m + ground if step.terrain else step.alt_m
            self._prev_terrain_alt_m = step.alt_m if step.terrain else step.alt_m - ground
        self._crosstrack = True
        self._activate(self.current_seq + 1)

    # --- the loop -------------------------------------------------------------------------

    def update(self, s: NavState) -> Controls:
        """One control step at dt_s."""
        first = self._state is None
        self._state = s
        if first:
            self.set_mode(self.mode)
        if self._nav_steps > 1:  # arduplane: navigate() at 10 Hz, the demand held in between
            if self._nav_count == 0 or self._nav_held is None:
                self._nav_held = self._navigate(s)
            self._nav_count = (self._nav_count + 1) % self._nav_steps
            lat, alt_target = self._nav_held
        else:
            lat, alt_target = self._navigate(s)
        self.crosstrack_m = lat.crosstrack_m
        return self.hold(s, self._bank_rad(s, lat.accel_m_s2), alt_target, self.airspeed_target_m_s)

    def _navigate(self, s: NavState) -> tuple[LateralDemand, float]:
        """Mission logic and L1: the lateral demand and the height target."""
        step = self._active if self.mode == Mode.AUTO else None
        if step is not None and step.kind is StepKind.WAYPOINT:
            lat, alt_target = self._fly_waypoint(s, step)
        else:
            if self._loiter is None:  # AUTO with nothing to fly: hold a circle here
                self._loiter = self._circle(s.north_m, s.east_m, s.up_m, 0.0)
            loiter = self._loiter
            lat = self._fly_loiter(s, loiter, step)
            # a terrain-frame loiter holds its height above the terrain under the aircraft
            # (set_target_altitude_location with terrain_alt: target_altitude.terrain_following)
            alt_target = loiter.alt_m + (self._ground(s.north_m, s.east_m) if loiter.terrain else 0.0)
        return lat, alt_target

    def _fly_waypoint(self, s: NavState, step: MissionStep) -> tuple[LateralDemand, float]:
        """``Plane::verify_nav_wp``: L1 along the leg; the waypoint is done inside its
        acceptance radius (param2; 0: ``turn_distance(WP_RADIUS, next_turn_angle)``) or once
        past the line through it perpendicular to the leg (``past_interval_finish_line``)."""
        pos, vel = (s.north_m, s.east_m), (s.north_m_s, s.east_m_s)
        a, b = self._prev_ne, (step.north_m, step.east_m)
        lat = self.l1.update_waypoint(pos, vel, s.heading_rad, a if self._crosstrack else pos, b, self._nav_dt_s)
        proportion = _line_proportion(pos, a, b)
        if step.terrain and self.ground_up_m is not None:
            alt_target = self._terrain_target_m(s, step, proportion)
        else:
            alt_target = self._prev_alt_m + _clamp(proportion, 0.0, 1.0) * (step.alt_m - self._prev_alt_m)
        if step.acceptance_radius_m > 0:
            acceptance = step.acceptance_radius_m
        else:
            acceptance = turn_distance_m(self.p.l1, math.hypot(*vel), self.p.wp_radius_m, self._next_turn_angle_deg)
        if math.hypot(b[0] - pos[0], b[1] - pos[1]) <= acceptance or proportion >= 1.0:
            self._advance()
        return lat, alt_target

    def _ground(self, north_m: float, east_m: float) -> float:
        return self.ground_up_m(north_m, east_m) if self.ground_up_m is not None else 0.0

    def _terrain_target_m(self, s: NavState, step: MissionStep, proportion: float) -> float:
        """A terrain-frame leg (ArduPlane ``altitude.cpp`` with terrain data): the height above the terrain
        ramps from the previous waypoint's to this one's (``set_target_altitude_proportion`` on
        ``target_altitude.terrain_alt_cm``), plus ``lookahead_adjustment``, above the terrain under the
        aircraft now (``relative_target_altitude_cm``: ``height_relative_home_equivalent``)."""
        offset_m = step.alt_m - self._prev_terrain_alt_m
        above_m = step.alt_m - offset_m * (1.0 - _clamp(proportion, 0.0, 1.0))
        return self._ground(s.north_m, s.east_m) + above_m + self._lookahead_m(s, step, offset_m)

    def _lookahead_m(self, s: NavState, step: MissionStep, offset_m: float) -> float:
        """``Plane::lookahead_adjustment`` with ``AP_Terrain::lookahead``: toward the waypoint, up to
        TERRAIN_LOOKAHD (at most the distance left), every TERRAIN_SPACING the terrain's rise above here
        less a climb at half TECS_CLMB_MAX over the ground speed; the most of it, less the leg's descent,
        within [0, 1000] m."""
        groundspeed = math.hypot(s.north_m_s, s.east_m_s)
        dn, de = step.north_m - s.north_m, step.east_m - s.east_m
        distance = min(math.hypot(dn, de), self.p.terrain_lookahead_m)
        climb_ratio = 0.5 * self.p.energy.max_climb_m_s / groundspeed if groundspeed >= 1.0 else 0.0
        if distance <= 0 or climb_ratio <= 0:
            return 0.0
        un, ue = dn / math.hypot(dn, de), de / math.hypot(dn, de)
        base = self._ground(s.north_m, s.east_m)
        best, d = 0.0, 0.0
        while distance - d > 0:
            d += self.p.terrain_spacing_m
            rise = self._ground(s.north_m + d * un, s.east_m + d * ue) - base - climb_ratio * d
            best = max(best, rise)
        if offset_m < 0:
            best += offset_m
        return _clamp(best, 0.0, 1000.0)

    def _fly_loiter(self, s: NavState, loiter: _Loiter, step: MissionStep | None) -> LateralDemand:
        """``Plane::update_loiter``: in AUTO, a loiter not yet reached and farther than 3 radii is
        flown to along the leg; otherwise L1's circle capture. The loiter starts (turns and
        time count from then) when the circle law takes over or the point is passed."""
        pos, vel = (s.north_m, s.east_m), (s.north_m_s, s.east_m_s)
        center = (loiter.north_m, loiter.east_m)
        far = math.hypot(pos[0] - center[0], pos[1] - center[1]) > LOITER_TRACK_FACTOR * loiter.radius_m
        if step is not None and not loiter.started and self._crosstrack and far:
            lat = self.l1.update_waypoint(pos, vel, s.heading_rad, self._prev_ne, center, self._nav_dt_s)
        else:
            lat = self.l1.update_loiter(pos, vel, s.heading_rad, center, loiter.radius_m, loiter.clockwise)
        if not loiter.started and (lat.on_circle or (step is not None and self._prev_ne is not None
                                                     and _line_proportion(pos, self._prev_ne, center) > 1.0)):
            loiter.started = True
        if step is not None and step.kind in (StepKind.LOITER_TURNS, StepKind.LOITER_TIME) and loiter.started:
            self._count_loiter(pos, loiter, step)
        return lat

    def _bank_rad(self, s: NavState, accel_m_s2: float) -> float:
        """``Plane::calc_nav_roll``: L1's roll within +-ROLL_LIMIT_DEG, then ``update_load_factor``
        (stall prevention): at airspeed V the load factor may reach V / AIRSPEED_MIN, so the bank
        is held within acos((AIRSPEED_MIN / V)^2), never below 25 deg (25 deg when V is under
        AIRSPEED_MIN)."""
        limit = self.p.bank_limit_rad
        bank = _clamp(nav_roll_rad(accel_m_s2, s.pitch_rad), -limit, limit)
        max_load = s.airspeed_m_s / max(self.p.airspeed_min_m_s, 1.0)
        if max_load <= 1.0:
            stall_limit = ROLL_FLOOR_RAD
        elif max_load < 1.0 / math.sqrt(max(math.cos(min(abs(bank), math.radians(85.0))), 1e-9)):
            stall_limit = max(math.acos((1.0 / max_load) ** 2), ROLL_FLOOR_RAD)
        else:
            return bank
        return _clamp(bank, -stall_limit, stall_limit)

    def hold(self, s: NavState, bank_rad: float, height_m: float, airspeed_m_s: float) -> Controls:
        """Below the guidance: fly this bank [rad] while TECS holds height and airspeed.
        (``update`` ends here; the airframe-figures script calls it directly.)"""
        self.bank_demand_rad = bank_rad
        pitch_dem, throttle = self.energy.update(self.dt_s, s.up_m, s.up_m_s, s.airspeed_m_s, height_m, airspeed_m_s)
        return self.attitude(s, bank_rad, pitch_dem, throttle)

    def _count_loiter(self, pos, loiter: _Loiter, step: MissionStep) -> None:
        """LOITER_TURNS / LOITER_TIME once the loiter has started: sum the bearing from the
        centre in the loiter's direction (``loiter_angle_update``) or the time, then advance."""
        bearing = math.atan2(pos[1] - loiter.east_m, pos[0] - loiter.north_m)
        if self._turns_last_bearing is not None:
            d = wrap_pi(bearing - self._turns_last_bearing)
            self._turns_angle_rad += d if loiter.clockwise else -d
            self._loiter_time_s += self._nav_dt_s
        self._turns_last_bearing = bearing
        if step.kind is StepKind.LOITER_TURNS:
            done = self._turns_angle_rad >= 2.0 * math.pi * max(step.turns, 0.0)
        else:
            done = self._loiter_time_s >= step.loiter_time_s
        if done:
            self._advance(exit_ne=pos)

    def attitude(self, s: NavState, bank_dem: float, pitch_dem: float, throttle: float) -> Controls:
        """The roll, pitch and yaw loops: surfaces for a bank and pitch demand [rad] at a throttle."""
        p, dt = self.p, self.dt_s
        scaler = _clamp((p.airspeed_m_s / max(s.airspeed_m_s, 5.0)) ** 2, 0.5, 2.0)
        # roll: angle error -> rate demand -> aileron
        roll_err = bank_dem - s.roll_rad
        if p.profile == ARDUPLANE:
            # the tigris airframe flies the bank at which it turns as SIM_Plane turns at ArduPlane's demand
            roll_err = sim_plane_bank_rad(bank_dem, self._sideslip_ratio) - s.roll_rad
            ap_scaler = speed_scaler(p.arduplane, s.airspeed_m_s, p.airspeed_min_m_s, p.airspeed_max_m_s)
            aileron = self.roll_controller.aileron(wrap_pi(roll_err), s.roll_rate_rad_s, ap_scaler, dt,
                                                   underspeed=s.airspeed_m_s <= p.airspeed_min_m_s)
        else:
            p_dem = _clamp(roll_err / p.roll_time_const_s, -p.roll_rate_max_rad_s, p.roll_rate_max_rad_s)
            self._roll_integ = _clamp(self._roll_integ + p.roll_i * roll_err * dt, -0.3, 0.3)
            aileron = scaler * (p.roll_ff * p_dem + p.roll_p * (p_dem - s.roll_rate_rad_s) + self._roll_integ)
        # pitch: angle error -> rate demand (+ the rate a banked turn needs) -> elevator
        v = max(s.airspeed_m_s, 5.0)
        cos_roll = max(math.cos(s.roll_rad), 0.3)
        turn_q = G_M_S2 / v * math.sin(s.roll_rad) * math.tan(s.roll_rad) * math.cos(s.pitch_rad)
        pitch_err = pitch_dem - s.pitch_rad
        q_dem = pitch_err / p.pitch_time_const_s * cos_roll + turn_q
        self._pitch_integ = _clamp(self._pitch_integ + p.pitch_i * pitch_err * dt, -0.5, 0.5)
        nose_up = scaler * (p.pitch_ff * q_dem + p.pitch_p * (q_dem - s.pitch_rate_rad_s) + self._pitch_integ)
        # yaw: coordinate the turn, cancel sideslip
        r_coord = G_M_S2 / v * math.sin(s.roll_rad) * math.cos(s.pitch_rad)
        rudder = scaler * (p.yaw_beta_gain * s.beta_rad + p.yaw_rate_gain * (r_coord - s.yaw_rate_rad_s))
        elevator = -nose_up
        if p.profile == ARDUPLANE:  # the SITL servo model on every surface (SIM_Plane::calculate_forces)
            aileron, elevator, rudder = (servo.apply(_clamp(x, -1.0, 1.0), dt)
                                         for servo, x in zip(self._servos, (aileron, elevator, rudder)))
        return Controls(aileron=aileron, elevator=elevator, rudder=rudder, throttle=throttle)
