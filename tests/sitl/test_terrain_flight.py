"""The SITL over a mission's terrain (sitl/flight.py): it starts at its height above the DEM, JSBSim's
ground follows the DEM under the aircraft, and flying into a ridge ends the flight as a crash; flying
the ridge with items that follow it (terrain/profile.py) clears it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.sitl.flying import ORIGIN, fly, start_auto, waypoint
from tests.terrain.dems import ridge
from tigris_companion.sitl.flight import Aircraft, StartPose
from tigris_companion.sitl.jsbsim_model import AirframeError
from tigris_companion.terrain.profile import limit_gradient

RIDGE = ridge(ORIGIN.alt_amsl_m, 200.0, ridge_east_m=1200.0, width_m=300.0, half_m=3000.0)
EAST = StartPose(east_m=0.0, north_m=0.0, alt_agl_m=100.0, heading_rad=math.pi / 2)


def test_the_start_is_above_the_dem_and_the_height_above_it_follows_the_ground():
    on_ridge = Aircraft(ORIGIN, StartPose(1200.0, 0.0, 100.0, math.pi / 2), ground=RIDGE)
    assert on_ridge.truth.alt_amsl_m == pytest.approx(ORIGIN.alt_amsl_m + 300.0, abs=0.5)
    assert on_ridge.truth.alt_agl_m == pytest.approx(100.0, abs=0.5)
    flat = Aircraft(ORIGIN, EAST)
    over = Aircraft(ORIGIN, EAST, ground=RIDGE)
    start_auto(flat, [waypoint(0.0, 1100.0, 100.0)])
    start_auto(over, [waypoint(0.0, 1100.0, 100.0)])
    a, b = fly(flat, 40.0), fly(over, 40.0)
    ground = RIDGE.height_amsl_m(b.east, b.north) - ORIGIN.alt_amsl_m
    assert np.max(ground) > 20.0  # it flew onto the ridge's foot
    np.testing.assert_allclose(b.up, a.up, atol=0.5)  # the same altitudes: the controller flies altitude
    assert over.truth.alt_agl_m == pytest.approx(b.up[-1] - ground[-1], abs=1.0)


def test_flying_level_into_the_ridge_is_a_crash():
    aircraft = Aircraft(ORIGIN, EAST, ground=RIDGE)
    start_auto(aircraft, [waypoint(0.0, 2500.0, 100.0)])
    with pytest.raises(AirframeError, match="hit the ground"):
        fly(aircraft, 150.0)
    assert 700.0 < aircraft.nav.east_m < 1200.0  # on the ridge's near slope


def test_items_that_follow_the_ridge_clear_it():
    """Waypoints every 100 m at 100 m above the corridor's ground, climbs limited to 8 degrees (the
    profile the uploads use): the SITL aircraft flies over with clearance."""
    east = np.arange(100.0, 2600.0, 100.0)
    floor = RIDGE.height_amsl_m(east, np.zeros_like(east)) - ORIGIN.alt_amsl_m + 100.0
    alt = limit_gradient(floor, east, math.tan(math.radians(8.0)))
    aircraft = Aircraft(ORIGIN, EAST, ground=RIDGE)
    start_auto(aircraft, [waypoint(0.0, float(e), float(h)) for e, h in zip(east, alt)])
    track = fly(aircraft, 130.0)
    agl = track.up - (RIDGE.height_amsl_m(track.east, track.north) - ORIGIN.alt_amsl_m)
    assert track.east[-1] > 2000.0 and np.min(agl) > 50.0
