"""Altitudes that follow the ground: a planned path's heights above ground turned into AMSL (pure).

The planner plans heights above the ground (`vehicle.altitude_agl_m`); the autopilot flies
altitudes. `required_amsl_m` gives, at every dense pose of a path, the lowest altitude that
keeps the pose's planned height above the highest ground within `corridor_m` across the track
(the aircraft flies beside the plan: chord deviation plus cross-track error), and then raises it
where needed so that no climb is steeper than the aircraft's gradient (a backward pass: start
climbing early enough) and no descent either (a forward pass: the path stays above what it
must clear after a crest). Both passes only raise, so every pose still clears its ground.

`leg_lift_m` then raises the chord ends so that the straight altitude line between them (what
ArduPlane, PX4 and the project's SITL fly between waypoints, docs/terrain.md) stays on or above
that profile at every dense pose it spans.
"""

from __future__ import annotations

import numpy as np

from tigris_companion.terrain.ground import Terrain


def corridor_ground_m(ground: Terrain, poses_enu: np.ndarray, corridor_m: float) -> np.ndarray:
    """The highest ground [m AMSL] at each pose and at `corridor_m` to either side of its heading,
    and halfway; NaN where the ground is unknown."""
    e, n, yaw = poses_enu[:, 0], poses_enu[:, 1], poses_enu[:, 3]
    across = np.stack([-np.sin(yaw), np.cos(yaw)], axis=1)
    offsets = np.array([-1.0, -0.5, 0.0, 0.5, 1.0]) * corridor_m
    heights = np.stack([ground.height_amsl_m(e + d * across[:, 0], n + d * across[:, 1]) for d in offsets])
    return np.where(np.isnan(heights).any(axis=0), np.nan, heights.max(axis=0))


def limit_gradient(floor_m: np.ndarray, s_m: np.ndarray, gradient: float) -> np.ndarray:
    """The lowest profile on or above `floor_m` (at path distances `s_m`) whose slope is within +-`gradient`."""
    h = np.array(floor_m, dtype=float)
    ds = np.diff(s_m)
    for k in range(len(h) - 2, -1, -1):  # climbs: be high enough before the rise
        h[k] = max(h[k], h[k + 1] - gradient * ds[k])
    for k in range(1, len(h)):  # descents: stay high enough after the crest
        h[k] = max(h[k], h[k - 1] - gradient * ds[k - 1])
    return h


def required_amsl_m(ground: Terrain, poses_enu: np.ndarray, s_m: np.ndarray, corridor_m: float,
                    gradient: float) -> np.ndarray:
    """The profile of the module docstring [m AMSL] at each pose of `poses_enu` (N, 4: east, north, height
    above ground, yaw; `s_m` their distance along the path, geometry.arc_length_m); NaN everywhere if any
    pose's ground is unknown."""
    floor = corridor_ground_m(ground, poses_enu, corridor_m) + poses_enu[:, 2]
    if np.isnan(floor).any():
        return np.full(len(floor), np.nan)
    return limit_gradient(floor, s_m, gradient)


def leg_lift_m(profile_m: np.ndarray, s_m: np.ndarray, keep: list[int]) -> np.ndarray:
    """Altitudes [m AMSL] for the chord ends `keep` (indices into the profile): each end at its profile
    height, raised by the largest shortfall of the straight line below the profile on either leg it ends."""
    ends = profile_m[keep]
    shortfall = np.zeros(len(keep) - 1)
    for leg, (i, j) in enumerate(zip(keep[:-1], keep[1:])):
        t = (s_m[i : j + 1] - s_m[i]) / max(s_m[j] - s_m[i], 1e-9)
        line = ends[leg] + t * (ends[leg + 1] - ends[leg])
        shortfall[leg] = max(float(np.max(profile_m[i : j + 1] - line)), 0.0)
    lift = np.zeros(len(keep))
    lift[:-1] = shortfall
    lift[1:] = np.maximum(lift[1:], shortfall)
    return ends + lift
