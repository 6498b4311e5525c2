"""Polygon geometry: the fast paths agree with the obvious O(n^2) / dense-sampling definitions (property tests)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tigris_companion import geometry

PROPERTY = settings(max_examples=200, deadline=None, derandomize=True, database=None)


def _naive_self_intersection(poly: np.ndarray):
    """The definition: the first pair (i, j), i < j, of non-adjacent closed edges that meet."""
    n = len(poly)
    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            a, b, c, d = poly[i], poly[(i + 1) % n], poly[j], poly[(j + 1) % n]
            if geometry._segments_cross(a[0], a[1], b[0], b[1], c[0], c[1], d[0], d[1]):
                return i, j
    return None


def _naive_contains(poly: np.ndarray, x: float, y: float) -> bool:
    inside = False
    for (ax, ay), (bx, by) in zip(poly, np.roll(poly, -1, axis=0)):
        if (ay > y) != (by > y) and x < ax + (y - ay) * (bx - ax) / (by - ay):
            inside = not inside
    return inside


polygons = st.integers(3, 12).flatmap(
    lambda n: st.lists(st.tuples(st.integers(-6, 6), st.integers(-6, 6)), min_size=n, max_size=n)
).map(lambda pts: np.array(pts, dtype=float) * 100.0)  # integer grid: collinear and touching cases abound


@PROPERTY
@given(polygons)
def test_sort_and_sweep_finds_the_same_first_crossing(poly):
    assert geometry.self_intersection(poly) == _naive_self_intersection(poly)


@PROPERTY
@given(polygons, st.lists(st.tuples(st.integers(-700, 700), st.integers(-700, 700)), min_size=1, max_size=30))
def test_banded_point_in_polygon_is_the_even_odd_rule(poly, points):
    pts = np.array(points, dtype=float)
    got = geometry.contains(poly, pts[:, 0], pts[:, 1])
    assert got.tolist() == [_naive_contains(poly, x, y) for x, y in pts]


@PROPERTY
@given(st.integers(3, 9), st.integers(0, 2**32 - 1), st.floats(0.0, 300.0))
def test_a_leg_passes_only_if_every_point_is_within_the_margin(n, seed, margin_m):
    """Against 0.05 m dense sampling of the same leg (a 1-Lipschitz distance: sampling errs by at most 0.025 m)."""
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    poly = np.column_stack([np.cos(angles), np.sin(angles)]) * rng.uniform(200, 1000, n)[:, None]  # star-shaped
    if geometry.self_intersection(poly) is not None or abs(geometry.signed_area_m2(poly)) < 1.0:
        return
    a, b = rng.uniform(-500, 500, 2), rng.uniform(-500, 500, 2)  # often inside, often across a notch
    got = float(geometry.segments_beyond_margin_m(poly, a[None, :], b[None, :], margin_m=margin_m)[0])
    t = np.linspace(0, 1, max(2, int(np.linalg.norm(b - a) / 0.05)))
    dense = a + t[:, None] * (b - a)
    truth = float(np.max(geometry.distance_outside_m(poly, dense[:, 0], dense[:, 1])))
    if truth > margin_m + 0.05:
        assert got > margin_m and got <= truth * 1.01 + 1.0 + 0.05  # caught, and the figure is close
    if got == 0.0:
        assert truth <= margin_m + 0.05  # a pass is a proof
    else:
        assert got > margin_m and truth >= margin_m - 0.5  # a refusal is at most resolution/2 early


def test_signed_area_hand_worked():
    """The one shoelace formula (config's orientation and area checks, plan_file's zero-area check)."""
    square = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    assert geometry.signed_area_m2(square) == 100.0
    assert geometry.signed_area_m2(square[::-1]) == -100.0
    assert geometry.signed_area_m2(np.array([[0.0, 0.0], [5.0, 5.0], [10.0, 10.0]])) == 0.0


def test_air_length_is_the_ground_length_less_the_drift():
    """Air metres along dense poses: 15 ground metres in a tailwind of half the airspeed took 10 in the air,
    5 against it 10; across a wind of ratio 0.6 a crabbed step makes good 0.8 of its air metres; calm: ground."""
    from tigris_companion.geometry import air_length_m, arc_length_m

    line = np.array([[0.0, 0.0, 100.0, 0.0], [15.0, 0.0, 100.0, 0.0], [30.0, 0.0, 100.0, 0.0]])
    np.testing.assert_allclose(air_length_m(line, (0.5, 0.0)), [0.0, 10.0, 20.0])
    assert air_length_m(line[:2] / 3.0, (-0.5, 0.0))[-1] == pytest.approx(10.0)
    assert air_length_m(line[:2] * 8.0 / 15.0, (0.0, 0.6))[-1] == pytest.approx(10.0)
    assert np.array_equal(air_length_m(line, (0.0, 0.0)), arc_length_m(line))
