"""Footprints on terrain: the compiled kernels over a DEM against a ray per cell (tests/planning/brute_force.py).

Three sloped DEMs (tests/terrain/dems.py) under the default mission's area (4 km square, 50 m cells, a camera
65 degrees from nadir whose footprint reaches the 600 m cutoff): a plane tilted 20 % to the north-east,
a 300 m ridge across the area, and rolling hills with a valley.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.planning.brute_force import brute_force_reward, relief_frame, resample
from tests.terrain.dems import SLOPED, over, sampled
from tigris_companion.belief.camera import body_to_enu
from tigris_companion.bench import iros2022
from tigris_companion.belief.relief import cast_rays, ground_under_m
from tigris_companion.belief.sensing import Sensing
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.planning.evaluate import evaluate_path
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import run_planner
from tigris_companion.planning.problem import Problem

@pytest.fixture(scope="module", params=sorted(SLOPED))
def sloped(request, default_mission):
    mission = over(default_mission, sampled(SLOPED[request.param]))
    grid = BeliefGrid.from_mission(mission)
    return mission, grid, Sensing.of(mission, grid).coverage


def _poses(rng, n, up_lo=100.0, up_hi=150.0):
    return np.column_stack([rng.uniform(-1800, 1800, n), rng.uniform(-1800, 1800, n), rng.uniform(up_lo, up_hi, n),
                            rng.uniform(-math.pi, math.pi, n)])


def _compare(pairs) -> tuple[float, float, float]:
    """Over (kernel Seen, reference {cell: range}) pairs: the cells in one and not the other over the cells in
    either, and the 95th percentile and the largest relative difference of the common cells' ranges."""
    differ = union = 0
    rel = []
    for got, want in pairs:
        mine = dict(zip(got.cells.tolist(), got.range_m.tolist()))
        differ += len(set(mine) ^ set(want))
        union += len(set(mine) | set(want))
        rel += [abs(mine[c] / want[c] - 1.0) for c in set(mine) & set(want)]
    assert union and rel, "nothing seen: the case proves nothing"
    return differ / union, float(np.percentile(rel, 95)), float(np.max(rel))


def test_frames_equal_a_ray_per_cell(sloped):
    """Level, pitched and rolled frames: the same cells at the same slant ranges as the projection of
    every cell's centre on the DEM into the image."""
    _, _, coverage = sloped
    rng = np.random.default_rng(0)
    pairs = []
    for pose in _poses(rng, 40):
        pitch, roll = (0.0, 0.0) if rng.random() < 0.5 else tuple(rng.uniform(-0.35, 0.35, 2))
        pairs.append((coverage.frame(pose, pitch_rad=pitch, roll_rad=roll), relief_frame(coverage, pose, pitch, roll)))
    differ, _, worst = _compare(pairs)
    assert differ == 0 and worst < 1e-9, (differ, worst)


def test_a_level_ground_dem_sees_what_flat_ground_does(default_mission):
    """A DEM of one height: every kernel gives the flat ground's cells and ranges."""
    flat_grid = BeliefGrid.from_mission(default_mission)
    flat = Sensing.of(default_mission, flat_grid).coverage
    level = Sensing.of(over(default_mission, sampled(lambda e, n: np.full(e.shape, 812.0))), flat_grid).coverage
    assert level.kernel_args.relief and not flat.kernel_args.relief
    rng = np.random.default_rng(1)
    for pose in _poses(rng, 20):
        # (pitched up, the flat kernel's corner polygon cuts a far corner's ray at 4x the cutoff's reach
        # where the pyramid test is exact: they agree while every corner meets the ground within it)
        for pitch, roll in ((0.0, 0.0), (-0.05, 0.1)):
            a, b = flat.frame(pose, pitch, roll), level.frame(pose, pitch, roll)
            np.testing.assert_array_equal(a.cells, b.cells)
            np.testing.assert_allclose(a.range_m, b.range_m, rtol=1e-9)
        edge = np.array([pose, pose + [600.0 * math.cos(pose[3]), 600.0 * math.sin(pose[3]), 0.0, 0.0]])
        a, b = flat.edge(edge), level.edge(edge)
        np.testing.assert_array_equal(a.cells, b.cells)
        np.testing.assert_allclose(a.range_m, b.range_m, rtol=1e-9)


def _edge_reference(coverage, poses, step_m=1.0) -> dict[int, float]:
    """r_min over frames every `step_m` along the edge, the end pose's own frame excluded (as `Coverage.edge`)."""
    best: dict[int, float] = {}
    for pose in resample(poses, step_m):
        for c, r in relief_frame(coverage, pose).items():
            best[c] = min(r, best.get(c, math.inf))
    end = relief_frame(coverage, poses[-1])
    return {c: r for c, r in best.items() if c not in end}


def test_edges_equal_frames_every_metre(sloped):
    """Straights and arcs over each DEM, flown at a height above the ground under them: the sweep (pieces at
    their mean height, cut where the camera climbs RELIEF_STEP_M) within 1 % of frames every metre: the cells
    seen, and 95 % of their ranges (the largest within 2 %: the arcs' chords, as on flat ground)."""
    _, _, coverage = sloped
    pairs = []
    radius = 120.0
    ang = np.linspace(0.0, math.pi / 2, 20)
    for east0, north0, yaw in ((-1500.0, -1200.0, 0.3), (-300.0, 900.0, -1.2), (800.0, -600.0, 2.4)):
        c, s = math.cos(yaw), math.sin(yaw)
        straight = np.array([[east0 + d * c, north0 + d * s, 120.0, yaw] for d in np.arange(0.0, 801.0, 8.0)])
        e1, n1 = straight[-1, :2]
        centre = (e1 - radius * s, n1 + radius * c)  # a left turn
        arc = np.column_stack([centre[0] + radius * np.sin(yaw + ang), centre[1] - radius * np.cos(yaw + ang),
                               np.full(ang.size, 120.0), yaw + ang])
        for poses in (straight, np.vstack([straight[-1:], arc[1:]])):
            pairs.append((coverage.edge(poses), _edge_reference(coverage, poses)))
    differ, p95, worst = _compare(pairs)
    assert differ <= 0.01 and p95 <= 0.01 and worst <= 0.02, (differ, p95, worst)


def test_rays_meet_the_dem_where_a_fine_march_does(sloped):
    """Detections' rays: the cast point within 0.05 m of a march in 1 cm steps, and on the ground."""
    _, _, coverage = sloped
    cov, ground = coverage.kernel_args, coverage.ground
    rng = np.random.default_rng(2)
    datum = float(np.nanmin(ground.heights_amsl_m))
    for pose in _poses(rng, 10):
        height = pose[2] + ground_under_m(pose[0], pose[1], cov)
        u, v = rng.uniform(-1, 1, (2, 8))
        rays = coverage.camera.rays_body(u, v) @ body_to_enu(pose[3]).T
        rays /= np.linalg.norm(rays, axis=1)[:, None]
        points, dist = cast_rays(pose[0], pose[1], height, np.ascontiguousarray(rays), 600.0, cov)
        for k in range(8):
            t = np.arange(0.0, 600.0, 0.01)
            below = height + t * rays[k, 2] <= ground.height_amsl_m(pose[0] + t * rays[k, 0], pose[1] + t * rays[k, 1]) - datum
            if not below.any():
                assert math.isinf(dist[k])
                continue
            assert dist[k] == pytest.approx(t[np.argmax(below)], abs=0.05)
            assert points[k, 2] + datum == pytest.approx(float(ground.height_amsl_m(points[k, 0], points[k, 1])), abs=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("dem", sorted(SLOPED))
def test_plan_rewards_over_relief_agree_with_frames_every_metre(dem):
    """The planner's reward over each DEM (its compiled edges and frames) within 1 % of the brute force, on
    the paper's protocol (iros2022 scenario 4: the reward the brute force re-implements; half its budget)."""
    problem = Problem.from_mission(over(iros2022.scenario(4).mission(), sampled(SLOPED[dem])), budget_m=3000.0)
    plan = run_planner(problem, "tigris", seed=3, limit=PlanningLimit(iterations=40))
    assert plan.length_m > 0.8 * problem.budget_m
    reference = brute_force_reward(problem, plan.poses_enu, problem.mission.eval_piece_m)
    assert plan.reward == pytest.approx(reference, rel=0.01)
    assert plan.reward == evaluate_path(problem, plan.poses_enu)


def test_footprint_corners_are_cast_onto_the_dem(sloped, default_mission):
    """The drawn footprint's corners: where each corner ray meets the DEM (its height there is the ground's,
    within 0.05 m), or at the cutoff; over flat ground the flat corners."""
    _, grid, coverage = sloped
    ground = coverage.ground
    rays = coverage.kernel_args.corner_rays
    for pose in _poses(np.random.default_rng(4), 10):
        height = pose[2] + ground.height_or_top_amsl_m(pose[0], pose[1])
        enu = rays @ body_to_enu(pose[3]).T
        for (e, n), ray in zip(coverage.footprint_en_m(pose), enu):
            along = math.hypot(e - pose[0], n - pose[1])
            assert (e - pose[0]) * ray[0] + (n - pose[1]) * ray[1] == pytest.approx(along * math.hypot(*ray[:2]))
            ray_height = height + ray[2] * along / math.hypot(*ray[:2])
            slant = along * np.linalg.norm(ray) / math.hypot(*ray[:2])
            assert ray_height == pytest.approx(ground.height_or_top_amsl_m(e, n), abs=0.05) or along == pytest.approx(600.0)
            assert slant <= 600.0 + 1e-6 or along == pytest.approx(600.0)
    flat = Sensing.of(default_mission, grid).coverage
    pose = np.array([-500.0, 300.0, 120.0, 0.7])
    np.testing.assert_allclose(flat.footprint_en_m(pose), flat.camera.footprint_en_m(*pose, cutoff_m=600.0))
