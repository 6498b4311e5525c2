"""The simulated camera and world: detection statistics against the sensor model (TPR by range;
false detections per frame or per cell), image coordinates that the belief module's ray casting
maps back to the targets, the attitude error and image noise, and target draws."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from tigris_companion.belief.camera import body_to_enu
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.sitl.world import CameraPose, CameraSim, Targets, draw_targets

LEVEL_NORTH = CameraPose(east_m=0.0, north_m=-1000.0, up_m=120.0, roll_rad=0.0, pitch_rad=0.0, heading_rad=0.0)


@pytest.fixture(scope="module")
def grid(default_mission):
    return BeliefGrid.from_mission(default_mission)


def _no_targets():
    return Targets(np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64))


def _with_false_positives(mission, form: str, rate: float = 0.05):
    sensor = mission.sensor.model_copy(update={"false_positive": form, "false_alarms_per_frame": rate})
    return mission.model_copy(update={"sensor": sensor})


def _exact(mission, grid, targets):
    """A camera without attitude error or image noise: statistics against the model alone."""
    return CameraSim(mission, grid, targets, attitude_error_deg=0.0, uv_noise=0.0)


def _cast_back(sim: CameraSim, pose: CameraPose, u: float, v: float) -> np.ndarray:
    """Where the belief module's camera model puts the ray through (u, v) on the ground."""
    r = body_to_enu(math.pi / 2 - pose.heading_rad, pose.pitch_rad, pose.roll_rad)
    return sim.camera.ground_points((pose.east_m, pose.north_m, pose.up_m), r, u, v, 1e6)


@pytest.mark.parametrize("roll_deg,pitch_deg,heading_deg", [(0, 0, 0), (25, 0, 0), (-30, 5, 120), (10, -8, 300)])
def test_detections_cast_back_onto_their_targets(default_mission, grid, roll_deg, pitch_deg, heading_deg):
    """(u, v) follow tigris_companion.belief.camera exactly: the service's ray hits the target."""
    pose = CameraPose(0.0, -1000.0, 120.0, math.radians(roll_deg), math.radians(pitch_deg), math.radians(heading_deg))
    rng = np.random.default_rng(3)
    east = rng.uniform(-700, 700, 4000)
    north = rng.uniform(-1700, -300, 4000)
    sim = CameraSim(default_mission, grid, Targets(east, north, grid.geometry.cell_index(east, north)))
    u, v, _, ok = sim.project(pose, east, north)
    assert ok.sum() > 20
    for k in np.flatnonzero(ok)[:50]:
        assert np.allclose(_cast_back(sim, pose, u[k], v[k]), [east[k], north[k]], atol=1e-6)
    assert np.all(np.abs(u[ok]) <= 1) and np.all(np.abs(v[ok]) <= 1)


def test_roll_and_pitch_move_the_footprint(default_mission, grid):
    sim = CameraSim(default_mission, grid, _no_targets())
    level = _cast_back(sim, LEVEL_NORTH, 0.0, 0.0)
    rolled = _cast_back(sim, CameraPose(0.0, -1000.0, 120.0, math.radians(20), 0.0, 0.0), 0.0, 0.0)
    pitched = _cast_back(sim, CameraPose(0.0, -1000.0, 120.0, 0.0, math.radians(5), 0.0), 0.0, 0.0)
    assert rolled[0] < level[0] - 30.0, "right wing down turns the belly, and the camera, to the left (west)"
    assert pitched[1] > level[1] + 50.0, "nose up looks farther ahead"
    # and a target at the level axis point leaves the image centre when the aircraft rolls
    u, v, _, _ = sim.project(CameraPose(0.0, -1000.0, 120.0, math.radians(20), 0.0, 0.0),
                             np.array([level[0]]), np.array([level[1]]))
    assert u[0] > 0.3, "it now appears right of centre"


def test_detection_rate_matches_tpr_by_range(default_mission, grid):
    """Fixed seed; per range bin the hit count is binomial(n, TPR(range)): chi-squared over the
    bins, and each bin within 4 standard deviations."""
    sim0 = CameraSim(default_mission, grid, _no_targets())
    h = LEVEL_NORTH.up_m
    ranges = np.array([190.0, 250.0, 350.0, 450.0, 550.0, 590.0])
    east, north, bins = [], [], []
    for b, r in enumerate(ranges):
        ground = math.sqrt(r**2 - h**2)
        for lateral in np.linspace(-0.3, 0.3, 15):  # across the image, within the field of view
            east.append(lateral * ground * math.tan(sim0.camera.hfov_rad / 2))
            north.append(LEVEL_NORTH.north_m + ground)
            bins.append(b)
    east, north, bins = np.array(east), np.array(north), np.array(bins)
    sim = _exact(default_mission, grid, Targets(east, north, grid.geometry.cell_index(east, north)))
    _, _, rng_m, ok = sim.project(LEVEL_NORTH, east, north)
    assert ok.all(), "every test target is in view"
    rng = np.random.default_rng(20261213)
    frames = 300
    hits = np.zeros(east.size)
    for _ in range(frames):
        for d in sim.capture(LEVEL_NORTH, rng):
            if d.target >= 0:
                hits[d.target] += 1
    tpr = sim.sensor.tpr(rng_m)
    observed = np.array([hits[bins == b].sum() for b in range(ranges.size)])
    n = np.array([frames * (bins == b).sum() for b in range(ranges.size)])
    expected = np.array([frames * tpr[bins == b].sum() for b in range(ranges.size)])
    sd = np.sqrt(np.array([frames * (tpr[bins == b] * (1 - tpr[bins == b])).sum() for b in range(ranges.size)]))
    assert np.all(np.abs(observed - expected) < 4 * sd), (observed, expected)
    chi2 = float(np.sum((observed - expected) ** 2 / expected + (observed - expected) ** 2 / (n - expected)))
    assert stats.chi2.sf(chi2, df=ranges.size) > 0.001, chi2
    assert observed[0] / n[0] > observed[-1] / n[-1], "near targets are seen more often"


def test_every_target_in_the_footprint_is_in_view_detected_or_not(default_mission, grid):
    """The funnel's truth: a frame lists each target inside the footprint within the cutoff, whether the
    detector saw it or not, with its slant range; the same random draws as `capture` (a flight is unchanged)."""
    sim0 = _exact(default_mission, grid, _no_targets())
    ground = math.sqrt(400.0**2 - LEVEL_NORTH.up_m**2)
    east = np.array([LEVEL_NORTH.east_m, LEVEL_NORTH.east_m, LEVEL_NORTH.east_m + 5000.0])
    north = np.array([LEVEL_NORTH.north_m + ground, LEVEL_NORTH.north_m - 300.0, LEVEL_NORTH.north_m])
    sim = _exact(default_mission, grid, Targets(east, north, grid.geometry.cell_index(east, north)))
    assert sim0.sensor.tpr(400.0) < 1.0
    missed = 0
    for seed in range(40):
        dets, in_view = sim.capture_and_view(LEVEL_NORTH, np.random.default_rng(seed))
        assert [k for k, _ in in_view] == [0]  # ahead: in view; behind and far: not
        assert in_view[0][1] == pytest.approx(400.0, rel=1e-6)
        missed += not any(d.target == 0 for d in dets)
        same = sim.capture(LEVEL_NORTH, np.random.default_rng(seed))
        assert [(d.u, d.v, d.target) for d in same] == [(d.u, d.v, d.target) for d in dets]
    assert 0 < missed < 40  # in view whether the detector saw it or not


def test_paper_false_detections_follow_one_minus_tpr_per_cell(default_mission, grid):
    """`false_positive: paper`: each empty cell in view yields one with probability 1 - TPR."""
    sim = _exact(_with_false_positives(default_mission, "paper"), grid, _no_targets())
    cutoff2 = sim.sensor.cutoff_m**2 - LEVEL_NORTH.up_m**2
    e, n = grid.centres_east_m[grid.inside], grid.centres_north_m[grid.inside]
    near = (e - LEVEL_NORTH.east_m) ** 2 + (n - LEVEL_NORTH.north_m) ** 2 <= cutoff2
    _, _, r, ok = sim.project(LEVEL_NORTH, e[near], n[near])
    fpr = 1.0 - sim.sensor.tpr(r[ok])
    expected, var = fpr.sum(), (fpr * (1 - fpr)).sum()
    rng = np.random.default_rng(7)
    counts = np.array([len(sim.capture(LEVEL_NORTH, rng)) for _ in range(400)])
    assert expected > 1.0
    assert abs(counts.mean() - expected) < 4 * math.sqrt(var / counts.size)
    dets = sim.capture(LEVEL_NORTH, rng)
    assert all(d.target == -1 and 0.5 <= d.score < 1.0 and abs(d.u) <= 1 and abs(d.v) <= 1 for d in dets)


def test_per_frame_false_detections_are_poisson_over_the_footprint(default_mission, grid):
    """`false_positive: per_frame`: the count per frame is Poisson(rate) (mean and variance), every
    one lies in the image within the cutoff, and they spread evenly left and right of a level,
    north-facing camera's axis (a symmetric footprint)."""
    rate = 3.0
    sim = _exact(_with_false_positives(default_mission, "per_frame", rate), grid, _no_targets())
    rng = np.random.default_rng(17)
    frames = [sim.capture(LEVEL_NORTH, rng) for _ in range(600)]
    counts = np.array([len(f) for f in frames])
    assert abs(counts.mean() - rate) < 4 * math.sqrt(rate / counts.size)
    assert 0.7 < counts.var() / counts.mean() < 1.3, "Poisson: variance equals mean"
    dets = [d for f in frames for d in f]
    assert all(d.target == -1 and abs(d.u) <= 1 and abs(d.v) <= 1 and d.range_m <= sim.sensor.cutoff_m for d in dets)
    ground = np.array([_cast_back(sim, LEVEL_NORTH, d.u, d.v) for d in dets])
    left = float(np.mean(ground[:, 0] < LEVEL_NORTH.east_m))
    assert abs(left - 0.5) < 4 * math.sqrt(0.25 / len(dets))
    default = CameraSim(default_mission, grid, _no_targets())
    assert default.sensor.false_alarms_per_frame == pytest.approx(0.05), "the default mission's detector"


def test_attitude_error_and_image_noise_displace_geolocation(default_mission, grid):
    """The camera's true attitude differs from the telemetry's by 1 degree RMS per axis (default):
    a target cast back from the telemetry pose lands metres away, about range x 1 degree; the
    same seed gives the same frames."""
    rng = np.random.default_rng(5)
    angles = np.array([[p.roll_rad, p.pitch_rad, p.heading_rad]
                       for p in (LEVEL_NORTH.perturbed(rng, math.radians(1.0)) for _ in range(4000))])
    assert np.degrees(angles.std(axis=0)) == pytest.approx([1.0, 1.0, 1.0], rel=0.06)
    north = LEVEL_NORTH.north_m + np.linspace(200.0, 450.0, 30)
    east = np.zeros_like(north)
    targets = Targets(east, north, grid.geometry.cell_index(east, north))
    sim = CameraSim(_with_false_positives(default_mission, "per_frame", 0.0), grid, targets)
    errors, ranges = [], []
    for _ in range(40):
        for d in sim.capture(LEVEL_NORTH, rng):
            errors.append(np.hypot(*(_cast_back(sim, LEVEL_NORTH, d.u, d.v) - [east[d.target], north[d.target]])))
            ranges.append(d.range_m)
    errors, ranges = np.array(errors), np.array(ranges)
    assert len(errors) > 200
    assert 0.3 < np.median(errors / (ranges * math.radians(1.0))) < 10.0, "metres off, not exact, not wild"
    exact = _exact(default_mission, grid, targets)
    d = next(d for d in exact.capture(LEVEL_NORTH, np.random.default_rng(1)) if d.target >= 0)
    assert np.allclose(_cast_back(exact, LEVEL_NORTH, d.u, d.v), [east[d.target], north[d.target]], atol=1e-6)
    first = [(d.u, d.v, d.target) for d in sim.capture(LEVEL_NORTH, np.random.default_rng(9))]
    again = [(d.u, d.v, d.target) for d in sim.capture(LEVEL_NORTH, np.random.default_rng(9))]
    assert first == again and first


def test_targets_bernoulli_per_cell_and_fixed_count(grid):
    """Bernoulli rule: the count is the sum of independent draws (mean sum(p), var sum(p(1-p)));
    count rule: exactly N, in cells with probability proportional to the prior."""
    p = grid.prob[grid.inside]
    counts = [len(draw_targets(grid, np.random.default_rng(seed))) for seed in range(40)]
    assert abs(np.mean(counts) - p.sum()) < 4 * math.sqrt((p * (1 - p)).sum() / len(counts))
    a = draw_targets(grid, np.random.default_rng(11))
    b = draw_targets(grid, np.random.default_rng(11))
    assert np.array_equal(a.east_m, b.east_m), "same seed, same world"
    assert np.all(grid.geometry.cell_index(a.east_m, a.north_m) == a.cell), "each target lies in its cell"
    fixed = draw_targets(grid, np.random.default_rng(5), count=2000)
    assert len(fixed) == 2000
    high = grid.prob >= np.quantile(p, 0.9)
    share = np.mean(high[fixed.cell])
    expected_share = grid.prob[grid.inside & high].sum() / p.sum()
    assert abs(share - expected_share) < 0.05
