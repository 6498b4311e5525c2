"""Sensor model, Bayes update, entropy, grid and camera footprint against hand-worked values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tigris_companion.belief.camera import Camera, body_to_enu, in_convex
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.belief.sensor import SensorModel, entropy_bits, posterior

PAPER_SENSOR = SensorModel(cutoff_m=600.0, a=1.1, b_per_m=0.01, c_m=610.0)


def test_tpr_matches_equation_1():
    """Source: the paper's equation (1), f(r) = 1/(a + e^{b(r-c)}), a=1.1, b=0.01, c=610, beta=600, worked by hand."""
    r = np.array([0.0, 300.0, 600.0, 601.0])
    expected = [1 / (1.1 + math.exp(-6.1)), 1 / (1.1 + math.exp(-3.1)), 1 / (1.1 + math.exp(-0.1)), 0.5]
    np.testing.assert_allclose(PAPER_SENSOR.tpr(r), expected, rtol=1e-12)
    assert PAPER_SENSOR.tpr(0.0) == pytest.approx(0.907241, abs=1e-6)
    assert PAPER_SENSOR.tpr(300.0) == pytest.approx(0.873325, abs=1e-6)


def test_table_sensor_interpolates_and_cuts_off():
    s = SensorModel(cutoff_m=400.0, table_range_m=(0.0, 200.0, 400.0), table_tpr=(0.9, 0.8, 0.6))
    np.testing.assert_allclose(s.tpr([100.0, 300.0, 401.0]), [0.85, 0.7, 0.5])


def test_bayes_update_by_hand():
    """p=0.2, TPR=0.9 (FPR=0.1): detected 0.18/(0.18+0.08); missed 0.02/(0.02+0.72)."""
    assert posterior(0.2, 0.9, True) == pytest.approx(0.18 / 0.26)
    assert posterior(0.2, 0.9, False) == pytest.approx(0.02 / 0.74)
    assert posterior(0.3, 0.5, True) == pytest.approx(0.3)  # beyond the cutoff: no information


def test_entropy_by_hand():
    assert entropy_bits(0.5) == pytest.approx(1.0)
    assert entropy_bits(0.25) == pytest.approx(-(0.25 * math.log2(0.25) + 0.75 * math.log2(0.75)))
    assert entropy_bits(0.0) == pytest.approx(0.0, abs=1e-6)


@given(p=st.floats(0, 1), tpr=st.floats(0.5, 1), detected=st.booleans())
def test_posterior_stays_a_probability(p, tpr, detected):
    q = float(posterior(p, tpr, detected))
    assert 0.0 <= q <= 1.0


def test_footprint_corners_by_hand():
    """Pitch 30 deg from nadir, tan(fov/2) = 0.5, 100 m up, flying east.

    Bottom-centre ray: 30 - atan(0.5) = 3.435 deg from nadir -> 100 tan(3.435 deg) = 6.00 m ahead.
    Top-left ray: direction (sin30 + 0.5 cos30, 0.5, -cos30 + 0.5 sin30) = (0.9330, 0.5, -0.6160)
    in forward-left-up, meeting the ground at 100/0.6160 = 162.34 -> (151.46 E, 81.17 N).
    """
    fov = 2 * math.degrees(math.atan(0.5))
    cam = Camera(math.radians(fov), math.radians(fov), math.radians(30.0))
    corners = cam.footprint_en_m(0.0, 0.0, 100.0, 0.0, cutoff_m=1000.0)
    np.testing.assert_allclose(corners[0], [151.46, 81.17], atol=0.02)  # top-left
    np.testing.assert_allclose(corners[1], [151.46, -81.17], atol=0.02)  # top-right
    np.testing.assert_allclose(corners[2], [6.00, -44.80], atol=0.02)  # bottom-right
    ahead = cam.ground_points((0, 0, 100.0), body_to_enu(0.0), 0.0, 1.0, 1e4)
    assert ahead[0] == pytest.approx(100 * math.tan(math.radians(30) - math.atan(0.5)), abs=1e-9)
    # Turning the aircraft to fly north rotates the footprint with it.
    north = cam.footprint_en_m(0.0, 0.0, 100.0, math.pi / 2, cutoff_m=1000.0)
    np.testing.assert_allclose(north[0], [-81.17, 151.46], atol=0.02)


def test_uv_round_trip_and_roll_moves_footprint():
    cam = Camera(math.radians(40), math.radians(30), math.radians(60))
    u = np.array([-1.0, 0.3, 0.9])
    v = np.array([0.5, -0.2, 1.0])
    uu, vv = cam.uv_of_ray_body(cam.rays_body(u, v) * 3.0)
    np.testing.assert_allclose(uu, u)
    np.testing.assert_allclose(vv, v)
    level = cam.footprint_en_m(0, 0, 100, 0, 1000)
    rolled = cam.footprint_en_m(0, 0, 100, 0, 1000, roll_rad=math.radians(20))
    # Right wing down tilts the belly, and a body-fixed camera with it, to the LEFT of the
    # track: north when flying east.
    assert rolled[:, 1].mean() > level[:, 1].mean() + 20


def test_cutoff_limits_the_footprint():
    cam = Camera(math.radians(36.9), math.radians(36.9), math.radians(65))
    corners = cam.footprint_en_m(0.0, 0.0, 120.0, 0.0, cutoff_m=600.0)
    assert np.all(np.hypot(corners[:, 0], corners[:, 1]) <= math.sqrt(600**2 - 120**2) + 1e-6)


def test_in_convex_either_winding():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    e = np.array([0.5, 1.5, 1.0])
    n = np.array([0.5, 0.5, 1.0])
    np.testing.assert_array_equal(in_convex(square, e, n), [True, False, True])
    np.testing.assert_array_equal(in_convex(square[::-1], e, n), [True, False, True])


def test_prior_grid_of_default_mission(default_mission):
    grid = BeliefGrid.from_mission(default_mission)
    rows, cols = grid.geometry.shape
    assert (rows, cols) == (87, 91)
    p = grid.prob[grid.inside]
    # One missing hiker (prior.expected_targets: 1): the map's shape, scaled to sum to one.
    assert p.sum() == pytest.approx(1.0, rel=1e-9)
    scale = p.min() / 0.02  # the background is the map's lowest value
    assert p.max() == pytest.approx(0.45 * scale, rel=0.02)
    # The last known point's cell carries the Gaussian's peak.
    g = default_mission.prior.gaussians[0]
    k = grid.geometry.cell_index(*g.center_en_m)
    assert grid.prob[k] == pytest.approx(0.45 * scale, rel=0.02)
    assert not grid.inside[grid.geometry.cell_index(-2300.0, 2100.0)]  # north-west corner is outside
    img = grid.as_image()
    assert np.isnan(img).sum() == (~grid.inside).sum()


def test_prior_without_expected_targets_is_read_cell_by_cell(default_mission):
    """The paper's form: each map value is that cell's own probability, unscaled."""
    unscaled = default_mission.model_copy(update={"prior": default_mission.prior.model_copy(update={"expected_targets": None})})
    grid = BeliefGrid.from_mission(unscaled)
    p, inside = grid.prob, grid.inside
    assert p[inside].min() == pytest.approx(0.02) and p[inside].max() == pytest.approx(0.45, abs=0.01)
    scaled = BeliefGrid.from_mission(default_mission).prob
    np.testing.assert_allclose(scaled[inside], p[inside] / p[inside].sum(), rtol=1e-9)
