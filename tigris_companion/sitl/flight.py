"""The simulated aircraft: the JSBSim airframe flown by the FlightController, in lock-step.

``Aircraft.advance(seconds)`` steps the airframe at its rate and the controller every
``model_steps_per_control`` airframe steps. The truth (AirframeState) and the local NavState
are kept for the MAVLink endpoint, the camera and the truth log.
"""

from __future__ import annotations

from dataclasses import dataclass

from tigris_companion.geo import Origin
from tigris_companion.sitl.flight_controller import AutopilotParams, Controls, FlightController, NavState
from tigris_companion.sitl.jsbsim_model import AirframeError, AirframeState, JSBSimModel
from tigris_companion.sitl.params import ParameterTable
from tigris_companion.terrain.ground import Terrain

CRASH_AGL_M = 0.5  # below this height above the ground the flight ends with AirframeError


@dataclass(frozen=True)
class StartPose:
    """Where the aircraft starts, airborne and wings level, in the mission's local frame."""

    east_m: float
    north_m: float
    alt_agl_m: float
    heading_rad: float  # from north, clockwise


class Aircraft:
    """Airframe + autopilot about a mission origin (home, at the origin's altitude).

    The ground is flat at the origin's altitude, or a mission's terrain: JSBSim's terrain elevation is
    then set to the DEM under the aircraft before every controller step (its highest sample outside
    the sampled region), and the start height is above that ground.

    wind_ne_m_s is the air mass's velocity north, east [m/s]; turbulence_m_s the wind speed at
    20 ft AGL that scales JSBSim's Dryden turbulence (0: none), seeded by ``seed``.
    """

    def __init__(
        self,
        origin: Origin,
        start: StartPose,
        params: AutopilotParams = AutopilotParams(),
        model_rate_hz: float = 120.0,
        model_steps_per_control: int = 3,
        wind_ne_m_s: tuple[float, float] = (0.0, 0.0),
        turbulence_m_s: float = 0.0,
        seed: int = 0,
        ground: Terrain | None = None,
    ):
        self.origin = origin
        self.ground = ground
        self.model = JSBSimModel(rate_hz=model_rate_hz)
        # the autopilot's terrain data is the mission's DEM (ArduPlane loads SRTM tiles as it is made from)
        self.controller = FlightController(params, rate_hz=model_rate_hz / model_steps_per_control,
                                           ground_up_m=None if ground is None else self._ground_up_m)
        self.parameters = ParameterTable(self.controller)  # ArduPlane-named, live (sitl/params.py)
        self._steps_per_control = model_steps_per_control
        ground_amsl_m = self.ground_amsl_m(start.east_m, start.north_m)
        up = start.alt_agl_m if ground is None else start.alt_agl_m + ground_amsl_m - origin.alt_amsl_m
        lat, lon, alt = origin.to_geodetic(start.east_m, start.north_m, up)
        self.model.reset(
            lat_deg=float(lat),
            lon_deg=float(lon),
            alt_amsl_m=float(alt),
            ground_amsl_m=ground_amsl_m,
            heading_rad=start.heading_rad,
            airspeed_m_s=params.airspeed_m_s,
            throttle=params.energy.trim_throttle_at_cruise,
        )
        self.wind_ne_m_s = (float(wind_ne_m_s[0]), float(wind_ne_m_s[1]))  # the steady wind, as the autopilot estimates it
        self.model.set_wind_ned(wind_ne_m_s[0], wind_ne_m_s[1])
        if turbulence_m_s > 0:
            self.model.set_turbulence(turbulence_m_s, seed)
        self.truth: AirframeState = self.model.state()
        self.nav: NavState = self._nav(self.truth)

    def _ground_up_m(self, north_m: float, east_m: float) -> float:
        return self.ground_amsl_m(east_m, north_m) - self.origin.alt_amsl_m

    def ground_amsl_m(self, east_m: float, north_m: float) -> float:
        """The ground's height [m AMSL] at a local point."""
        return self.origin.alt_amsl_m if self.ground is None else self.ground.height_or_top_amsl_m(east_m, north_m)

    @property
    def time_s(self) -> float:
        return self.model.time_s

    def _nav(self, t: AirframeState) -> NavState:
        east, north, up = self.origin.to_enu(t.lat_deg, t.lon_deg, t.alt_amsl_m)
        return NavState(
            north_m=float(north),
            east_m=float(east),
            up_m=float(up),
            north_m_s=t.north_m_s,
            east_m_s=t.east_m_s,
            up_m_s=-t.down_m_s,
            airspeed_m_s=t.airspeed_m_s,
            roll_rad=t.roll_rad,
            pitch_rad=t.pitch_rad,
            heading_rad=t.heading_rad,
            roll_rate_rad_s=t.roll_rate_rad_s,
            pitch_rate_rad_s=t.pitch_rate_rad_s,
            yaw_rate_rad_s=t.yaw_rate_rad_s,
            beta_rad=t.beta_rad,
        )

    def control_step(self, controls: Controls | None = None) -> None:
        """One controller step (or these controls instead), then the airframe steps until the next one."""
        c = controls if controls is not None else self.controller.update(self.nav)
        self.model.set_controls(c.aileron, c.elevator, c.rudder, c.throttle)
        if self.ground is not None:
            self.model.set_ground_amsl_m(self.ground_amsl_m(self.nav.east_m, self.nav.north_m))
        self.model.step(self._steps_per_control)
        self.truth = self.model.state()
        self.nav = self._nav(self.truth)
        if self.truth.alt_agl_m < CRASH_AGL_M:
            raise AirframeError(f"the aircraft hit the ground at t={self.time_s:.1f} s "
                                f"({self.nav.east_m:.0f} E, {self.nav.north_m:.0f} N)")

    @property
    def control_dt_s(self) -> float:
        return self.controller.dt_s

    def advance(self, seconds: float) -> None:
        """Fly for about `seconds` of simulated time (whole controller steps)."""
        for _ in range(max(1, int(round(seconds / self.control_dt_s)))):
            self.control_step()

