"""plan.json -> mission items: chord bound, straights, item layout per autopilot; the loader."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tigris_companion.autopilot.mavlink_ids import MavCmd, MavFrame
from tigris_companion.autopilot.mission_items import MissionOptions, chord_indices, effective_tolerance_m, plan_to_items
from tigris_companion.autopilot.plan_file import load_plan, plan_from_dict
from tigris_companion.errors import ConfigError
from tigris_companion.testing.plan_builders import ORIGIN, plan_dict, straight_arc_poses


def _arc_distance_from_chords(chords_en: np.ndarray, centre, radius_m, a0, a1, left=True) -> float:
    """Largest distance of the exact circle arc (finely sampled) from the chord polyline."""
    sign = 1.0 if left else -1.0
    angles = np.linspace(a0, a1, 4000)
    curve = np.column_stack([centre[0] + sign * radius_m * np.sin(angles), centre[1] - sign * radius_m * np.cos(angles)])
    best = np.full(len(curve), np.inf)
    for a, b in zip(chords_en[:-1], chords_en[1:]):
        ab = b - a
        t = np.clip((curve - a) @ ab / max(ab @ ab, 1e-12), 0, 1)
        best = np.minimum(best, np.linalg.norm(curve - (a + t[:, None] * ab), axis=1))
    return float(best.max())


@pytest.mark.parametrize("bound_m", [1.0, 5.0, 10.0])
def test_chords_stay_within_the_bound_of_the_true_arc(bound_m):
    """Golden geometry: a half circle of radius 100 m; the deviation of the exact arc (not the
    samples) from the waypoint polyline must stay under the bound."""
    poses = straight_arc_poses(straight_m=600, turn_rad=math.pi, turn_radius_m=100.0, tail_m=400.0)
    plan = plan_from_dict(plan_dict(poses))
    items = plan_to_items(plan, MissionOptions(kind="px4", max_deviation_m=bound_m))
    wps = [i for i in items if i.command == MavCmd.NAV_WAYPOINT]
    e, n, _ = ORIGIN.to_enu(np.array([w.lat_deg for w in wps]), np.array([w.lon_deg for w in wps]), 608.0)
    chords = np.column_stack([e, n])
    # the builder's arc: starts at (300, -200) heading east, centre (300, -100)
    dev = _arc_distance_from_chords(chords, (300.0, -100.0), 100.0, 0.0, math.pi)
    assert dev <= bound_m + 0.05
    # and it is not wasteful: chord count near the theoretical minimum pi*R / (2 sqrt(2 R d))
    n_arc = math.pi * 100.0 / (2 * math.sqrt(2 * 100.0 * bound_m))
    assert len(wps) <= 1.6 * n_arc + 4  # start, end of the first straight, arc chords, end


def test_straight_line_is_one_leg():
    pts = np.column_stack([np.linspace(0, 1000, 101), np.zeros(101), np.full(101, 100.0)])
    assert chord_indices(pts, 1.0) == [0, 100]


@pytest.mark.parametrize(("kind", "default_m"), [("ardupilot", 0.0), ("px4", 10.0)])
def test_waypoint_acceptance_radius_defaults_to_the_dialects(kind, default_m):
    """ArduPilot gets param2 = 0: ArduPlane/commands_logic.cpp ``Plane::verify_nav_wp`` takes a
    param2 above 0 as the acceptance distance as given, with no turn anticipation, and 0 as
    ``nav_controller->turn_distance(get_wp_radius(), auto_state.next_turn_angle)``, which starts
    each chord of an arc in time (tests/sitl/test_sitl_plan_flight.py measures both). PX4 gets an
    explicit 10 m (its param2 0 would mean NAV_ACC_RAD). An explicit radius never rounds to 0."""
    plan = plan_from_dict(plan_dict())
    wps = [i for i in plan_to_items(plan, MissionOptions(kind=kind)) if i.command == MavCmd.NAV_WAYPOINT and i.seq > 0]
    assert wps and all(w.param2 == default_m for w in wps)
    forced = plan_to_items(plan, MissionOptions(kind=kind, acceptance_radius_m=0.4))
    assert {i.param2 for i in forced if i.command == MavCmd.NAV_WAYPOINT and i.seq > 0} == {1.0}


def test_ardupilot_layout_home_speed_waypoints_loiter():
    plan = plan_from_dict(plan_dict())
    items = plan_to_items(plan, MissionOptions(kind="ardupilot", acceptance_radius_m=12.0))
    assert [i.seq for i in items] == list(range(len(items)))
    assert items[0].command == MavCmd.NAV_WAYPOINT and items[0].frame == MavFrame.GLOBAL
    assert items[0].z == pytest.approx(ORIGIN.alt_amsl_m)
    assert items[1].command == MavCmd.DO_CHANGE_SPEED and items[1].param2 == 20.0 and items[1].param1 == 0
    wps = items[2:-1]
    assert all(w.command == MavCmd.NAV_WAYPOINT and w.frame == MavFrame.GLOBAL_RELATIVE_ALT_INT for w in wps)
    assert all(w.param2 == 12.0 and w.z == pytest.approx(120.0) for w in wps)
    assert items[-1].command == MavCmd.NAV_LOITER_UNLIM and abs(items[-1].param3) == pytest.approx(120.0)
    # first waypoint is the start pose
    e, n, _ = ORIGIN.to_enu(wps[0].lat_deg, wps[0].lon_deg, 608.0)
    assert (float(e), float(n)) == pytest.approx((-300.0, -200.0), abs=0.02)


def test_px4_has_no_home_and_frames_are_selectable():
    plan = plan_from_dict(plan_dict())
    px4 = plan_to_items(plan, MissionOptions(kind="px4", altitude_frame="amsl"))
    assert px4[0].command == MavCmd.DO_CHANGE_SPEED
    assert px4[1].frame == MavFrame.GLOBAL_INT and px4[1].z == pytest.approx(608.0)
    terrain = plan_to_items(plan, MissionOptions(kind="px4", altitude_frame="terrain"))
    assert terrain[1].frame == MavFrame.GLOBAL_TERRAIN_ALT_INT and terrain[1].z == pytest.approx(120.0)
    rel = plan_to_items(plan, MissionOptions(kind="px4", home_alt_amsl_m=500.0))
    assert rel[1].z == pytest.approx(108.0)  # relative to a home 12 m above the origin


def test_final_loiter_is_tangent_and_inside():
    plan = plan_from_dict(plan_dict())
    loiter = plan_to_items(plan, MissionOptions(kind="px4"))[-1]
    e, n, _ = ORIGIN.to_enu(loiter.lat_deg, loiter.lon_deg, 608.0)
    end = plan.poses_enu[-1]
    assert math.hypot(float(e) - end[0], float(n) - end[1]) == pytest.approx(abs(loiter.param3), abs=0.05)


def test_in_wind_the_final_loiter_is_tangent_to_the_ground_course():
    """A plan made in wind carries its wind, and its last yaw is the heading: the autopilot flies the loiter over
    the ground, so the circle is tangent to the course (the heading's air velocity plus the wind). A wind the
    aircraft could not fly against is refused by name."""
    doc = plan_dict()
    doc["wind_en_m_s"] = [0.0, -10.0]  # blowing south, across an end that heads east or west
    plan = plan_from_dict(doc)
    loiter = plan_to_items(plan, MissionOptions(kind="px4"))[-1]
    e, n, _ = ORIGIN.to_enu(loiter.lat_deg, loiter.lon_deg, 608.0)
    end = plan.poses_enu[-1]
    course = math.atan2(20.0 * math.sin(end[3]) - 10.0, 20.0 * math.cos(end[3]))
    radial = np.array([float(e) - end[0], float(n) - end[1]])
    assert abs(radial @ [math.cos(course), math.sin(course)]) < 0.05 * np.linalg.norm(radial)
    assert abs(math.remainder(course - end[3], 2 * math.pi)) > 0.4  # the heading would have been another circle
    doc["wind_en_m_s"] = [0.0, 25.0]
    with pytest.raises(ConfigError, match="wind_en_m_s"):
        plan_from_dict(doc)


def test_loader_lists_every_problem(tmp_path):
    bad = plan_dict()
    bad["origin"]["lat_deg"] = 95
    bad["vehicle"]["airspeed_m_s"] = -3
    bad["vehicle"]["altitude_agl_m"] = {"min": 200, "max": 100}
    bad["path"]["poses_enu"][3] = [1, 2, "x", 4]
    del bad["area"]
    with pytest.raises(ConfigError) as info:
        plan_from_dict(bad, "bad.json")
    paths = {p.path for p in info.value.problems}
    assert {"origin.lat_deg", "vehicle.airspeed_m_s", "vehicle.altitude_agl_m", "path.poses_enu[3]", "area.polygon_en_m"} <= paths
    f = tmp_path / "broken.json"
    f.write_text('{"format": \n  "tigris-companion/plan",,}')
    with pytest.raises(ConfigError) as info:
        load_plan(f)
    assert info.value.problems[0].line == 2
    good = tmp_path / "plan.json"
    good.write_text(json.dumps(plan_dict()))
    assert load_plan(good).poses_enu.shape[1] == 4


def test_radii_are_whole_metres_so_ardupilot_storage_keeps_them():
    """ArduPlane truncates radii to whole metres (AP_Mission::mavlink_int_to_mission_cmd); the
    items carry whole metres so a read-back compares equal."""
    plan = plan_from_dict(plan_dict())
    items = plan_to_items(plan, MissionOptions(kind="ardupilot", acceptance_radius_m=12.6, loiter_radius_m=149.7))
    assert {i.param2 for i in items if i.command == MavCmd.NAV_WAYPOINT and i.seq > 0} == {13.0}
    assert abs(items[-1].param3) == 150.0


@settings(max_examples=25, deadline=None)
@given(
    curvatures=st.lists(st.floats(-0.01, 0.01), min_size=2, max_size=6),
    lengths=st.lists(st.floats(50.0, 400.0), min_size=6, max_size=6),
    bound_m=st.sampled_from([2.0, 5.0]),
)
def test_chord_bound_holds_on_random_dubins_like_paths(curvatures, lengths, bound_m):
    """Property: for any path of arcs (radius >= 100 m) and straights sampled every 10 m, the
    true curve (sampled every 0.5 m) stays within the bound of the kept chords."""
    fine = [(0.0, 0.0)]
    x = y = yaw = 0.0
    for k, seg in zip(curvatures, lengths):
        for _ in range(int(seg / 0.5)):
            yaw += k * 0.5
            x, y = x + 0.5 * math.cos(yaw), y + 0.5 * math.sin(yaw)
            fine.append((x, y))
    fine = np.array(fine)
    dense = np.column_stack([fine[::20], np.full(len(fine[::20]), 100.0)])  # every 10 m along the curve
    tol = effective_tolerance_m(bound_m, 10.0, 100.0)
    kept = dense[chord_indices(dense, tol), :2]
    best = np.full(len(fine), np.inf)
    for a, b in zip(kept[:-1], kept[1:]):
        ab = b - a
        t = np.clip((fine - a) @ ab / max(ab @ ab, 1e-12), 0, 1)
        best = np.minimum(best, np.linalg.norm(fine - (a + t[:, None] * ab), axis=1))
    covered = fine[: 20 * (len(dense) - 1) + 1]  # the curve up to the last dense sample
    assert best[: len(covered)].max() <= bound_m + 1e-6


def test_a_plan_whose_area_has_zero_area_is_refused():
    bad = plan_dict()
    bad["area"]["polygon_en_m"] = [[0.0, 0.0], [100.0, 100.0], [200.0, 200.0]]
    with pytest.raises(ConfigError) as info:
        plan_from_dict(bad, "flat.json")
    assert [(p.path, p.message) for p in info.value.problems] == [("area.polygon_en_m", "has zero area")]
