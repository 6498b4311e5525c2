"""The SITL over a mission's terrain (sitl/flight.py): it starts at its height above the DEM, JSBSim's
ground follows the DEM under the aircraft, and flying into a ridge ends the flight as a crash; flying
the ridge with items that follow it (terrain/profile.py) clears it, and so does flying terrain-frame
items as ArduPlane flies them with terrain data."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tests.sitl.flying import ORIGIN, fly, start_auto, waypoint
from tests.terrain.dems import ridge
from tigris_companion.sitl.flight import Aircraft, StartPose
from tigris_companion.sitl.flight_controller import MissionStep, StepKind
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


def test_terrain_frame_items_are_flown_above_the_terrain_as_arduplane_flies_them():
    """Two terrain-frame waypoints 100 m above the terrain, the ridge between them: ArduPlane with terrain
    data (ArduPlane/altitude.cpp: set_target_altitude_location takes a terrain_alt item as a height above
    the terrain, relative_target_altitude_cm adds the terrain under the aircraft and lookahead_adjustment,
    AP_Terrain::lookahead the rise ahead less a climb at half TECS_CLMB_MAX) climbs over the ridge ahead of
    it and keeps its height above the ground; the same items read as heights above home fly into it."""
    steps = [MissionStep(StepKind.WAYPOINT, north_m=0.0, east_m=e, alt_m=100.0, terrain=True) for e in (1200.0, 2500.0)]
    aircraft = Aircraft(ORIGIN, EAST, ground=RIDGE)
    start_auto(aircraft, steps)
    track = fly(aircraft, 130.0)
    agl = track.up - (RIDGE.height_amsl_m(track.east, track.north) - ORIGIN.alt_amsl_m)
    assert track.east[-1] > 2300.0 and np.min(agl) > 50.0
    crest = np.argmin(np.abs(track.east - 1200.0))
    assert agl[crest] == pytest.approx(100.0, abs=30.0)  # on the crest, about the item's height above it
    as_home = Aircraft(ORIGIN, EAST, ground=RIDGE)
    start_auto(as_home, [replace(s, terrain=False) for s in steps])
    with pytest.raises(AirframeError, match="hit the ground"):
        fly(as_home, 130.0)


def test_lookahead_is_the_rise_ahead_less_half_the_climb_rate():
    """AP_Terrain::lookahead on a 200 m ridge 1200 m ahead at 20 m/s and TECS_CLMB_MAX 3 m/s: every
    TERRAIN_SPACING (100 m) the rise above here less 1.5 / 20 of the distance; the most of it."""
    aircraft = Aircraft(ORIGIN, EAST, ground=RIDGE)
    c = aircraft.controller
    s = replace(aircraft.nav, north_m=0.0, east_m=0.0, north_m_s=0.0, east_m_s=20.0)
    step = MissionStep(StepKind.WAYPOINT, north_m=0.0, east_m=2500.0, alt_m=100.0, terrain=True)
    ratio = 0.5 * c.p.energy.max_climb_m_s / 20.0
    d = np.arange(100.0, 2001.0, 100.0)
    want = max(0.0, float(np.max(RIDGE.height_amsl_m(d, np.zeros_like(d)) - RIDGE.height_amsl_m(0.0, 0.0) - ratio * d)))
    assert c._lookahead_m(s, step, 0.0) == pytest.approx(want, abs=1e-6) and want > 100.0
    assert c._lookahead_m(s, step, -30.0) == pytest.approx(want - 30.0, abs=1e-6)  # a descending leg climbs less
