"""Altitudes that follow the ground (terrain/profile.py, autopilot/mission_items.py over a DEM): the
items clear the DEM at the planned height along every leg, climb no steeper than the aircraft can, and
reduce to today's items on flat ground."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tigris_companion.autopilot.mavlink_ids import MavCmd, MavFrame
from tigris_companion.autopilot.mission_items import MissionOptions, plan_to_items
from tigris_companion.autopilot.plan_file import plan_from_dict
from tigris_companion.autopilot.safety import SafetyLimits, violations
from tigris_companion.terrain.profile import leg_lift_m, limit_gradient
from tigris_companion.testing.plan_builders import ORIGIN, plan_dict, straight_arc_poses
from tests.terrain.dems import ridge

GRADIENT = math.tan(math.radians(10.0))  # plan_dict's max_climb_angle_deg


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 300.0), min_size=2, max_size=40), st.lists(st.floats(1.0, 200.0), min_size=39,
                                                                            max_size=39), st.floats(0.01, 1.0))
def test_the_gradient_limit_is_the_lowest_profile_above_the_floor_within_the_slope(floor, gaps, gradient):
    """Closed form: the lowest g-Lipschitz profile above a floor is max_j (floor_j - g |s_k - s_j|)."""
    floor = np.array(floor)
    s = np.concatenate([[0.0], np.cumsum(gaps[: len(floor) - 1])])
    h = limit_gradient(floor, s, gradient)
    expected = np.max(floor[None, :] - gradient * np.abs(s[:, None] - s[None, :]), axis=1)
    np.testing.assert_allclose(h, expected, rtol=0, atol=1e-9)
    assert np.all(np.abs(np.diff(h)) <= gradient * np.diff(s) + 1e-9)


def test_lifted_chord_ends_keep_every_leg_on_or_above_the_profile():
    rng = np.random.default_rng(4)
    s = np.cumsum(rng.uniform(1.0, 10.0, 300))
    profile = 500.0 + 40.0 * np.sin(s / 90.0) + rng.normal(0.0, 3.0, 300)
    keep = [0, 37, 80, 150, 151, 230, 299]
    ends = leg_lift_m(profile, s, keep)
    line = np.interp(s, s[keep], ends)
    assert np.all(line >= profile - 1e-9) and np.all(ends >= profile[keep])


def _over(ground, frame="amsl", kind="ardupilot", band=(60.0, 400.0), clearance_m=110.0):
    plan = plan_from_dict(plan_dict(alt_band=band))
    options = MissionOptions(kind=kind, altitude_frame=frame, ground=ground, climb_gradient=GRADIENT)
    items = plan_to_items(plan, options)
    limits = SafetyLimits(polygon_en_m=plan.polygon_en_m, origin=plan.origin, alt_min_agl_m=plan.alt_min_agl_m,
                          alt_max_agl_m=plan.alt_max_agl_m, margin_m=50.0, skip_seq0=kind == "ardupilot",
                          ground=ground, min_clearance_m=clearance_m)
    return plan, items, limits


def _positional(items):
    return [i for i in items if i.command in (MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_UNLIM)][1:]  # without home


@pytest.mark.parametrize("kind", ["ardupilot", "px4"])
def test_over_a_ridge_every_leg_clears_the_ground_at_the_planned_height(kind):
    """The test plan flies 120 m above ground east across a 150 m ridge steeper than the aircraft climbs:
    no leg may come closer than 120 m less the corridor's slack (checked at 110 m by the upload's own
    clearance check, every half DEM step along each leg), no leg climbs or descends steeper than
    10 degrees, and the aircraft starts its climb early (above 200 m over the flat before the ridge)."""
    ground = ridge(ORIGIN.alt_amsl_m, 150.0, width_m=150.0)
    plan, items, limits = _over(ground, kind=kind)
    assert violations(items, limits) == []
    flown = _positional(items)
    assert all(i.frame == MavFrame.GLOBAL_INT for i in flown)
    en = np.array([ORIGIN.to_enu(i.lat_deg, i.lon_deg, ORIGIN.alt_amsl_m)[:2] for i in flown], dtype=float)
    z = np.array([i.z for i in flown])
    rise = np.diff(z) / np.linalg.norm(np.diff(en, axis=0), axis=1)
    assert np.max(np.abs(rise[:-1])) <= GRADIENT * 1.001  # the last leg is to the loiter centre, at its altitude
    assert np.max(z - ground.height_amsl_m(en[:, 0], en[:, 1])) > 200.0
    crest = np.argmin(np.abs(en[:, 0]))
    assert z[crest] - ground.height_amsl_m(*en[crest]) >= 119.0


def test_where_the_planned_heights_would_leave_the_band_the_path_flies_at_its_floor():
    """The same ridge with the band [60, 200] m: climbing early at 120 m above ground would pass 200 m
    over the flat before it, so the path flies at the band's floor (60 m) and fits."""
    ground = ridge(ORIGIN.alt_amsl_m, 150.0, width_m=150.0)
    _, items, limits = _over(ground, band=(60.0, 200.0), clearance_m=50.0)
    assert violations(items, limits) == []
    flown = _positional(items)
    en = np.array([ORIGIN.to_enu(i.lat_deg, i.lon_deg, ORIGIN.alt_amsl_m)[:2] for i in flown], dtype=float)
    above = np.array([i.z for i in flown]) - ground.height_amsl_m(en[:, 0], en[:, 1])
    assert 60.0 - 0.5 <= np.min(above) < 70.0 and np.max(above) <= 200.0  # the floor, and chord ends lifted a little


def test_a_loiter_over_a_gully_that_would_leave_the_band_brings_the_path_to_its_floor():
    """Planned at 190 m in the band [60, 200] m, the path ends at the bottom of a gully 60 m deep: the loiter
    circle reaches its rim, so the loiter (and the last waypoints) at 190 m above the rim would be 250 m above
    the end; the path is made again at the band's floor and fits."""
    poses = straight_arc_poses()
    poses[:, 2] = 190.0
    plan = plan_from_dict(plan_dict(poses, alt_band=(60.0, 200.0)))
    gully = ridge(ORIGIN.alt_amsl_m, -60.0, ridge_east_m=float(poses[-1, 0]), width_m=40.0)
    options = MissionOptions(kind="px4", altitude_frame="amsl", ground=gully, climb_gradient=GRADIENT)
    items = plan_to_items(plan, options)
    limits = SafetyLimits(polygon_en_m=plan.polygon_en_m, origin=plan.origin, alt_min_agl_m=60.0, alt_max_agl_m=200.0,
                          margin_m=50.0, ground=gully, min_clearance_m=50.0)
    assert violations(items, limits) == []
    loiter = items[-1]
    e, n, _ = ORIGIN.to_enu(loiter.lat_deg, loiter.lon_deg, ORIGIN.alt_amsl_m)
    assert loiter.z - ORIGIN.alt_amsl_m == pytest.approx(60.0, abs=2.0)  # the floor above the rim


def test_the_upload_check_still_refuses_what_the_profile_cannot_clear():
    """A ridge too steep for the climb gradient within the altitude band: refused, not flown."""
    ground = ridge(ORIGIN.alt_amsl_m, 600.0, width_m=80.0)
    _, items, limits = _over(ground)
    assert any("outside the band" in v for v in violations(items, limits))


def test_flat_ground_at_the_origin_gives_todays_items():
    """On ground flat at the origin's altitude, heights above ground are heights above the origin: the same
    waypoints and altitudes as without terrain, in every frame."""
    flat = ridge(ORIGIN.alt_amsl_m, 0.0)
    plan = plan_from_dict(plan_dict())
    for frame in ("amsl", "relative", "terrain"):
        plain = plan_to_items(plan, MissionOptions(kind="px4", altitude_frame=frame))
        over = plan_to_items(plan, MissionOptions(kind="px4", altitude_frame=frame, ground=flat,
                                                  climb_gradient=GRADIENT))
        assert [(i.x, i.y, i.frame) for i in over] == [(i.x, i.y, i.frame) for i in plain]
        np.testing.assert_allclose([i.z for i in over], [i.z for i in plain], atol=1e-6)


def test_a_plan_off_the_terrain_is_refused_before_items_are_made():
    from tigris_companion.autopilot.errors import SafetyError
    from tigris_companion.terrain.ground import Terrain

    small = Terrain((-100.0, -100.0), 20.0, np.full((11, 11), ORIGIN.alt_amsl_m), 0, "small")
    with pytest.raises(SafetyError, match="leaves the mission's terrain"):
        plan_to_items(plan_from_dict(plan_dict()), MissionOptions(kind="px4", ground=small, climb_gradient=GRADIENT))
