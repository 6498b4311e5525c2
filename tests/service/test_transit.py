"""Getting into the area from outside it: the entry pose, the Dubins transit, and the plan that uses them."""

from __future__ import annotations

import numpy as np
import pytest

from tigris_companion import geometry
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.geometry import arc_length_m
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.service.planner_worker import PlanRequest, plan_request
from tigris_companion.service.transit import entry_pose, outside_m, transit_path

SQUARE = np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 1000.0], [0.0, 1000.0]])


def test_entry_pose_is_inside_facing_inwards_one_inset_deep():
    pose = entry_pose(SQUARE, np.array([-2000.0, 500.0, 120.0, np.pi]), inset_m=100.0)
    assert pose[:2] == pytest.approx([100.0, 500.0]) and pose[2] == 120.0
    assert pose[3] == pytest.approx(0.0)  # heading east, into the area


def test_a_thin_area_halves_the_inset_until_the_point_is_inside():
    strip = np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 100.0], [0.0, 100.0]])  # 100 m deep
    pose = entry_pose(strip, np.array([500.0, -1000.0, 100.0, 0.0]), inset_m=300.0)
    assert pose[:2] == pytest.approx([500.0, 75.0])  # 300 and 150 m deep would be outside


def test_transit_runs_from_the_start_to_the_entry_pose():
    start = (-2000.0, 500.0, 120.0, np.pi / 2)  # heading north, not towards the area
    path = transit_path(SQUARE, start, turn_radius_m=100.0, spacing_m=10.0)
    assert path[0] == pytest.approx(start) and path[-1][:2] == pytest.approx([100.0, 500.0], abs=1e-6)
    assert np.max(np.hypot(*np.diff(path[:, :2], axis=0).T)) <= 10.0 + 1e-9
    assert 2100.0 < arc_length_m(path)[-1] < 2100.0 + 2 * np.pi * 100.0  # straight plus at most a turn
    assert outside_m(SQUARE, path[-1]) == 0.0


def test_a_plan_from_outside_starts_with_the_transit_and_charges_it_to_the_budget(default_mission):
    area = default_mission.area_en_m
    start = (float(area[:, 0].min()) - 2000.0, float(np.median(area[:, 1])), 120.0, 0.0)
    prob = BeliefGrid.from_mission(default_mission).prob.copy()
    plan = plan_request(PlanRequest(default_mission, prob, start, 4000.0, "tigris", 0, PlanningLimit(0.3)))
    out = geometry.distance_outside_m(area, plan.poses_enu[:, 0], plan.poses_enu[:, 1])
    assert plan.poses_enu[0] == pytest.approx(start) and out[0] == pytest.approx(2000.0)
    transit_m = float(arc_length_m(transit_path(area, start, default_mission.vehicle.min_turn_radius_m, 10.0))[-1])
    assert plan.budget_m == pytest.approx(4000.0 - transit_m)
    assert plan.length_m <= 4000.0 + 1e-6 and plan.length_m > transit_m + 100.0  # it searched after the transit
    inside_from = int(np.argmax(out <= 0.0))
    assert np.all(out[inside_from:] <= default_mission.area.margin_m)


def test_a_budget_the_transit_uses_up_leaves_a_transit_only_plan(default_mission):
    area = default_mission.area_en_m
    start = (float(area[:, 0].min()) - 2000.0, float(np.median(area[:, 1])), 120.0, 0.0)
    prob = BeliefGrid.from_mission(default_mission).prob.copy()
    plan = plan_request(PlanRequest(default_mission, prob, start, 1500.0, "tigris", 0, PlanningLimit(0.2)))
    assert plan.budget_m == 0.0 and outside_m(area, plan.poses_enu[-1]) == 0.0  # it ends inside, then loiters


def test_a_start_at_the_edge_heading_out_gets_a_transit_back_in(default_mission):
    """Inside the margin but flying away from the area, no edge of the tree fits the margin."""
    area = default_mission.area_en_m
    west = float(area[:, 0].min())
    start = (west - default_mission.area.margin_m + 5.0, float(np.median(area[:, 1])), 120.0, np.pi)  # heading west
    prob = BeliefGrid.from_mission(default_mission).prob.copy()
    plan = plan_request(PlanRequest(default_mission, prob, start, 3000.0, "tigris", 0, PlanningLimit(0.3)))
    assert plan.poses_enu[0] == pytest.approx(start) and len(plan.poses_enu) > 100
    out = geometry.distance_outside_m(area, plan.poses_enu[:, 0], plan.poses_enu[:, 1])
    assert out.max() < default_mission.area.margin_m + 2 * default_mission.vehicle.min_turn_radius_m
    assert out[-1] <= default_mission.area.margin_m
