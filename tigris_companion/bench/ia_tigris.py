"""The `ia-tigris` benchmark protocol: the IA-TIGRIS authors' own random Monte Carlo setting.

Taken from `src/ipp_metrics/config/mc_test_random.yaml` in github.com/ia-tigris/ia-tigris
(commit 2c073fe): 4 to 20 targets, sigma 2 to 15 (grid cells), peak confidence 0.05 to 0.5,
`map_bounds: 5000`, `drone_speed: 50.0`, `planning_time: 10.0`, budget 15000 m, a random plan
request (start) per trial. The grid has 100 cells a side (`map_resolution_num: 100` in the
authors' `ipp_planners/config/fixed-wing/search_map.yaml`), so 50 m cells and sigma 100-750 m.
The camera, sensor, altitude band, turn radius and TIGRIS parameters are the `iros2022`
protocol's (the paper's and the authors' fixed-wing defaults), so the two protocols differ only
in what the authors' second setting changes. Choices the config leaves open (docs/benchmark.md):
the start is uniform over the area less 500 m at each side, at a uniform heading, at the band's
middle height.
"""

from __future__ import annotations

import numpy as np

from tigris_companion.bench import iros2022
from tigris_companion.bench.iros2022 import Scenario

NAME = "ia-tigris"

AREA_SIDE_M = 5000.0
CELL_SIZE_M = 50.0
CENTROIDS = (4, 20)  # inclusive
SIGMA_CELLS = (2.0, 15.0)
PEAK = (0.05, 0.5)
BUDGET_M = 15000.0
AIRSPEED_M_S = 50.0
PLANNING_TIME_S = 10.0
START_INSET_M = 500.0  # our choice: the random start keeps this far from the area's edges

GROUPS = ((4, 7), (8, 11), (12, 15), (16, 20))


def scenario(seed: int, planning_time_s: float = PLANNING_TIME_S) -> Scenario:
    """Scenario `seed` as a mission file; the planner seed is the same `seed`."""
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    rng = np.random.default_rng(np.random.SeedSequence([seed, 2023]))
    n = int(rng.integers(CENTROIDS[0], CENTROIDS[1] + 1))
    half = AREA_SIDE_M / 2
    gaussians = [{"center_en_m": [round(float(e), 3), round(float(nn), 3)],
                  "sigma_m": round(float(rng.uniform(*SIGMA_CELLS)) * CELL_SIZE_M, 3),
                  "peak": round(float(rng.uniform(*PEAK)), 6)}
                 for e, nn in (rng.uniform(-half, half, size=2) for _ in range(n))]
    east, north = rng.uniform(-half + START_INSET_M, half - START_INSET_M, size=2)
    start = {"east_m": round(float(east), 3), "north_m": round(float(north), 3),
             "alt_agl_m": sum(iros2022.ALTITUDE_BAND_M) / 2, "heading_deg": round(float(rng.uniform(0.0, 360.0)), 3)}
    return iros2022.mission_text(NAME, seed, n, gaussians, start=start, budget_m=BUDGET_M, planning_time_s=planning_time_s,
                                 airspeed_m_s=AIRSPEED_M_S)


def group_of(n_centroids: int) -> str:
    """The table column of a centroid count, e.g. '4-7'."""
    return iros2022.group_in(GROUPS, n_centroids)
