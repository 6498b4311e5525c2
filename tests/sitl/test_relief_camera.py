"""Hikers stand on the DEM: the SITL's camera over relief agrees with the belief's footprint and ray casting.

The simulated camera (sitl/world.py) projects each target's point on the ground into the image; the
belief's footprint (belief/coverage.py) and its detection placement (belief/frame_update.py) cast
onto the same DEM (tests/terrain/dems.py). Without attitude error or image noise they must agree exactly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.terrain.dems import SLOPED, over, sampled
from tigris_companion.belief.frame_update import Detection, Pose, place_detections
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.belief.sensing import Sensing
from tigris_companion.sitl.world import CameraPose, CameraSim, Targets


@pytest.fixture(scope="module", params=sorted(SLOPED))
def world(request, default_mission):
    mission = over(default_mission, sampled(SLOPED[request.param]))
    grid = BeliefGrid.from_mission(mission)
    east, north = grid.centres_east_m[grid.inside], grid.centres_north_m[grid.inside]
    targets = Targets(east, north, np.flatnonzero(grid.inside))  # a hiker on every cell centre
    sim = CameraSim(mission, grid, targets, attitude_error_deg=0.0, uv_noise=0.0)
    return mission, grid, sim, Sensing.of(mission, grid).coverage


def _poses(n: int, seed: int) -> list[CameraPose]:
    rng = np.random.default_rng(seed)
    return [CameraPose(float(rng.uniform(-1500, 1500)), float(rng.uniform(-1500, 1500)), float(rng.uniform(90, 160)),
                       float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.2, 0.2)), float(rng.uniform(0, 2 * math.pi)))
            for _ in range(n)]


def _belief_pose(p: CameraPose) -> Pose:
    return Pose(0.0, p.east_m, p.north_m, p.up_m, math.pi / 2 - p.heading_rad, p.pitch_rad, p.roll_rad)


def test_the_sitl_sees_the_cells_the_belief_updates(world):
    """Every hiker in the SITL's view stands on a cell the belief's footprint updates, at the same range."""
    _, _, sim, coverage = world
    for pose in _poses(30, 0):
        u, v, r, ok = sim.project(pose, sim.targets.east_m, sim.targets.north_m, sim._target_ground_m)
        seen = coverage.frame(_belief_pose(pose).frame_pose, pitch_rad=pose.pitch_rad, roll_rad=pose.roll_rad)
        assert set(sim.targets.cell[ok].tolist()) == set(seen.cells.tolist())
        np.testing.assert_allclose(np.sort(r[ok]), np.sort(seen.range_m), rtol=1e-9)


def test_a_hikers_detection_is_placed_where_the_hiker_stands(world):
    """A detection's (u, v) cast back onto the DEM lands on the hiker (within 0.5 m) and in its cell."""
    _, grid, sim, coverage = world
    checked = 0
    for pose in _poses(10, 1):
        u, v, r, ok = sim.project(pose, sim.targets.east_m, sim.targets.north_m, sim._target_ground_m)
        idx = np.flatnonzero(ok)[:20]
        detections = [Detection(float(u[k]), float(v[k]), 0.9, "person") for k in idx]
        placed, unplaced = place_detections(coverage, grid, sim.sensor.cutoff_m, _belief_pose(pose), detections)
        assert not unplaced
        for k, p in zip(idx, placed):
            # a ray can meet a nearer hillside first: then the target was hidden (occlusion is not modelled)
            if p.range_m < r[k] - 1.0:
                continue
            assert math.hypot(p.east_m - sim.targets.east_m[k], p.north_m - sim.targets.north_m[k]) < 0.5
            assert p.cell == sim.targets.cell[k] and p.range_m == pytest.approx(r[k], abs=0.5)
            checked += 1
    assert checked > 50


def test_over_relief_a_hiker_uphill_is_nearer_than_flat_ground_says(world, default_mission):
    """The range the SITL reports is the 3-D distance to the hiker on the DEM, not to the flat plane."""
    mission, grid, sim, _ = world
    flat = CameraSim(default_mission, grid, sim.targets, attitude_error_deg=0.0, uv_noise=0.0)
    pose = CameraPose(0.0, 0.0, 120.0, 0.0, 0.0, 0.0)
    ground = sim.ground_m(sim.targets.east_m, sim.targets.north_m)
    camera = 120.0 + float(sim.ground_m(0.0, 0.0))
    _, _, r, _ = sim.project(pose, sim.targets.east_m, sim.targets.north_m, sim._target_ground_m)
    _, _, r_flat, _ = flat.project(pose, sim.targets.east_m, sim.targets.north_m)
    horizontal2 = sim.targets.east_m**2 + sim.targets.north_m**2
    np.testing.assert_allclose(r, np.sqrt(horizontal2 + (camera - ground) ** 2), rtol=1e-12)
    np.testing.assert_allclose(r_flat, np.sqrt(horizontal2 + 120.0**2), rtol=1e-12)
    assert np.any(np.abs(r - r_flat) > 50.0)
