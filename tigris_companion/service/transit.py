"""Getting into the search area from outside it (pure): the entry pose and the Dubins transit to it.

An aircraft outside the area widened by its margin cannot start a search there: every edge of
the tree must stay within the margin (nor can one at the edge heading out). The service then
flies a Dubins transit to the nearest pose inside (`ENTRY_INSET_TURNS` turn radii in from the
boundary point nearest the aircraft, heading inwards) and searches from there; the transit is
charged to the budget.
"""

from __future__ import annotations

import numpy as np

from tigris_companion import geometry
from tigris_companion.planning.dubins import DubinsCurves

ENTRY_INSET_TURNS = 1.0  # the entry pose lies this many turn radii inside the boundary


def _nearest_boundary_point(polygon_en_m: np.ndarray, east_m: float, north_m: float) -> np.ndarray:
    a = polygon_en_m
    b = np.roll(polygon_en_m, -1, axis=0)
    ab = b - a
    p = np.array([east_m, north_m])
    t = np.clip(np.sum((p - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-12), 0.0, 1.0)
    nearest = a + t[:, None] * ab
    return nearest[int(np.argmin(np.linalg.norm(nearest - p, axis=1)))]


def entry_pose(polygon_en_m: np.ndarray, start: np.ndarray, inset_m: float) -> np.ndarray:
    """The pose (east_m, north_m, up_m, yaw_rad) `inset_m` inside the boundary point nearest `start`, heading inwards.

    On a concave boundary the inset point may fall outside; the inset is halved until it lies
    inside, and the area's vertex mean is the last resort.
    """
    start = np.asarray(start, dtype=float)
    edge = _nearest_boundary_point(polygon_en_m, start[0], start[1])
    inwards = edge - start[:2]  # from outside, towards the boundary; from inside, away from it
    if geometry.contains(polygon_en_m, start[0], start[1]).all():
        inwards = -inwards
    direction = inwards / max(float(np.linalg.norm(inwards)), 1e-9)
    depth = inset_m
    point = polygon_en_m.mean(axis=0)
    for _ in range(6):
        candidate = edge + depth * direction
        if bool(np.all(geometry.contains(polygon_en_m, candidate[0], candidate[1]))):
            point = candidate
            break
        depth /= 2
    heading = point - start[:2]
    return np.array([point[0], point[1], start[2], float(np.arctan2(heading[1], heading[0]))])


def outside_m(polygon_en_m: np.ndarray, pose) -> float:
    """How far [m] the pose lies outside the area (0 inside)."""
    return float(geometry.distance_outside_m(polygon_en_m, pose[0], pose[1])[0])


def transit_path(polygon_en_m: np.ndarray, start, turn_radius_m: float, spacing_m: float) -> np.ndarray:
    """Dense poses (N, 4) of the Dubins transit from `start` to the entry pose, both included."""
    start = np.asarray(start, dtype=float)
    goal = entry_pose(polygon_en_m, start, ENTRY_INSET_TURNS * turn_radius_m)
    return DubinsCurves(turn_radius_m).sample(start, goal, spacing_m)
