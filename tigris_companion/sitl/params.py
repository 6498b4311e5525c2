"""The SITL autopilot's parameters under their ArduPlane names: read and set live.

``ParameterTable(controller)`` is the one object a parameter protocol (PARAM_REQUEST_READ /
LIST / SET -> PARAM_VALUE) or the command line (``sitl --param NAME=VALUE``) needs:
``names()``, ``get(name)``, ``set(name, value)``. Values are in ArduPlane's units (degrees,
metres, m/s, seconds); ranges are the ``@Range`` of ArduPlane's parameter docs where the
model can fly them. Each name maps to one field of ``AutopilotParams`` (``sitl/flight_controller.py``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from tigris_companion.errors import ExitCode, TigrisError
from tigris_companion.sitl.flight_controller import AutopilotParams, FlightController


class ParameterError(TigrisError, ValueError):
    """An unknown parameter name, or a value out of its range."""

    exit_code = ExitCode.USAGE


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: where it lives in AutopilotParams, its range and unit scale."""

    name: str
    path: tuple[str, ...]  # attribute path, e.g. ("l1", "period_s")
    lo: float
    hi: float
    scale: float = 1.0  # field value = parameter value * scale (degrees -> radians)


_DEG = math.pi / 180.0
SPECS: dict[str, ParamSpec] = {s.name: s for s in (
    ParamSpec("AIRSPEED_CRUISE", ("airspeed_m_s",), 5.0, 50.0),
    ParamSpec("AIRSPEED_MIN", ("airspeed_min_m_s",), 5.0, 50.0),
    ParamSpec("AIRSPEED_MAX", ("airspeed_max_m_s",), 5.0, 50.0),
    ParamSpec("ROLL_LIMIT_DEG", ("bank_limit_rad",), 0.0, 90.0, _DEG),
    ParamSpec("NAVL1_PERIOD", ("l1", "period_s"), 1.0, 60.0),
    ParamSpec("NAVL1_DAMPING", ("l1", "damping"), 0.6, 1.0),
    ParamSpec("NAVL1_XTRACK_I", ("l1", "xtrack_i_gain"), 0.0, 0.1),
    ParamSpec("WP_RADIUS", ("wp_radius_m",), 1.0, 32767.0),
    ParamSpec("WP_LOITER_RAD", ("loiter_radius_m",), -32767.0, 32767.0),
    ParamSpec("RTL_ALTITUDE", ("rtl_alt_m",), 0.0, 5000.0),
    ParamSpec("TECS_CLMB_MAX", ("energy", "max_climb_m_s"), 0.1, 20.0),
    ParamSpec("TECS_SINK_MAX", ("energy", "max_sink_m_s"), 0.0, 20.0),
    ParamSpec("TECS_TIME_CONST", ("energy", "time_const_s"), 3.0, 10.0),
    ParamSpec("TECS_THR_DAMP", ("energy", "throttle_damping"), 0.1, 1.0),
    ParamSpec("TECS_PTCH_DAMP", ("energy", "pitch_damping"), 0.1, 1.0),
    ParamSpec("TECS_INTEG_GAIN", ("energy", "integrator_gain"), 0.0, 0.5),
    ParamSpec("PTCH_LIM_MAX_DEG", ("energy", "pitch_max_rad"), 0.0, 90.0, _DEG),
    ParamSpec("PTCH_LIM_MIN_DEG", ("energy", "pitch_min_rad"), -90.0, 0.0, _DEG),
    # the arduplane profile's roll controller and servo model (sitl/arduplane.py); no effect in airframe
    ParamSpec("RLL2SRV_TCONST", ("arduplane", "roll_tconst_s"), 0.05, 1.0),
    ParamSpec("RLL2SRV_RMAX", ("arduplane", "roll_rmax_deg_s"), 0.0, 180.0),
    ParamSpec("RLL_RATE_P", ("arduplane", "rate_p"), 0.0, 0.35),
    ParamSpec("RLL_RATE_I", ("arduplane", "rate_i"), 0.0, 0.6),
    ParamSpec("RLL_RATE_D", ("arduplane", "rate_d"), 0.0, 0.03),
    ParamSpec("RLL_RATE_FF", ("arduplane", "rate_ff"), 0.0, 3.0),
    ParamSpec("SIM_SERVO_SPEED", ("arduplane", "servo_speed_s"), 0.0, 1.0),
)}


def spec(name: str) -> ParamSpec:
    try:
        return SPECS[name]
    except KeyError:
        raise ParameterError(f"unknown parameter {name!r}; known: {', '.join(SPECS)}") from None


def checked(name: str, value: float) -> float:
    """value as a float if it is finite and within name's range, else ParameterError."""
    s = spec(name)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: not a number: {value!r}") from None
    if not (math.isfinite(v) and s.lo <= v <= s.hi):
        raise ParameterError(f"{name}: {value!r} is outside [{s.lo:g}, {s.hi:g}]")
    return v


def read(params: AutopilotParams, name: str) -> float:
    """The parameter's value in ArduPlane units."""
    s = spec(name)
    obj = params
    for attr in s.path:
        obj = getattr(obj, attr)
    return float(obj) / s.scale


def replaced(params: AutopilotParams, name: str, value: float) -> AutopilotParams:
    """A copy of params with name set to value (checked)."""
    s = spec(name)
    v = checked(name, value) * s.scale

    def put(obj, path):
        if len(path) == 1:
            return dataclasses.replace(obj, **{path[0]: v})
        return dataclasses.replace(obj, **{path[0]: put(getattr(obj, path[0]), path[1:])})

    return put(params, s.path)


def parse_assignment(text: str) -> tuple[str, float]:
    """``NAME=VALUE`` (the command line's ``--param``) -> (name, checked value)."""
    name, sep, value = text.partition("=")
    if not sep:
        raise ParameterError(f"expected NAME=VALUE, got {text!r}")
    return name.strip(), checked(name.strip(), value)


def with_assignments(params: AutopilotParams, assignments) -> AutopilotParams:
    """params with each (name, value) applied in order."""
    for name, value in assignments:
        params = replaced(params, name, value)
    return params


class ParameterTable:
    """The live parameters of one FlightController (``Aircraft.parameters`` in the SITL)."""

    def __init__(self, controller: FlightController):
        self._controller = controller

    def names(self) -> list[str]:
        return list(SPECS)

    def get(self, name: str) -> float:
        return read(self._controller.p, name)

    def set(self, name: str, value: float) -> float:
        """Apply at once (from the next control step); returns the value now in force."""
        self._controller.set_params(replaced(self._controller.p, name, value))
        return self.get(name)
