"""The vehicle's recent poses on the VEHICLE clock, for posing camera frames (pure).

Fed with plain values from three MAVLink messages (the caller converts them):
- SYSTEM_TIME (time_unix_usec, time_boot_ms) maps the autopilot's boot clock to Unix time;
- GLOBAL_POSITION_INT (time_boot_ms, lat, lon [deg], relative_alt [m above home]);
- ATTITUDE (time_boot_ms, roll, pitch, yaw [rad]; yaw as MAVLink sends it: 0 = north, clockwise).

Samples are kept on the boot clock, as local ENU poses about the mission origin (up = height
above the ground: the origin's altitude on flat ground; over a mission's terrain, its DEM under
the aircraft, or its highest sample outside the sampled region), at most `capacity` per stream.
`at(capture_time_unix_s)` converts the capture time with the latest SYSTEM_TIME, then
interpolates the position linearly and each angle on the circle; it refuses (pose None, with a
reason) unless both the position and the attitude stream hold a sample within `max_pose_gap_s`
before and after the capture time. See docs/observation-feed.md, "Time".
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from tigris_companion.angles import wrap_pi
from tigris_companion.belief.frame_update import Pose
from tigris_companion.geo import Origin
from tigris_companion.terrain.ground import Terrain

REBOOT_BACKSTEP_S = 5.0  # a boot time this far behind the newest means the autopilot restarted [s]
MAX_RANGE_M = 100_000.0  # positions farther from the origin are rejected (e.g. lat = lon = 0 before a fix)


class Refusal(str, Enum):
    """Why no pose is given for a capture time."""

    NO_CLOCK = "no_clock"  # no SYSTEM_TIME with a valid Unix time yet
    NO_TELEMETRY = "no_telemetry"  # no position or no attitude sample yet
    STALE = "stale"  # before the oldest sample kept
    FUTURE = "future"  # later than the newest telemetry by more than max_pose_gap_s
    PENDING = "pending"  # no sample after it yet, but one may still come: ask again later
    GAP = "gap"  # inside the history, but no sample within max_pose_gap_s on both sides


@dataclass(frozen=True)
class PoseLookup:
    pose: Pose | None
    refusal: Refusal | None = None
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.pose is not None


class _Stream:
    """Time-sorted samples of one message on the boot clock, at most `capacity`."""

    def __init__(self, capacity: int):
        self.capacity = capacity
        self.times_s: list[float] = []
        self.values: list[tuple[float, ...]] = []

    def __len__(self) -> int:
        return len(self.times_s)

    def add(self, t_s: float, value: tuple[float, ...]) -> None:
        if not self.times_s or t_s > self.times_s[-1]:
            self.times_s.append(t_s)
            self.values.append(value)
        else:
            i = bisect.bisect_left(self.times_s, t_s)
            if i < len(self.times_s) and self.times_s[i] == t_s:
                self.values[i] = value
            else:
                self.times_s.insert(i, t_s)
                self.values.insert(i, value)
        excess = len(self.times_s) - self.capacity
        if excess > 0:
            del self.times_s[:excess]
            del self.values[:excess]

    def clear(self) -> None:
        self.times_s.clear()
        self.values.clear()

    def bracket(self, t_s: float) -> tuple[int | None, int | None]:
        """Indices of the last sample at or before t and the first at or after t."""
        i = bisect.bisect_left(self.times_s, t_s)
        after = i if i < len(self.times_s) else None
        if after is not None and self.times_s[after] == t_s:
            return after, after
        return (i - 1 if i > 0 else None), after


class PoseHistory:
    """Recent position and attitude samples; `at(t)` poses a capture time (see the module doc)."""

    def __init__(self, origin: Origin, *, max_pose_gap_s: float = 0.5, capacity: int = 4096,
                 home_alt_amsl_m: float | None = None, ground: Terrain | None = None):
        if not max_pose_gap_s > 0 or capacity < 2:
            raise ValueError(f"need max_pose_gap_s > 0 and capacity >= 2, got {max_pose_gap_s!r}, {capacity!r}")
        self.origin = origin
        self.max_pose_gap_s = max_pose_gap_s
        self.home_alt_amsl_m = origin.alt_amsl_m if home_alt_amsl_m is None else home_alt_amsl_m
        self.ground = ground
        self._pos = _Stream(capacity)
        self._att = _Stream(capacity)
        self._offset_s: float | None = None  # Unix time minus boot time [s]
        self._newest_boot_s: float | None = None
        self.reboots = 0
        self.rejected = 0  # samples with non-finite or implausible values

    # --- input ------------------------------------------------------------------------------

    def set_home_alt_amsl_m(self, alt_amsl_m: float) -> None:
        """The datum of relative altitudes [m AMSL] (HOME_POSITION); applies to later samples."""
        self.home_alt_amsl_m = float(alt_amsl_m)

    def add_system_time(self, time_unix_usec: int, time_boot_ms: int) -> None:
        """SYSTEM_TIME. A zero Unix time (no GPS time yet) is ignored."""
        if time_unix_usec <= 0:
            return
        self._boot(time_boot_ms)
        self._offset_s = (int(time_unix_usec) - int(time_boot_ms) * 1000) / 1e6  # exact to the microsecond

    def add_position(self, time_boot_ms: int, lat_deg: float, lon_deg: float, relative_alt_m: float) -> None:
        """GLOBAL_POSITION_INT, converted to degrees and metres."""
        if not (all(map(math.isfinite, (lat_deg, lon_deg, relative_alt_m))) and -90 <= lat_deg <= 90
                and -180 <= lon_deg <= 180):
            self.rejected += 1
            return
        east, north, _ = self.origin.to_enu(lat_deg, lon_deg, self.origin.alt_amsl_m)
        if math.hypot(east, north) > MAX_RANGE_M:
            self.rejected += 1
            return
        up = relative_alt_m + self.home_alt_amsl_m - self._ground_amsl_m(float(east), float(north))
        self._pos.add(self._boot(time_boot_ms), (float(east), float(north), float(up)))

    def _ground_amsl_m(self, east_m: float, north_m: float) -> float:
        return self.origin.alt_amsl_m if self.ground is None else self.ground.height_or_top_amsl_m(east_m, north_m)

    def add_attitude(self, time_boot_ms: int, roll_rad: float, pitch_rad: float, yaw_rad: float) -> None:
        """ATTITUDE as MAVLink sends it (yaw 0 = north, clockwise); stored with ENU yaw."""
        if not all(map(math.isfinite, (roll_rad, pitch_rad, yaw_rad))):
            self.rejected += 1
            return
        self._att.add(self._boot(time_boot_ms), (wrap_pi(math.pi / 2 - yaw_rad), pitch_rad, roll_rad))

    def _boot(self, time_boot_ms: int) -> float:
        t = time_boot_ms / 1000.0
        if self._newest_boot_s is not None and t < self._newest_boot_s - REBOOT_BACKSTEP_S:
            self._pos.clear()
            self._att.clear()
            self._offset_s = None
            self._newest_boot_s = None
            self.reboots += 1
        if self._newest_boot_s is None or t > self._newest_boot_s:
            self._newest_boot_s = t
        return t

    # --- queries ----------------------------------------------------------------------------

    @property
    def clock_offset_s(self) -> float | None:
        """Vehicle Unix time minus vehicle boot time [s], from the latest SYSTEM_TIME."""
        return self._offset_s

    def unix_s(self, time_boot_ms: int) -> float | None:
        """A boot time on the vehicle's Unix clock [s], None before SYSTEM_TIME."""
        return None if self._offset_s is None else time_boot_ms / 1000.0 + self._offset_s

    @property
    def newest_unix_s(self) -> float | None:
        """The newest position or attitude sample on the vehicle's Unix clock [s]."""
        times = [s.times_s[-1] for s in (self._pos, self._att) if len(s)]
        return None if self._offset_s is None or not times else max(times) + self._offset_s

    @property
    def oldest_unix_s(self) -> float | None:
        """The first time both streams cover [s]."""
        if self._offset_s is None or not len(self._pos) or not len(self._att):
            return None
        return max(self._pos.times_s[0], self._att.times_s[0]) + self._offset_s

    def __len__(self) -> int:
        return len(self._pos) + len(self._att)

    def latest(self) -> Pose | None:
        """The newest position with the newest attitude (no interpolation), None if either is missing."""
        if not len(self._pos) or not len(self._att):
            return None
        t = self._pos.times_s[-1] + (self._offset_s or 0.0)
        e, n, u = self._pos.values[-1]
        yaw, pitch, roll = self._att.values[-1]
        return Pose(t, e, n, u, yaw, pitch, roll)

    def at(self, capture_time_unix_s: float) -> PoseLookup:
        """The interpolated pose at a capture time on the vehicle clock, or why there is none."""
        if self._offset_s is None:
            return PoseLookup(None, Refusal.NO_CLOCK, "no SYSTEM_TIME yet")
        if not len(self._pos) or not len(self._att):
            return PoseLookup(None, Refusal.NO_TELEMETRY, "no position or attitude yet")
        # To the microsecond: a Unix time as a double resolves only ~0.2 us, so a capture time
        # given at a sample's exact time would otherwise fall a hair beside it.
        t = round(capture_time_unix_s - self._offset_s, 6)
        gap = self.max_pose_gap_s
        oldest = max(self._pos.times_s[0], self._att.times_s[0])
        newest = max(self._pos.times_s[-1], self._att.times_s[-1])
        if t < oldest:
            return PoseLookup(None, Refusal.STALE, f"{oldest - t:.3f} s before the oldest telemetry kept")
        if t > newest + gap:
            return PoseLookup(None, Refusal.FUTURE, f"{t - newest:.3f} s after the newest telemetry")
        parts = []
        for name, stream in (("position", self._pos), ("attitude", self._att)):
            before, after = stream.bracket(t)
            if after is None:
                return PoseLookup(None, Refusal.PENDING, f"no {name} after it yet")
            tb, ta = stream.times_s[before], stream.times_s[after]
            if t - tb > gap or ta - t > gap:
                return PoseLookup(None, Refusal.GAP, f"{name} samples {t - tb:.3f} s before and {ta - t:.3f} s after")
            w = 0.0 if ta == tb else (t - tb) / (ta - tb)
            parts.append((stream.values[before], stream.values[after], w))
        (p0, p1, wp), (a0, a1, wa) = parts
        east, north, up = (float(x) for x in np.asarray(p0) + wp * (np.asarray(p1) - np.asarray(p0)))
        yaw, pitch, roll = (wrap_pi(x0 + wa * wrap_pi(x1 - x0)) for x0, x1 in zip(a0, a1))
        return PoseLookup(Pose(capture_time_unix_s, east, north, up, yaw, pitch, roll))
