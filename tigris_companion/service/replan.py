"""Where to replan from and when (pure): progress along the flown path, lookahead, triggers.

A replan starts from the pose the aircraft will have reached when the new mission takes effect:
the current progress along the mission's dense path plus the distance flown during planning
and upload. The path up to there (the committed prefix) is kept in the new mission, so the
aircraft never has to turn back to meet it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tigris_companion.autopilot.mavlink_ids import MavCmd
from tigris_companion.geo import Origin
from tigris_companion.geometry import arc_length_m

SEARCH_WINDOW_M = 600.0  # progress is searched this far ahead of the last known progress


class PathProgress:
    """Tracks how far along a dense path (N, 4) the aircraft is, never jumping backwards."""

    def __init__(self, poses_enu: np.ndarray):
        self.poses = np.asarray(poses_enu, dtype=float)
        self.s_m = arc_length_m(self.poses)
        self.index = 0

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    def update(self, east_m: float, north_m: float, max_advance_m: float = SEARCH_WINDOW_M) -> int:
        """Move to the nearest dense pose at most `max_advance_m` ahead; returns its index.

        Bound the advance by the distance flown since the last update (plus slack): a Dubins path
        that loops back near itself must not make progress skip the loop.
        """
        reach = min(max_advance_m, SEARCH_WINDOW_M)
        hi = int(np.searchsorted(self.s_m, self.s_m[self.index] + reach, side="right"))
        window = self.poses[self.index : max(hi, self.index + 1)]
        d2 = (window[:, 0] - east_m) ** 2 + (window[:, 1] - north_m) ** 2
        self.index += int(np.argmin(d2))
        return self.index

    def ahead(self, distance_m: float) -> int:
        """Index of the dense pose `distance_m` ahead of the current progress (clamped to the end)."""
        target = self.s_m[self.index] + max(distance_m, 0.0)
        return min(int(np.searchsorted(self.s_m, target)), len(self.poses) - 1)

    def remaining_m(self) -> float:
        return float(self.s_m[-1] - self.s_m[self.index])


def lookahead_m(airspeed_m_s: float, planning_s: float, upload_s: float, vehicle_rate: float, margin_s: float = 2.0) -> float:
    """Distance [m] the aircraft flies while a replan is computed and uploaded.

    `vehicle_rate` is vehicle seconds per wall second (1 on a real aircraft; the speed-up of a
    SITL running faster than real time).
    """
    return airspeed_m_s * (planning_s + upload_s + margin_s) * max(vehicle_rate, 0.0)


@dataclass(frozen=True)
class ReplanPolicy:
    period_s: float  # replan at least this often [s of vehicle time]; 0 disables
    on_detection: bool  # replan when a cell's belief rises to the confidence threshold (a likely target)
    entropy_drop_bits: float  # replan when the belief's entropy fell this much since the last plan; 0 disables
    wind_change_m_s: float = 0.0  # replan when the wind planned with moved this much since the last plan; 0 disables

    def due(self, *, since_last_s: float, detections_since: int, entropy_drop_bits: float,
            wind_change_m_s: float = 0.0) -> str | None:
        """The reason a replan is due now, or None."""
        if self.on_detection and detections_since > 0:
            return f"{detections_since} new likely target cell(s)"
        if self.entropy_drop_bits > 0 and entropy_drop_bits >= self.entropy_drop_bits:
            return f"entropy fell {entropy_drop_bits:.1f} bit"
        if self.wind_change_m_s > 0 and wind_change_m_s >= self.wind_change_m_s:
            return f"the wind changed by {wind_change_m_s:.1f} m/s"
        if self.period_s > 0 and since_last_s >= self.period_s:
            return f"{since_last_s:.0f} s since the last plan"
        return None


def join_paths(committed: np.ndarray, new: np.ndarray) -> np.ndarray:
    """The committed prefix followed by the new plan, which starts at the prefix's last pose."""
    if len(committed) == 0:
        return np.asarray(new, dtype=float)
    return np.concatenate([committed, new[1:]])


def poses_along_items(items: list, origin: Origin, spacing_m: float = 10.0) -> np.ndarray:
    """Dense poses (N, 4) along the waypoints of a mission, for tracking progress after a restart.

    The mission's chords stay within a few metres of the planned curve, so the waypoint
    polyline is a good enough path to measure progress on; the item altitude is taken as up.
    """
    nav = [i for i in items if i.command == MavCmd.NAV_WAYPOINT and i.seq > 0]
    if not nav:
        return np.empty((0, 4))
    lat = np.array([i.lat_deg for i in nav])
    lon = np.array([i.lon_deg for i in nav])
    east, north, _ = origin.to_enu(lat, lon, np.full(len(nav), origin.alt_amsl_m))
    points = np.column_stack([np.atleast_1d(east), np.atleast_1d(north), [i.z for i in nav]])
    out = [np.append(points[0], 0.0)]
    for a, b in zip(points[:-1], points[1:]):
        d = b - a
        n = max(1, int(np.ceil(np.hypot(d[0], d[1]) / spacing_m)))
        yaw = float(np.arctan2(d[1], d[0]))
        out += [np.append(a + d * k / n, yaw) for k in range(1, n + 1)]
    poses = np.array(out)
    if len(poses) > 1:
        poses[0, 3] = poses[1, 3]
    return poses
