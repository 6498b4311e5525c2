"""Can the autopilot fly this mission? Its own limits, read as parameters, against the mission.

The parameters that decide it, per autopilot, with their units and documented defaults
(ArduPlane: `ArduPlane/Parameters.cpp` and `ArduPlane/config.h`, `libraries/AP_L1_Control`;
PX4: `src/modules/fw_pos_control/*_params.c`, `src/modules/navigator/navigator_params.c`):

| quantity | ArduPlane | PX4 |
|---|---|---|
| roll limit [deg] | ROLL_LIMIT_DEG 45 (LIM_ROLL_CD 4500 cdeg before 4.5) | FW_R_LIM 50 |
| cruise airspeed [m/s] | AIRSPEED_CRUISE 12 (TRIM_ARSPD_CM 1200 cm/s before 4.5) | FW_AIRSPD_TRIM 15 |
| minimum airspeed [m/s] | AIRSPEED_MIN 9 (ARSPD_FBW_MIN before 4.5) | FW_AIRSPD_MIN 10 |
| waypoint radius [m] | WP_RADIUS 90 | NAV_ACC_RAD 10 |
| loiter radius [m] | WP_LOITER_RAD 60 | NAV_LOITER_RAD 80 |
| L1 period [s] | NAVL1_PERIOD 17 | - |
| RTL altitude above home [m] | RTL_ALTITUDE 100 (ALT_HOLD_RTL 10000 cm before 4.5; negative: the altitude RTL starts at) | RTL_RETURN_ALT 60 (`navigator/rtl_params.c`) |

The check (pure): a turn radius R flown at airspeed v needs a bank of atan(v^2 / (g R)); the
mission is refused unless R >= TURN_MARGIN * v^2 / (g tan(roll limit)), and refused when v is
below the autopilot's minimum airspeed. The final NAV_LOITER_UNLIM circle smaller than the
mission's turn radius is a warning. Over a mission's terrain, an RTL that would fly lower than the
highest ground under the area plus the clearance is refused (`ReturnClearance`): a straight return
home from anywhere in it may cross that ground. A quantity none of whose parameters answered takes
the documented default, and the warning names the parameter.

``read_limits(session, kind)`` reads them over a live ``VehicleSession`` (PARAM_REQUEST_READ
with retries, ``param_protocol.ParamReader``); the older names only for what the newer did not answer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


from tigris_companion.autopilot.dialect import ARDUPILOT, MAVSDK, PX4, Dialect, dialect
from tigris_companion.autopilot.errors import SafetyError
from tigris_companion.autopilot.mavlink_ids import MavCmd
from tigris_companion.autopilot.messages import MissionItem
from tigris_companion.autopilot.param_protocol import ParamReader, ParamTimeouts
from tigris_companion.autopilot.procedure import Procedure, run
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.config import Mission

GRAVITY_M_S2 = 9.80665
TURN_MARGIN = 1.5  # the mission's turn radius must be this many times the tightest turn the roll limit allows


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: float  # in the parameter's own unit
    to_si: float = 1.0  # multiply the parameter by this for the quantity's unit


# quantity -> the parameters that carry it, newest name first
ARDUPLANE_PARAMS: dict[str, tuple[ParamSpec, ...]] = {
    "roll_limit_deg": (ParamSpec("ROLL_LIMIT_DEG", 45.0), ParamSpec("LIM_ROLL_CD", 4500.0, 0.01)),
    "cruise_airspeed_m_s": (ParamSpec("AIRSPEED_CRUISE", 12.0), ParamSpec("TRIM_ARSPD_CM", 1200.0, 0.01)),
    "min_airspeed_m_s": (ParamSpec("AIRSPEED_MIN", 9.0), ParamSpec("ARSPD_FBW_MIN", 9.0)),
    "waypoint_radius_m": (ParamSpec("WP_RADIUS", 90.0),),
    "loiter_radius_m": (ParamSpec("WP_LOITER_RAD", 60.0),),
    "l1_period_s": (ParamSpec("NAVL1_PERIOD", 17.0),),
    "rtl_altitude_m": (ParamSpec("RTL_ALTITUDE", 100.0), ParamSpec("ALT_HOLD_RTL", 10000.0, 0.01)),
}
PX4_PARAMS: dict[str, tuple[ParamSpec, ...]] = {
    "roll_limit_deg": (ParamSpec("FW_R_LIM", 50.0),),
    "cruise_airspeed_m_s": (ParamSpec("FW_AIRSPD_TRIM", 15.0),),
    "min_airspeed_m_s": (ParamSpec("FW_AIRSPD_MIN", 10.0),),
    "waypoint_radius_m": (ParamSpec("NAV_ACC_RAD", 10.0),),
    "loiter_radius_m": (ParamSpec("NAV_LOITER_RAD", 80.0),),
    "rtl_altitude_m": (ParamSpec("RTL_RETURN_ALT", 60.0),),
}


PARAMS_BY_DIALECT = {ARDUPILOT.name: ARDUPLANE_PARAMS, PX4.name: PX4_PARAMS,
                     MAVSDK.name: PX4_PARAMS}  # a vehicle on MAVSDK's mission server presents itself as PX4


def param_specs(kind: str | Dialect) -> dict[str, tuple[ParamSpec, ...]]:
    """The parameters read for ``kind``'s limits; DialectError for an unknown autopilot."""
    return PARAMS_BY_DIALECT[dialect(kind).name]


def default_params(kind: str) -> dict[str, float]:
    """The newest name of every quantity with its documented default (what a fresh autopilot answers)."""
    return {specs[0].name: specs[0].default for specs in param_specs(kind).values()}


@dataclass(frozen=True)
class AutopilotLimits:
    """The autopilot's limits in SI units, and where each came from."""

    kind: str
    values: dict[str, float]  # quantity -> value (roll_limit_deg, cruise_airspeed_m_s, ...)
    params: dict[str, float]  # every parameter that answered, as the autopilot sent it
    defaulted: dict[str, str] = field(default_factory=dict)  # quantity -> the parameter that did not answer

    @classmethod
    def from_params(cls, kind: str, params: dict[str, float]) -> AutopilotLimits:
        """From the parameters that answered; a quantity with none takes its first name's default."""
        values, defaulted = {}, {}
        for quantity, specs in param_specs(kind).items():
            spec = next((s for s in specs if s.name in params), None)
            if spec is None:
                spec = specs[0]
                defaulted[quantity] = spec.name
                values[quantity] = spec.default * spec.to_si
            else:
                values[quantity] = params[spec.name] * spec.to_si
        return cls(kind, values, dict(params), defaulted)

    @property
    def roll_limit_deg(self) -> float:
        return self.values["roll_limit_deg"]

    @property
    def min_airspeed_m_s(self) -> float:
        return self.values["min_airspeed_m_s"]

    @property
    def rtl_altitude_m(self) -> float:
        """Above home [m]; negative (ArduPlane): the altitude the aircraft has when RTL starts."""
        return self.values["rtl_altitude_m"]

    @property
    def loiter_radius_m(self) -> float:
        return abs(self.values["loiter_radius_m"])  # ArduPlane: negative means counter-clockwise

    def warnings(self) -> list[str]:
        return [f"{name} did not answer; using its documented default {self.values[q]:g} ({q})"
                for q, name in self.defaulted.items()]

    def to_json(self) -> dict:
        return {"autopilot": self.kind, "values": {k: round(v, 3) for k, v in self.values.items()},
                "params": self.params, "defaulted": self.defaulted}


def tightest_turn_radius_m(airspeed_m_s: float, roll_limit_deg: float) -> float:
    """The radius [m] of a level turn at `airspeed_m_s` banked at `roll_limit_deg`: v^2 / (g tan(roll))."""
    return airspeed_m_s**2 / (GRAVITY_M_S2 * math.tan(math.radians(roll_limit_deg)))


def final_loiter_radius_m(items: list[MissionItem], limits: AutopilotLimits) -> float | None:
    """Radius [m] of the last NAV_LOITER_UNLIM (param3; 0 means the autopilot's loiter radius)."""
    loiters = [i for i in items if i.command == MavCmd.NAV_LOITER_UNLIM]
    if not loiters:
        return None
    return abs(loiters[-1].param3) or limits.loiter_radius_m


@dataclass(frozen=True)
class ReturnClearance:
    """What an RTL must clear over a mission's terrain: the highest ground under the area plus its margin."""

    highest_ground_amsl_m: float
    home_alt_amsl_m: float
    min_clearance_m: float

    @classmethod
    def of(cls, mission: Mission, home_alt_amsl_m: float | None) -> ReturnClearance | None:
        """None on flat ground (a mission without `terrain:`); home defaults to the mission origin's altitude."""
        if mission.ground is None:
            return None
        home = mission.origin.alt_amsl_m if home_alt_amsl_m is None else home_alt_amsl_m
        return cls(mission.ground.top_amsl_m, float(home), mission.safety.min_clearance_m)

    @property
    def needed_m(self) -> float:
        """The lowest RTL altitude above home that clears the highest ground by the clearance [m]."""
        return self.highest_ground_amsl_m + self.min_clearance_m - self.home_alt_amsl_m

    def refusal(self, limits: AutopilotLimits, items: list[MissionItem]) -> str | None:
        """Why the autopilot's RTL would not clear the ground, or None."""
        rtl_m, what = limits.rtl_altitude_m, f"RTL at {limits.rtl_altitude_m:g} m above home"
        if rtl_m < 0:  # ArduPlane returns at the altitude it has: as low as the mission's lowest waypoint
            heights = [i.z for i in items if i.command in (MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_UNLIM) and i.seq > 0]
            if not heights:
                return None
            rtl_m, what = min(heights), f"RTL at the current altitude (as low as {min(heights):g} m above home)"
        needed_m = self.needed_m
        if rtl_m >= needed_m:
            return None
        return (f"{what} flies at {self.home_alt_amsl_m + rtl_m:.0f} m AMSL, below the highest ground under the "
                f"area ({self.highest_ground_amsl_m:.0f} m AMSL) plus the clearance {self.min_clearance_m:g} m: set "
                f"the RTL altitude to at least {math.ceil(needed_m):.0f} m above home")


@dataclass(frozen=True)
class Flyability:
    refusals: list[str]
    warnings: list[str]


def check_flyable(limits: AutopilotLimits, *, turn_radius_m: float, airspeed_m_s: float,
                  items: list[MissionItem] = (), rtl: ReturnClearance | None = None) -> Flyability:
    """Refusals and warnings for a mission planned with `turn_radius_m` at `airspeed_m_s` (pure); `rtl`: the
    ground an RTL must clear (None: flat ground)."""
    refusals = []
    rtl_problem = None if rtl is None else rtl.refusal(limits, list(items))
    if rtl_problem:
        refusals.append(rtl_problem)
    roll = limits.roll_limit_deg
    needed_m = TURN_MARGIN * tightest_turn_radius_m(airspeed_m_s, roll)
    if not 0 < roll < 90 or turn_radius_m < needed_m:
        bank_deg = math.degrees(math.atan(airspeed_m_s**2 / (GRAVITY_M_S2 * turn_radius_m)))
        refusals.append(f"turn radius {turn_radius_m:g} m at {airspeed_m_s:g} m/s needs {bank_deg:.0f} deg of bank; "
                        f"the autopilot's roll limit is {roll:g} deg, which with the {TURN_MARGIN:g}x margin needs a "
                        f"turn radius of at least {needed_m:.0f} m")
    if airspeed_m_s < limits.min_airspeed_m_s:
        refusals.append(f"airspeed {airspeed_m_s:g} m/s is below the autopilot's minimum airspeed "
                        f"{limits.min_airspeed_m_s:g} m/s")
    warnings = limits.warnings()
    loiter_m = final_loiter_radius_m(list(items), limits)
    if loiter_m is not None and loiter_m < turn_radius_m:
        warnings.append(f"the final loiter radius {loiter_m:g} m is smaller than the turn radius {turn_radius_m:g} m")
    return Flyability(refusals, warnings)


def enforce_flyable(result: Flyability) -> None:
    """Raise ``SafetyError`` naming every refusal; return quietly if there is none."""
    if result.refusals:
        raise SafetyError([f"not flyable by this autopilot: {r}" for r in result.refusals])


def reading_limits(session: VehicleSession, kind: str, timeouts: ParamTimeouts = ParamTimeouts()
                   ) -> Procedure[AutopilotLimits]:
    """Read the limits over a live ``VehicleSession`` (a procedure): the newest names, then older ones for the rest.

    Raises ``LinkError`` if the link is lost; a name that does not answer is only missing. When no
    name answers at all (a vehicle without the parameter protocol) the older names are not tried.
    """
    specs = param_specs(kind)
    params: dict[str, float] = {}
    for generation in range(max(len(s) for s in specs.values())):
        names = [s[generation].name for q, s in specs.items()
                 if len(s) > generation and not any(p.name in params for p in s)]
        if not names:
            break
        reader = yield ParamReader(names, target_system=session.target_system,
                                   target_component=session.target_component, timeouts=timeouts)
        params.update(reader.values)
        if not params:
            break  # nothing answered at all: the vehicle does not serve parameters, older names will not help
    return AutopilotLimits.from_params(kind, params)


def read_limits(session: VehicleSession, kind: str, timeouts: ParamTimeouts = ParamTimeouts(), deadline_s: float | None = None
                ) -> AutopilotLimits:
    """``reading_limits`` run to its end."""
    return run(session, reading_limits(session, kind, timeouts), deadline_s=deadline_s)
