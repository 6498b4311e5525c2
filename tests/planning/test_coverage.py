"""Edge coverage: r_min of the sliding footprint in each of its four cases, and against brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tigris_companion.belief.camera import CORNERS_UV, Camera, body_to_enu
from tigris_companion.belief.coverage import Coverage, Trapezoid, _level_corners, _piece_breaks, sweep_pieces
from tigris_companion.planning import dubins_closed_form
from tigris_companion.belief.grid import GridGeometry

CELL_M = 10.0


def _coverage(camera: Camera, cutoff_m: float = 600.0) -> Coverage:
    geom = GridGeometry((-1000.0, -1000.0), CELL_M, (200, 300))  # 2 km north x 3 km east
    return Coverage(camera, geom, np.ones(geom.size, dtype=bool), cutoff_m, arc_chord_m=10.0)


def _range_of(seen, cell) -> float:
    k = np.flatnonzero(seen.cells == cell)
    assert len(k) == 1, f"cell {cell} not seen"
    return float(seen.range_m[k[0]])


PAPER_CAMERA = Camera(math.radians(36.9), math.radians(36.9), math.radians(65.0))
UP_M = 100.0


def test_trapezoid_matches_pinhole_geometry():
    """Near edge at h tan(theta - V/2), far edge at h tan(theta + V/2) (theta from nadir)."""
    t = Trapezoid.of(PAPER_CAMERA, UP_M)
    assert t.near_m == pytest.approx(UP_M * math.tan(math.radians(65 - 36.9 / 2)))
    assert t.far_m == pytest.approx(UP_M * math.tan(math.radians(65 + 36.9 / 2)))
    assert t.near_half_width_m < t.far_half_width_m


@settings(max_examples=60, deadline=None)
@given(east=st.floats(-3000, 3000), north=st.floats(-3000, 3000), up=st.floats(1, 800), yaw=st.floats(-7, 7),
       max_ground_m=st.floats(1, 5000), camera=st.sampled_from([PAPER_CAMERA, Camera(0.7, 0.7, 0.17),
                                                                 Camera(0.7, 0.7, math.radians(75.0))]))
def test_level_corners_equal_camera_ground_points(east, north, up, yaw, max_ground_m, camera):
    """The compiled level-frame corners against their reference, Camera.ground_points (the last camera's
    far corners look above the horizon, so they are cut at the maximum ground range)."""
    u, v = np.array(CORNERS_UV).T
    rays = np.ascontiguousarray(camera.rays_body(u, v))
    got = _level_corners(rays, east, north, up, yaw, max_ground_m)
    expected = camera.ground_points((east, north, up), body_to_enu(yaw), u, v, max_ground_m)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)


def test_r_min_cases_one_two_four_on_a_straight():
    """A 1 km straight east at 100 m. Cell centres are on a 10 m grid offset by 5 m.

    1. near edge: a cell 5 m left of track, 505 m ahead of the start: first touched by the near
       edge n0 -> r = sqrt(n0^2 + 5^2 + h^2).
    2. side edge: a cell farther out than the near half-width L: first touched by the slanted
       side -> a* = n0 + (c - L) (far - n0) / (W - L).
    4. edge end: a cell 1395 m ahead: still ahead of the near boundary when the edge ends, so
       the edge leaves it to the end frame, which sees it at its Euclidean range.
    """
    cov = _coverage(PAPER_CAMERA)
    g = cov.grid
    t = Trapezoid.of(PAPER_CAMERA, UP_M)
    start, end = np.array([0.0, 0.0, UP_M, 0.0]), np.array([1000.0, 0.0, UP_M, 0.0])
    seen = cov.straight(start, end)
    near_cell = int(g.cell_index(505.0, 5.0))
    assert _range_of(seen, near_cell) == pytest.approx(math.sqrt(t.near_m**2 + 25 + UP_M**2))
    c = 105.0
    assert c > t.near_half_width_m
    side_cell = int(g.cell_index(505.0, c))
    a_star = t.near_m + (c - t.near_half_width_m) * (t.far_m - t.near_m) / (t.far_half_width_m - t.near_half_width_m)
    assert _range_of(seen, side_cell) == pytest.approx(math.sqrt(a_star**2 + c**2 + UP_M**2))
    end_cell = int(g.cell_index(1395.0, 5.0))
    assert _range_of(seen, end_cell) == pytest.approx(math.sqrt(395**2 + 25 + UP_M**2))
    edge = cov.edge(np.array([start, end]))
    assert end_cell not in edge.cells and near_cell in edge.cells
    frame = cov.frame(end)
    assert _range_of(frame, end_cell) == pytest.approx(math.sqrt(395**2 + 25 + UP_M**2))


def test_r_min_case_three_nadir_inside_footprint():
    """A camera 10 deg from nadir with a 40 deg vertical view sees under the aircraft: r = sqrt(c^2 + h^2)."""
    cam = Camera(math.radians(40.0), math.radians(40.0), math.radians(10.0))
    cov = _coverage(cam)
    seen = cov.straight(np.array([0.0, 0.0, UP_M, 0.0]), np.array([1000.0, 0.0, UP_M, 0.0]))
    cell = int(cov.grid.cell_index(505.0, 15.0))
    assert _range_of(seen, cell) == pytest.approx(math.sqrt(15**2 + UP_M**2))


def test_edge_r_min_agrees_with_brute_force_frames():
    """The analytic sweep equals the minimum over frames taken every metre along the same edge.

    The edge is a straight then a left arc (chords), so both kinds of piece are checked.
    """
    cov = _coverage(PAPER_CAMERA)
    straight = np.array([[x, 0.0, UP_M, 0.0] for x in np.arange(0.0, 301.0, 10.0)])
    radius = 100.0
    ang = np.linspace(0, math.pi / 2, 16)
    arc = np.column_stack([300 + radius * np.sin(ang), radius * (1 - np.cos(ang)), np.full(16, UP_M), ang])
    poses = np.vstack([straight, arc[1:]])
    edge = cov.edge(poses)
    # Brute force: frames every metre along the straight and every 0.5 deg along the arc.
    frames = [np.array([x, 0.0, UP_M, 0.0]) for x in np.arange(0.0, 300.0, 1.0)]
    fine = np.linspace(0, math.pi / 2, 181)[:-1]
    frames += [np.array([300 + radius * math.sin(a), radius * (1 - math.cos(a)), UP_M, a]) for a in fine]
    best: dict[int, float] = {}
    for f in frames:
        s = cov.frame(f)
        for c, r in zip(s.cells.tolist(), s.range_m.tolist()):
            best[c] = min(r, best.get(c, math.inf))
    common = [c for c in edge.cells.tolist() if c in best]
    assert len(common) > 0.9 * len(edge.cells)
    diffs = np.array([_range_of(edge, c) - best[c] for c in common])
    # Chords fly one heading each (0.1 rad of turn), so ranges differ by a few metres, and a
    # cell grazed by a footprint corner may be caught by the chord but not by the true arc.
    assert np.percentile(np.abs(diffs), 99) < 8.0
    assert np.mean(np.abs(diffs) > 20.0) < 0.01
    assert np.median(np.abs(diffs)) < 2.0


def _sweep_reference(cov: Coverage, starts: np.ndarray, ends: np.ndarray):
    """The closed-form r_min rule of the module docstring evaluated on every grid cell, in numpy."""
    g = cov.grid
    east, north = np.meshgrid(g.south_west_en_m[0] + (np.arange(g.shape[1]) + 0.5) * g.cell_size_m,
                              g.south_west_en_m[1] + (np.arange(g.shape[0]) + 0.5) * g.cell_size_m)
    east, north = east.ravel(), north.ravel()
    best = np.full(g.size, np.inf)
    for a, b in zip(starts, ends):
        length = math.hypot(b[0] - a[0], b[1] - a[1])
        up = 0.5 * (a[2] + b[2])
        yaw = a[3] if length < 1e-9 else math.atan2(b[1] - a[1], b[0] - a[0])
        t = Trapezoid.of(cov.camera, up)
        x = (east - a[0]) * math.cos(yaw) + (north - a[1]) * math.sin(yaw)
        c = np.abs(-(east - a[0]) * math.sin(yaw) + (north - a[1]) * math.cos(yaw))
        slope = (t.far_m - t.near_m) / (t.far_half_width_m - t.near_half_width_m)
        near = t.near_m + np.maximum(c - t.near_half_width_m, 0.0) * slope  # near(|c|): the near edge, then the sides
        far = np.where(c <= t.far_half_width_m, t.far_m, -np.inf)
        low = np.maximum(near, x - length)
        high = np.minimum(far, x)
        rng = np.sqrt(np.minimum(np.maximum(0.0, low), high) ** 2 + c**2 + up**2)
        ok = cov.inside & (low <= high) & (rng <= cov.cutoff_m)
        best = np.where(ok, np.minimum(best, rng), best)
    cells = np.flatnonzero(np.isfinite(best))
    return cells, best[cells]


@pytest.mark.parametrize("camera", [PAPER_CAMERA, Camera(math.radians(40.0), math.radians(40.0), math.radians(10.0))],
                         ids=["forward", "nadir"])
def test_sweep_kernel_equals_the_rule_on_every_cell(camera):
    """The kernel only visits the cells its box and row spans leave: none it skips would have counted."""
    cov = _coverage(camera)
    rng = np.random.default_rng(7)
    for _ in range(40):
        n = int(rng.integers(1, 6))
        pts = np.cumsum(rng.uniform(-150, 150, (n + 1, 2)), axis=0) + rng.uniform(-600, 1500, 2)
        ups = rng.uniform(60, 400, n + 1)
        poses = np.column_stack([pts, ups, rng.uniform(-4, 4, n + 1)])
        if rng.random() < 0.2:
            poses[1:, :2] = poses[0, :2]  # a piece without length keeps its start's heading
        cells, ranges = _sweep_reference(cov, poses[:-1], poses[1:])
        got_cells, got_ranges = sweep_pieces(poses[:-1].copy(), poses[1:].copy(), cov.kernel_args)
        np.testing.assert_array_equal(got_cells, cells)
        np.testing.assert_allclose(got_ranges, ranges, rtol=1e-9)


def test_a_camera_seeing_the_horizon_is_refused():
    """The compiled sweep assumes a finite footprint; mission validation refuses such cameras first."""
    with pytest.raises(ValueError, match="horizon"):
        _coverage(Camera(math.radians(40.0), math.radians(40.0), math.radians(75.0)))


def _edges_ending_in_turns(n_edges: int, seed: int) -> list[np.ndarray]:
    """Dubins edges cut at 500 m as the planner's Steer cuts them (10 m poses), kept when they end mid-turn."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n_edges:
        start = np.array([*rng.uniform(-300, 300, 2), rng.uniform(80, 200), rng.uniform(-math.pi, math.pi)])
        goal = np.array([*rng.uniform(-900, 900, 2), rng.uniform(80, 200), 0.0])
        edge, _ = dubins_closed_form.steer(start, goal, 500.0, 10.0, 100.0, math.tan(math.radians(8.0)), 1.0)
        if len(edge) > 2 and abs(np.angle(np.exp(1j * (edge[-1, 3] - edge[-2, 3])))) > 1e-3:
            out.append(edge)
    return out


def test_edges_ending_in_turns_update_every_covered_cell_exactly_once():
    """Sliding footprint (chords) plus end frame: the edge leaves to the frame exactly the cells the frame sees.

    The last chord of an arc flies the chord's heading, the end frame the end pose's yaw and
    height. A rule that leaves to the frame only the cells whose r_min falls at the last chord's
    end (case 4) skips cells the chord saw but the frame does not, and updates twice cells the
    frame sees but whose r_min came from the chord's near edge. An edge that starts in a turn
    also covers its start pose's own footprint (its first chord flies a heading ahead of it).
    """
    cov = _coverage(PAPER_CAMERA)
    starts_turning = 0
    for poses in _edges_ending_in_turns(12, seed=3):
        breaks = _piece_breaks(poses, cov.arc_chord_m)
        swept, _ = sweep_pieces(poses[breaks[:-1]].copy(), poses[breaks[1:]].copy(), cov.kernel_args)
        if abs(np.angle(np.exp(1j * (poses[1, 3] - poses[0, 3])))) > 1e-3:
            swept = np.union1d(swept, cov.frame(poses[0]).cells)
            starts_turning += 1
        frame = cov.frame(poses[-1])
        edge = cov.edge(poses)
        assert len(frame.cells) > 0
        covered = np.union1d(swept, frame.cells)
        updates = np.concatenate([edge.cells, frame.cells])
        cells, times = np.unique(updates, return_counts=True)
        np.testing.assert_array_equal(cells, covered)  # none skipped
        assert times.max() == 1  # none twice
    assert starts_turning > 0


def test_arc_steps_are_split_on_their_own_circle():
    """A 10 m step of a 100 m-radius arc, cut for 5 m chords: the new poses lie on that circle, heading along it."""
    from tigris_companion.belief.coverage import _refine_arcs

    radius = 100.0
    ang = np.linspace(0.0, -1.0, 11)  # a right turn, steps of 0.1 rad (9.996 m)
    centre = np.array([0.0, -radius])
    poses = np.column_stack([radius * np.sin(-ang), centre[1] + radius * np.cos(ang), np.linspace(100, 110, 11), ang])
    fine = _refine_arcs(poses, 5.0)
    assert len(fine) == 21
    np.testing.assert_allclose(fine[::2], poses, atol=1e-12)  # the original poses are kept
    np.testing.assert_allclose(np.hypot(fine[:, 0] - centre[0], fine[:, 1] - centre[1]), radius, atol=1e-9)
    np.testing.assert_allclose(fine[:, 3], np.linspace(0.0, -1.0, 21), atol=1e-12)
    np.testing.assert_allclose(fine[:, 2], np.linspace(100, 110, 21), atol=1e-12)
    straight = np.array([[0.0, 0.0, 100.0, 0.3], [10.0 * np.cos(0.3), 10.0 * np.sin(0.3), 100.0, 0.3]])
    np.testing.assert_array_equal(_refine_arcs(straight, 5.0), straight)  # straights are one piece anyway
