"""The ground under the coverage kernels: heights above a datum (the DEM's lowest sample) at every cell
centre and under any point, and camera rays cast onto it (compiled with numba).

`relief_args` fills `coverage.CoverageArgs`' ground fields from a `terrain.ground.Terrain` (zeros on
flat ground, where nothing reads them). Every height here is above that datum; a pose's height is
above the ground under it (`above_datum` converts), as the planner plans and the telemetry reports it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from tigris_companion.jit import njit

if TYPE_CHECKING:
    from tigris_companion.belief.grid import GridGeometry
    from tigris_companion.terrain.ground import Terrain

CAST_ITERATIONS = 30  # bisections of the step a ray crosses the ground in: 2**-30 of it


def relief_args(ground: Terrain | None, grid: GridGeometry, inside: np.ndarray) -> dict:
    """`coverage.CoverageArgs`' ground fields: over `ground`, heights above its lowest sample (the datum); else zeros."""
    if ground is None:
        return {"relief": False, "cell_ground_m": np.zeros(grid.size), "ground_lo_m": 0.0, "ground_hi_m": 0.0,
                "dem_m": np.zeros((1, 1)), "dem_south_west_e_m": 0.0, "dem_south_west_n_m": 0.0, "dem_step_m": 1.0,
                "dem_top_m": 0.0}
    datum = ground.lowest_amsl_m
    heights = ground.heights_or_top_amsl_m(*grid.centres_en_m()) - datum
    area = heights[inside] if inside.any() else heights
    return {"relief": True, "cell_ground_m": np.ascontiguousarray(heights), "ground_lo_m": float(area.min()),
            "ground_hi_m": float(area.max()), "dem_m": np.ascontiguousarray(ground.heights_amsl_m - datum),
            "dem_south_west_e_m": float(ground.south_west_en_m[0]), "dem_south_west_n_m": float(ground.south_west_en_m[1]),
            "dem_step_m": float(ground.step_m), "dem_top_m": ground.top_amsl_m - datum}


@njit
def ground_under_m(east_m, north_m, cov):
    """The ground [m above the datum] at a point: `Terrain.height_or_top_amsl_m` compiled (bilinear; the
    highest sample outside the DEM or next to a void); 0 on flat ground."""
    if not cov.relief:
        return 0.0
    dem = cov.dem_m
    rows, cols = dem.shape
    row = (north_m - cov.dem_south_west_n_m) / cov.dem_step_m
    col = (east_m - cov.dem_south_west_e_m) / cov.dem_step_m
    if not (0.0 <= col <= cols - 1 and 0.0 <= row <= rows - 1):
        return cov.dem_top_m
    c0 = min(max(int(np.floor(col)), 0), max(cols - 2, 0))
    r0 = min(max(int(np.floor(row)), 0), max(rows - 2, 0))
    fc, fr = min(max(col - c0, 0.0), 1.0), min(max(row - r0, 0.0), 1.0)
    c1, r1 = min(c0 + 1, cols - 1), min(r0 + 1, rows - 1)
    top = dem[r0, c0] * (1 - fc) + dem[r0, c1] * fc
    bottom = dem[r1, c0] * (1 - fc) + dem[r1, c1] * fc
    h = top * (1 - fr) + bottom * fr
    return h if np.isfinite(h) else cov.dem_top_m


@njit
def above_datum(poses, cov):
    """`poses` (N, 4: east, north, height above the ground under the camera, yaw) with their heights above
    the datum instead: the same array on flat ground, a copy over relief."""
    if not cov.relief:
        return poses
    out = poses.copy()
    for k in range(poses.shape[0]):
        out[k, 2] = poses[k, 2] + ground_under_m(poses[k, 0], poses[k, 1], cov)
    return out


@njit
def cast_rays(east0, north0, height, rays, max_range_m, cov):
    """Where the rays (k, 3, ENU, unit length) from a camera `height` above the datum first meet the ground:
    (points (k, 3) with heights above the datum, distances [m]); distance inf for a ray that does not within
    `max_range_m`. Marched in half DEM steps, then bisected (a ridge thinner than half a step can be missed)."""
    k_rays = rays.shape[0]
    points = np.full((k_rays, 3), np.nan)
    dist = np.full(k_rays, np.inf)
    step = 0.5 * cov.dem_step_m
    for k in range(k_rays):
        de, dn, dz = rays[k, 0], rays[k, 1], rays[k, 2]
        lo = 0.0
        t = 0.0
        while t < max_range_m:
            t = min(t + step, max_range_m)
            if height + t * dz <= ground_under_m(east0 + t * de, north0 + t * dn, cov):
                hi = t
                for _ in range(CAST_ITERATIONS):
                    mid = 0.5 * (lo + hi)
                    if height + mid * dz <= ground_under_m(east0 + mid * de, north0 + mid * dn, cov):
                        hi = mid
                    else:
                        lo = mid
                points[k, 0], points[k, 1], points[k, 2] = east0 + hi * de, north0 + hi * dn, height + hi * dz
                dist[k] = hi
                break
            lo = t
    return points, dist
