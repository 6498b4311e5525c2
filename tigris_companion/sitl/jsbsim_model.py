"""The one adapter to JSBSim: load the project's airframe, step it, read its true state.

Nothing else in the project imports ``jsbsim``, and this module only when a model is built
(it is the ``[sitl]`` extra, which the aircraft does not install). The airframe is read from
``sim/jsbsim_aircraft/`` (``tigris_companion/jsbsim_aircraft/`` in a wheel) through the
package's path setters (nothing is written into site-packages). Frames at this edge:
geodetic position, NED velocities, heading from north clockwise (the MAVLink convention);
JSBSim's feet and knots never leave this module.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from tigris_companion.angles import wrap_2pi
from tigris_companion.errors import TigrisError
from tigris_companion.package_data import AIRCRAFT_DIR

MODEL_NAME = "tigris_uav"
FT_M = 0.3048
_SPINUP_THROTTLE = 0.027  # one step at this throttle spins the prop from rest to ~3000 rpm
_SPINUP_S = 2.0  # then this long at the initial throttle settles the rpm


@dataclass(frozen=True)
class AirframeState:
    """True state of the airframe at one instant (the SITL's ground truth)."""

    time_s: float  # simulated time since reset [s]
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float  # above the WGS84 ellipsoid [m]
    alt_agl_m: float  # above the (flat) terrain [m]
    roll_rad: float  # right wing down positive
    pitch_rad: float  # nose up positive
    heading_rad: float  # yaw from true north, clockwise, in [0, 2 pi)
    roll_rate_rad_s: float  # body p
    pitch_rate_rad_s: float  # body q
    yaw_rate_rad_s: float  # body r
    north_m_s: float  # ground velocity, NED [m/s]
    east_m_s: float
    down_m_s: float
    airspeed_m_s: float  # true airspeed [m/s]
    alpha_rad: float
    beta_rad: float
    throttle: float  # motor command actually applied [0, 1]
    propeller_rpm: float


class AirframeError(TigrisError):
    """The JSBSim model could not be loaded, its state became non-finite, or it hit the ground."""


_READ = {
    "lat_deg": ("position/lat-geod-deg", 1.0),
    "lon_deg": ("position/long-gc-deg", 1.0),
    "alt_amsl_m": ("position/h-sl-ft", FT_M),
    "alt_agl_m": ("position/h-agl-ft", FT_M),
    "roll_rad": ("attitude/phi-rad", 1.0),
    "pitch_rad": ("attitude/theta-rad", 1.0),
    "heading_rad": ("attitude/psi-rad", 1.0),
    "roll_rate_rad_s": ("velocities/p-rad_sec", 1.0),
    "pitch_rate_rad_s": ("velocities/q-rad_sec", 1.0),
    "yaw_rate_rad_s": ("velocities/r-rad_sec", 1.0),
    "north_m_s": ("velocities/v-north-fps", FT_M),
    "east_m_s": ("velocities/v-east-fps", FT_M),
    "down_m_s": ("velocities/v-down-fps", FT_M),
    "airspeed_m_s": ("velocities/vtrue-fps", FT_M),
    "alpha_rad": ("aero/alpha-rad", 1.0),
    "beta_rad": ("aero/beta-rad", 1.0),
    "throttle": ("fcs/throttle-pos-norm", 1.0),
    "propeller_rpm": ("propulsion/engine/propeller-rpm", 1.0),
}
_CONTROLS = ("fcs/aileron-cmd-norm", "fcs/elevator-cmd-norm", "fcs/rudder-cmd-norm", "fcs/throttle-cmd-norm")


class JSBSimModel:
    """The tigris_uav airframe in JSBSim, stepped at a fixed rate.

    Surfaces are normalised commands in [-1, 1] with the airframe's conventions
    (aileron + rolls right, elevator + pitches nose down, rudder + yaws nose right);
    throttle is in [0, 1].
    """

    def __init__(self, rate_hz: float = 120.0, aircraft_dir: Path = AIRCRAFT_DIR):
        if rate_hz <= 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz!r}")
        import jsbsim  # the [sitl] extra: the aircraft never builds a model

        os.environ.setdefault("JSBSIM_DEBUG", "0")  # JSBSim reads it when the executive is built
        root = Path(aircraft_dir).resolve()
        self._fdm = jsbsim.FGFDMExec(str(root))
        self._fdm.set_debug_level(0)
        loaded = self._fdm.load_model_with_paths(
            MODEL_NAME, str(root), str(root / "engine"), str(root / "systems"), True
        )
        if not loaded:
            raise AirframeError(f"JSBSim could not load {MODEL_NAME} from {root}")
        self._fdm.set_dt(1.0 / rate_hz)
        pm = self._fdm.get_property_manager()
        self._read = {name: (pm.get_node(prop), scale) for name, (prop, scale) in _READ.items()}
        self._controls = [pm.get_node(prop) for prop in _CONTROLS]
        self._t0_s = 0.0

    @property
    def dt_s(self) -> float:
        """Integration step [s]."""
        return self._fdm.get_delta_t()

    @property
    def time_s(self) -> float:
        """Simulated time since the last reset [s]."""
        return self._fdm.get_sim_time() - self._t0_s

    def reset(
        self,
        *,
        lat_deg: float,
        lon_deg: float,
        alt_amsl_m: float,
        ground_amsl_m: float,
        heading_rad: float,
        airspeed_m_s: float,
        throttle: float = 0.3,
        alpha_rad: float = 0.02,
    ) -> None:
        """Start airborne, wings level, at this pose and true airspeed, propeller spinning.

        JSBSim's propeller starts at rest, and an electric motor's first step from rest
        applies power / (1 rad/s) of torque; so the model first spins the prop up in the
        airstream, then re-applies the initial conditions (which keep the prop's rpm).
        """
        self._set_ic(lat_deg, lon_deg, alt_amsl_m, ground_amsl_m, heading_rad, airspeed_m_s, alpha_rad)
        if self._read["propeller_rpm"][0].get_double_value() < 1.0:
            self.set_controls(0.0, 0.0, 0.0, _SPINUP_THROTTLE)
            self._fdm.run()
        self.set_controls(0.0, 0.0, 0.0, throttle)
        for _ in range(int(_SPINUP_S / self.dt_s)):
            self._fdm.run()
        self._set_ic(lat_deg, lon_deg, alt_amsl_m, ground_amsl_m, heading_rad, airspeed_m_s, alpha_rad)
        self._t0_s = self._fdm.get_sim_time()

    def _set_ic(self, lat_deg, lon_deg, alt_amsl_m, ground_amsl_m, heading_rad, airspeed_m_s, alpha_rad):
        fdm = self._fdm
        fdm["ic/terrain-elevation-ft"] = ground_amsl_m / FT_M
        fdm["ic/lat-geod-deg"] = lat_deg
        fdm["ic/long-gc-deg"] = lon_deg
        fdm["ic/h-sl-ft"] = alt_amsl_m / FT_M
        fdm["ic/psi-true-rad"] = heading_rad
        fdm["ic/phi-rad"] = 0.0
        fdm["ic/alpha-rad"] = alpha_rad
        fdm["ic/gamma-rad"] = 0.0
        fdm["ic/vt-fps"] = airspeed_m_s / FT_M
        if not fdm.run_ic():
            raise AirframeError("JSBSim rejected the initial conditions")

    def set_ground_amsl_m(self, ground_amsl_m: float) -> None:
        """The terrain's elevation under the aircraft [m AMSL] (JSBSim's ground plane, which its AGL and contact use)."""
        self._fdm["position/terrain-elevation-asl-ft"] = ground_amsl_m / FT_M

    def set_wind_ned(self, north_m_s: float, east_m_s: float, down_m_s: float = 0.0) -> None:
        """Constant wind: the velocity of the air mass, NED [m/s] (a west wind blows east)."""
        self._fdm["atmosphere/wind-north-fps"] = north_m_s / FT_M
        self._fdm["atmosphere/wind-east-fps"] = east_m_s / FT_M
        self._fdm["atmosphere/wind-down-fps"] = down_m_s / FT_M

    def set_turbulence(self, wind_at_20ft_m_s: float, seed: int) -> None:
        """JSBSim's MIL-F-8785C Dryden turbulence (turb-type 3) over the constant wind; 0 turns it off.

        Below 1000 ft AGL its intensity follows the wind speed at 20 ft AGL; above 2000 ft the
        severity (probability of exceedance) is used, set here from the same speed: light
        (<= 7.7 m/s, 15 kt) 3, moderate (<= 15.4 m/s, 30 kt) 4, severe 6. ``seed`` makes the gusts
        repeatable.
        """
        fdm = self._fdm
        w = max(0.0, float(wind_at_20ft_m_s))
        fdm["simulation/randomseed"] = int(seed)
        fdm["atmosphere/turb-type"] = 3 if w > 0 else 0
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = w / FT_M
        fdm["atmosphere/turbulence/milspec/severity"] = 0 if w <= 0 else 3 if w <= 7.7 else 4 if w <= 15.4 else 6

    def set_controls(self, aileron: float, elevator: float, rudder: float, throttle: float) -> None:
        """Normalised surface commands [-1, 1] and throttle [0, 1] (clipped)."""
        a, e, r, t = self._controls
        a.set_double_value(min(1.0, max(-1.0, aileron)))
        e.set_double_value(min(1.0, max(-1.0, elevator)))
        r.set_double_value(min(1.0, max(-1.0, rudder)))
        t.set_double_value(min(1.0, max(0.0, throttle)))

    def step(self, n: int = 1) -> None:
        """Advance n integration steps."""
        run = self._fdm.run
        for _ in range(n):
            run()

    def state(self) -> AirframeState:
        """The true state now; raises AirframeError if the integration has diverged."""
        values = {name: node.get_double_value() * scale for name, (node, scale) in self._read.items()}
        if not all(math.isfinite(v) for v in values.values()):
            raise AirframeError(f"JSBSim state is not finite at t={self.time_s:.2f} s")
        values["heading_rad"] = wrap_2pi(values["heading_rad"])
        return AirframeState(time_s=self.time_s, **values)
