"""Sloped test DEMs under the default mission's area (and the paper's), built in memory as `Terrain`s."""

from __future__ import annotations

import math

import numpy as np

from tigris_companion.terrain.ground import Terrain

STEP_M = 25.0
HALF_M = 3000.0

DEMS = {
    "tilted": lambda e, n: 500.0 + 0.2 * (e + n) / math.sqrt(2),  # a plane, 20 % to the north-east
    "ridge": lambda e, n: 500.0 + 300.0 * np.exp(-(((e - 0.3 * n) / 500.0) ** 2)),  # 300 m across the area
    "hills": lambda e, n: 500.0 + 120.0 * np.sin(e / 600.0) * np.cos(n / 450.0) - 150.0 * np.exp(-((n + 400.0) / 300.0) ** 2),
}


def terrain(heights_of) -> Terrain:
    """`heights_of(east_m, north_m)` sampled every STEP_M over +-HALF_M about the origin."""
    n = int(2 * HALF_M / STEP_M) + 1
    ax = -HALF_M + STEP_M * np.arange(n)
    east, north = np.meshgrid(ax, ax)
    return Terrain((-HALF_M, -HALF_M), STEP_M, heights_of(east, north), 0, "test")


def over(mission, ground: Terrain | None):
    """`mission` over `ground` (as if its terrain file had been read)."""
    m = mission.model_copy()
    m._ground = ground
    return m
