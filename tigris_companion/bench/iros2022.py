"""The `iros2022` benchmark protocol: random search scenarios like the TIGRIS paper's Monte Carlo study.

A scenario is an ordinary mission file, drawn from one integer seed. What the paper states:
a 5000 m x 5000 m area, 50 m cells, a 6000 m path budget, the camera pitched 65 degrees from
nadir, and 1 to 12 Gaussian centroids of target belief with a random peak and standard
deviation each. Everything else is a documented choice (docs/benchmark.md, with the reason for
each); the constants below are those choices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import yaml

from tigris_companion.config import Mission, parse_mission

NAME = "iros2022"

# Stated by the paper.
AREA_SIDE_M = 5000.0
CELL_SIZE_M = 50.0
BUDGET_M = 6000.0
PITCH_FROM_NADIR_DEG = 65.0
CENTROIDS = (1, 12)  # inclusive

# Left open by the paper: our choices (reasons in docs/benchmark.md).
ORIGIN = {"lat_deg": 40.7600, "lon_deg": -113.8900, "alt_amsl_m": 1290.0}  # Bonneville Salt Flats, Utah: flat ground
PEAK = (0.1, 0.9)  # uniform
SIGMA_M = (100.0, 500.0)  # uniform
BACKGROUND = 0.001
ALTITUDE_BAND_M = (100.0, 150.0)
START = {"east_m": 0.0, "north_m": 0.0, "alt_agl_m": 125.0, "heading_deg": 0.0}  # the centre, heading north
FOV_DEG = 36.9  # horizontal = vertical
SENSOR = {"model": "logistic", "a": 1.1, "b_per_m": 0.01, "c_m": 610.0, "cutoff_m": 600.0}
REWARD = {"positive_weight": 1.0, "negative_weight": 1.0}
VEHICLE = {"airspeed_m_s": 20.0, "min_turn_radius_m": 100.0, "max_climb_angle_deg": 8.0}
PLANNER = {"extend_distance_m": 500.0, "near_radius_m": 1500.0, "prune_radius_m": 400.0}
AREA_MARGIN_M = 150.0

# Sparsity groups of the paper's Table I, by centroid count.
GROUPS = ((1, 3), (4, 6), (7, 9), (10, 12))


@dataclass(frozen=True)
class Scenario:
    seed: int
    n_centroids: int
    text: str  # the mission file (YAML)

    def mission(self) -> Mission:
        return parse_mission(self.text, source=f"{NAME} scenario {self.seed}")


def draw_gaussians(seed: int, sigma_m: tuple[float, float] = SIGMA_M) -> tuple[list[dict], int]:
    """The Gaussian centroids of scenario `seed` (independent of every other seed).

    `sigma_m` (the range of standard deviations) exists for sensitivity studies; the positions,
    peaks and counts drawn do not depend on it.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, 2022]))
    n = int(rng.integers(CENTROIDS[0], CENTROIDS[1] + 1))
    half = AREA_SIDE_M / 2
    gaussians = []
    for _ in range(n):
        east, north = rng.uniform(-half, half, size=2)
        gaussians.append({
            "center_en_m": [round(float(east), 3), round(float(north), 3)],
            "sigma_m": round(float(rng.uniform(*sigma_m)), 3),
            "peak": round(float(rng.uniform(*PEAK)), 6),
        })
    return gaussians, n


def scenario(seed: int, planning_time_s: float = 5.0, sigma_m: tuple[float, float] = SIGMA_M,
             background: float = BACKGROUND) -> Scenario:
    """Scenario `seed` of the protocol as a mission file; the planner seed is the same `seed`.

    `sigma_m` and `background` replace the protocol's prior choices, for sensitivity studies only.
    """
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    gaussians, n = draw_gaussians(seed, sigma_m)
    return mission_text(NAME, seed, n, gaussians, start=dict(START), budget_m=BUDGET_M, planning_time_s=planning_time_s,
                        background=background)


def mission_text(protocol: str, seed: int, n: int, gaussians: list[dict], *, start: dict, budget_m: float,
                 planning_time_s: float, background: float = BACKGROUND, airspeed_m_s: float = VEHICLE["airspeed_m_s"]
                 ) -> Scenario:
    """The mission file of a scenario on this protocol's square area, camera, sensor and vehicle."""
    half = AREA_SIDE_M / 2
    doc = {
        "name": f"{protocol}-seed-{seed}",
        "origin": dict(ORIGIN),
        "area": {"polygon_en_m": [[-half, -half], [half, -half], [half, half], [-half, half]], "margin_m": AREA_MARGIN_M},
        "grid": {"cell_size_m": CELL_SIZE_M},
        "prior": {"background_probability": background, "gaussians": gaussians},
        "vehicle": {
            **VEHICLE,
            "airspeed_m_s": airspeed_m_s,
            "altitude_agl_m": {"min_m": ALTITUDE_BAND_M[0], "max_m": ALTITUDE_BAND_M[1]},
            "budget_m": budget_m,
            "start": start,
        },
        "camera": {"hfov_deg": FOV_DEG, "vfov_deg": FOV_DEG, "pitch_from_nadir_deg": PITCH_FROM_NADIR_DEG},
        "sensor": dict(SENSOR),
        "reward": dict(REWARD),
        "planner": {**PLANNER, "planning_time_s": float(planning_time_s), "seed": int(seed)},
    }
    header = (f"# {protocol} benchmark scenario, seed {seed}: {n} Gaussian centroid(s).\n"
              "# Written by `tigris-companion scenario`; every parameter is explained in docs/benchmark.md.\n")
    text = header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=120)
    return Scenario(seed, n, text)


def group_in(groups: tuple[tuple[int, int], ...], n_centroids: int) -> str:
    """The column of `groups` (inclusive ranges) holding a centroid count, e.g. '1-3'."""
    for lo, hi in groups:
        if lo <= n_centroids <= hi:
            return f"{lo}-{hi}"
    raise ValueError(f"{n_centroids} centroids is outside {groups[0][0]}-{groups[-1][1]}")


def group_of(n_centroids: int) -> str:
    """The Table I column of a centroid count, e.g. '1-3'."""
    return group_in(GROUPS, n_centroids)
