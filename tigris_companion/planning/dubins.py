"""Dubins curves for a fixed-wing, through OMPL (the only module that imports ompl).

The planner's state is R^3 x SO(2): (east_m, north_m, up_m, yaw_rad). The horizontal motion is
the shortest Dubins curve of OMPL's `DubinsStateSpace` for the turn radius; altitude changes
linearly with distance along it, which is the Dubins-airplane solution whenever the climb fits
the maximum climb angle over the horizontal length (the "low altitude" case of Chitsaz and
LaValle). `steer` clamps the climb so that case always holds, so OMPL's 3-D Dubins-airplane
spaces are not needed.

Lengths come from OMPL; sample poses from the closed-form word of `dubins_closed_form`, computed
once per edge (OMPL's Python binding recomputes the whole path on every `interpolate` call). The
planner's compiled inner loop takes its lengths from that closed form too
(`dubins_closed_form.steer`); tests hold both to OMPL.
"""

from __future__ import annotations

import math

import numpy as np
from ompl import base as ob

from tigris_companion.planning import dubins_closed_form


class DubinsCurves:
    """Lengths and sampled poses of Dubins curves with one turn radius [m]."""

    def __init__(self, turn_radius_m: float, max_climb_angle_rad: float = math.radians(90.0)):
        self.turn_radius_m = float(turn_radius_m)
        self.max_climb_slope = math.tan(max_climb_angle_rad)
        self._space = ob.DubinsStateSpace(self.turn_radius_m, False)
        self._a = self._space.allocState()
        self._b = self._space.allocState()

    def _set(self, a, b) -> None:
        self._a.setXY(float(a[0]), float(a[1]))
        self._a.setYaw(float(a[3]))
        self._b.setXY(float(b[0]), float(b[1]))
        self._b.setYaw(float(b[3]))

    def length_m(self, a, b) -> float:
        """Horizontal length [m] of the shortest Dubins curve from pose a to pose b."""
        self._set(a, b)
        return self._space.distance(self._a, self._b)

    def sample(self, a, b, spacing_m: float, length_m: float | None = None) -> np.ndarray:
        """Poses (N, 4) along the curve a -> b, both ends included, at most `spacing_m` apart."""
        if length_m is None:
            length_m = self.length_m(a, b)
        return dubins_closed_form.sample(np.asarray(a, dtype=float), np.asarray(b, dtype=float), float(spacing_m),
                                         float(length_m), self.turn_radius_m)

    def pose_at(self, a, b, distance_m: float, length_m: float | None = None) -> np.ndarray:
        """The pose `distance_m` along the curve a -> b (clamped to its ends)."""
        if length_m is None:
            length_m = self.length_m(a, b)
        t = 1.0 if length_m <= 0 else min(max(distance_m / length_m, 0.0), 1.0)
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        return dubins_closed_form.poses_between(a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3], self.turn_radius_m,
                                                np.array([t]))[0]

    def climb_limited_up_m(self, from_up_m: float, to_up_m: float, length_m: float) -> float:
        """`to_up_m` moved towards `from_up_m` so the climb over `length_m` fits the maximum slope."""
        reach = self.max_climb_slope * length_m
        return float(min(max(to_up_m, from_up_m - reach), from_up_m + reach))
