"""Synthetic DEMs written the way real ones are: SRTM .hgt tiles and GeoTIFFs with GeoTIFF keys."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from tigris_companion.terrain.dem import SRTM_VOID
from tigris_companion.terrain.ground import Terrain
from tigris_companion.terrain.synthetic import AREA, GEOGRAPHIC, POINT, PROJECTED, write_geotiff  # noqa: F401 (for the tests)

def write_hgt(folder: Path, south: int, west: int, height_m, side: int = 1201) -> Path:
    """An .hgt tile whose SW corner is (south, west); height_m(lat, lon) -> heights, rounded to int16."""
    name = f"{'N' if south >= 0 else 'S'}{abs(south):02d}{'E' if west >= 0 else 'W'}{abs(west):03d}.hgt"
    step = 1.0 / (side - 1)
    lat = south + 1 - step * np.arange(side)[:, None]
    lon = west + step * np.arange(side)[None, :]
    h = np.rint(np.broadcast_to(height_m(lat, lon), (side, side))).astype(">i2")
    path = folder / name
    path.write_bytes(h.tobytes())
    return path


def void(heights: np.ndarray, rows: slice, cols: slice) -> np.ndarray:
    out = np.array(heights, dtype=float)
    out[rows, cols] = SRTM_VOID
    return out


def ridge(base_m: float, ridge_m: float, ridge_east_m: float = 0.0, width_m: float = 60.0,
          half_m: float = 2000.0, step_m: float = 20.0) -> Terrain:
    """Flat ground at `base_m` AMSL with a north-south Gaussian ridge `ridge_m` high at `ridge_east_m`,
    sampled every `step_m` over +-`half_m`."""
    n = int(2 * half_m / step_m) + 1
    east = -half_m + step_m * np.arange(n)
    heights = base_m + ridge_m * np.exp(-(((east - ridge_east_m) / width_m) ** 2))
    return Terrain((-half_m, -half_m), step_m, np.tile(heights, (n, 1)), 0, "ridge")


SLOPED_STEP_M = 25.0
SLOPED_HALF_M = 3000.0

# three sloped DEMs under the default mission's area (and the paper's), for the footprint tests
SLOPED = {
    "tilted": lambda e, n: 500.0 + 0.2 * (e + n) / math.sqrt(2),  # a plane, 20 % to the north-east
    "ridge": lambda e, n: 500.0 + 300.0 * np.exp(-(((e - 0.3 * n) / 500.0) ** 2)),  # 300 m across the area
    "hills": lambda e, n: 500.0 + 120.0 * np.sin(e / 600.0) * np.cos(n / 450.0) - 150.0 * np.exp(-((n + 400.0) / 300.0) ** 2),
}


def sampled(heights_of) -> Terrain:
    """`heights_of(east_m, north_m)` sampled every SLOPED_STEP_M over +-SLOPED_HALF_M about the origin."""
    n = int(2 * SLOPED_HALF_M / SLOPED_STEP_M) + 1
    ax = -SLOPED_HALF_M + SLOPED_STEP_M * np.arange(n)
    east, north = np.meshgrid(ax, ax)
    return Terrain((-SLOPED_HALF_M, -SLOPED_HALF_M), SLOPED_STEP_M, heights_of(east, north), 0, "sloped")


def over(mission, ground: Terrain | None):
    """`mission` over `ground` (as if its terrain file had been read)."""
    m = mission.model_copy()
    m._ground = ground
    return m
