"""The autopilot's wind estimate, as ArduPilot and PX4 send it, and the rule the service trusts it by (pure).

The two autopilots send the wind differently (both cited from their sources):
- ArduPilot, WIND (168): ``GCS_MAVLINK_Plane::send_wind`` sends ``direction = degrees(atan2(-wind.y,
  -wind.x))``, the direction the wind comes FROM in degrees clockwise from north (-180 to 180, not
  wrapped), ``speed = wind.length()`` (the 3-D vector's length) and ``speed_z = wind.z``, where
  ``wind`` is ``AP::ahrs().wind_estimate()``, the air mass's velocity in NED.
- PX4, WIND_COV (231): ``MavlinkStreamWindCov`` sends ``wind_x = windspeed_north`` and ``wind_y =
  windspeed_east`` of its ``wind`` topic: the velocity the air moves WITH (where it blows to), NED,
  and ``var_horiz`` the sum of their variances.

`Wind` keeps the air mass's velocity north and east [m/s] (where it blows to), whatever the source.

`WindRule.choose` takes the newest estimate when it is fresh (at most `stale_s` old), finite and
plausible (slower than the airspeed: a wind at or above it would stop the aircraft); otherwise the
last estimate it took, if that is at most `hold_s` old; otherwise the mission's forecast wind, if
it gives one; otherwise calm. It never returns NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

STALE_S = 10.0  # an estimate older than this is not the wind now
HOLD_S = 120.0  # the last good estimate stands in for this long after the estimates stop or go bad


@dataclass(frozen=True)
class Wind:
    """The air mass's velocity [m/s] north and east (where it blows to), and where the figure came from."""

    north_m_s: float
    east_m_s: float
    source: str  # "WIND" (ArduPilot), "WIND_COV" (PX4), "held", "forecast", "calm"

    @property
    def speed_m_s(self) -> float:
        return math.hypot(self.north_m_s, self.east_m_s)

    @property
    def from_deg(self) -> float:
        """Where it comes from, degrees clockwise from north in [0, 360)."""
        return math.degrees(math.atan2(-self.east_m_s, -self.north_m_s)) % 360.0

    @classmethod
    def from_direction(cls, from_deg: float, speed_m_s: float, source: str) -> "Wind":
        """A wind of `speed_m_s` coming from `from_deg` (clockwise from north)."""
        a = math.radians(from_deg)
        return cls(-speed_m_s * math.cos(a), -speed_m_s * math.sin(a), source)

    def describe(self) -> str:
        return "calm" if self.speed_m_s < 0.05 else f"{self.speed_m_s:.1f} m/s from {self.from_deg:03.0f}"


def wind_from_ardupilot(direction_deg: float, speed_m_s: float, speed_z_m_s: float) -> Wind:
    """WIND (168) as ArduPilot fills it (module docstring): the horizontal part of its 3-D speed, from `direction_deg`."""
    horizontal = math.sqrt(max(speed_m_s**2 - speed_z_m_s**2, 0.0)) if math.isfinite(speed_z_m_s) else speed_m_s
    return Wind.from_direction(direction_deg, horizontal, "WIND")


def wind_from_px4(wind_x_m_s: float, wind_y_m_s: float) -> Wind:
    """WIND_COV (231) as PX4 fills it (module docstring): north and east, where the air blows to."""
    return Wind(wind_x_m_s, wind_y_m_s, "WIND_COV")


@dataclass
class WindRule:
    """Which wind to plan with (module docstring); `choose` returns it and, when the choice changed kind, why."""

    airspeed_m_s: float
    forecast: Wind | None = None
    stale_s: float = STALE_S
    hold_s: float = HOLD_S
    _taken: Wind | None = field(default=None, init=False)  # the last estimate taken, and when it was received
    _taken_s: float = field(default=-math.inf, init=False)
    _said: str = field(default="", init=False)  # the kind of the last choice announced

    def choose(self, estimate: Wind | None, estimate_s: float, now_s: float) -> tuple[Wind, str | None]:
        """The wind to use at `now_s` given the newest `estimate` (received at `estimate_s`), and a line to
        announce when the reason for the choice changed (else None)."""
        problem = self._problem(estimate, estimate_s, now_s)
        if problem is None:
            self._taken, self._taken_s = estimate, estimate_s
            wind, why = estimate, f"wind {estimate.describe()} ({estimate.source})"
        elif self._taken is not None and now_s - self._taken_s <= self.hold_s:
            wind = Wind(self._taken.north_m_s, self._taken.east_m_s, "held")
            why = f"wind estimate {problem}: holding {wind.describe()}"
        elif self.forecast is not None:
            wind, why = self.forecast, f"wind estimate {problem}: forecast {self.forecast.describe()}"
        else:
            wind, why = Wind(0.0, 0.0, "calm"), f"wind estimate {problem}: planning in calm air"
        kind = wind.source if problem is None else f"{wind.source}:{problem.split()[0]}"
        said, self._said = (None if kind == self._said else why), kind
        return wind, said

    def _problem(self, estimate: Wind | None, estimate_s: float, now_s: float) -> str | None:
        if estimate is None:
            return "missing"
        if not (math.isfinite(estimate.north_m_s) and math.isfinite(estimate.east_m_s)):
            return "not a number"
        if now_s - estimate_s > self.stale_s:
            return f"stale ({now_s - estimate_s:.0f} s old)"
        if estimate.speed_m_s >= self.airspeed_m_s:
            return f"implausible ({estimate.speed_m_s:.0f} m/s, at or above the airspeed)"
        return None
