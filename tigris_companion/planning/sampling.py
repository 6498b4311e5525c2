"""State samplers: TIGRIS's informed sampler (Algorithm 2) and RIG-tree's uniform one.

States are (east_m, north_m, up_m, yaw_rad). Randomness comes only from the injected generator.
"""

from __future__ import annotations

import math

import numpy as np

from tigris_companion import geometry
from tigris_companion.belief.relief import ground_under_m
from tigris_companion.planning.problem import Problem

RELIEF_BACK_OFF_PASSES = 3


class InformedSampler:
    """Algorithm 2: draw a cell with weight = the reward of viewing it once at the optimal range,
    a point in it, then up and yaw uniformly, and back off along the heading by
    z * tan(theta - v_opt * Theta_v / 2) so the cell lands on image row v_opt.

    theta is the camera's pitch from nadir, Theta_v its vertical field of view and v_opt the
    image row aimed at (`planner.viewpoint_v`, 1 = bottom edge = nearest ground). Over relief z is
    the cell's depth below the camera, found by RELIEF_BACK_OFF_PASSES fixed-point steps from `up`.
    """

    def __init__(self, problem: Problem, rng: np.random.Generator):
        self.rng = rng
        self.problem = problem
        cam = problem.camera
        self.view_angle_rad = cam.pitch_from_nadir_rad - math.atan(problem.mission.planner.viewpoint_v * math.tan(cam.vfov_rad / 2))
        lo, hi = problem.altitude_band_m
        mid_up = 0.5 * (lo + hi)
        optimal_range_m = mid_up / math.cos(self.view_angle_rad)
        grid = problem.belief
        cells = np.flatnonzero(grid.inside)
        reward = problem.view_rewards(cells, optimal_range_m)
        total = reward.sum()
        self.cells = cells
        self.cdf = np.cumsum(reward) / total if total > 0 else np.linspace(1 / len(cells), 1, len(cells))

    def sample(self) -> np.ndarray:
        g = self.problem.belief.geometry
        lo, hi = self.problem.altitude_band_m
        k = self.cells[min(int(np.searchsorted(self.cdf, self.rng.random())), len(self.cells) - 1)]
        jitter = self.rng.random(2) - 0.5
        east = self.problem.belief.centres_east_m[k] + jitter[0] * g.cell_size_m
        north = self.problem.belief.centres_north_m[k] + jitter[1] * g.cell_size_m
        up = self.rng.uniform(lo, hi)
        yaw = self.rng.uniform(-math.pi, math.pi)
        tan_view, c, s = math.tan(self.view_angle_rad), math.cos(yaw), math.sin(yaw)
        back_m = up * tan_view
        cov = self.problem.coverage.kernel_args
        if cov.relief:  # the cell lies as deep below the camera as `up` plus the ground's fall from there to it
            cell_m = ground_under_m(east, north, cov)
            for _ in range(RELIEF_BACK_OFF_PASSES):
                depth_m = up + ground_under_m(east - back_m * c, north - back_m * s, cov) - cell_m
                back_m = max(depth_m, 0.0) * tan_view
        return np.array([east - back_m * c, north - back_m * s, up, yaw])


class UniformSampler:
    """RIG-tree's sampler: position uniform over the search polygon, up and yaw uniform."""

    def __init__(self, problem: Problem, rng: np.random.Generator):
        self.rng = rng
        self.problem = problem
        self.lo = problem.area_en_m.min(axis=0)
        self.hi = problem.area_en_m.max(axis=0)

    def sample(self) -> np.ndarray:
        lo_up, hi_up = self.problem.altitude_band_m
        while True:
            east, north = self.rng.uniform(self.lo, self.hi)
            if geometry.contains(self.problem.area_en_m, east, north):
                break
        return np.array([east, north, self.rng.uniform(lo_up, hi_up), self.rng.uniform(-math.pi, math.pi)])
