"""The flight report: detections told apart by truth, confirmed targets in the GeoJSON, and the
demo's helpers that feed it (true-detection matching, plan iteration counts from the event log)."""

from __future__ import annotations

import json

import numpy as np

from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.service.confirmed import confirmed_targets
from tigris_companion.service.flight_summary import near_a_target, nearest_targets, plan_iterations
from tigris_companion.service.report import geojson, write_report


def test_detections_are_matched_to_targets_within_the_radius():
    points = np.array([[0.0, 0.0], [60.0, 80.0], [70.0, 80.0], [5000.0, 0.0]])
    targets = np.array([[0.0, 0.0]])
    assert near_a_target(points, targets, radius_m=100.0).tolist() == [True, True, False, False]
    assert near_a_target(points, np.empty((0, 2))).tolist() == [False] * 4
    two = np.array([[0.0, 0.0], [5000.0, 10.0]])
    assert nearest_targets(points, two, radius_m=100.0).tolist() == [0, 0, -1, 1]
    assert nearest_targets(np.empty((0, 2)), targets).tolist() == []


def test_plan_iterations_come_from_the_event_log_in_order(tmp_path):
    log = tmp_path / "events.jsonl"
    log.write_text("\n".join([json.dumps({"event": "planned", "iterations": 183}),
                              json.dumps({"event": "planner_warm", "iterations": 30}),
                              json.dumps({"event": "planned", "iterations": 178}), '{"event": "pla']))
    assert plan_iterations(log) == [183, 178], "the warm-up is not a plan; a torn last line is skipped"
    assert plan_iterations(tmp_path / "missing.jsonl") == []


def test_report_marks_true_and_false_detections_and_lists_confirmed_targets(default_mission, tmp_path):
    prior = BeliefGrid.from_mission(default_mission)
    final = BeliefGrid.from_mission(default_mission)
    cell = int(np.flatnonzero(final.inside)[700])
    final.prob[cell] = 0.97
    confirmed = confirmed_targets(final, default_mission.origin.geo(), 0.9)
    detections = np.array([[final.centres_east_m[cell], final.centres_north_m[cell]], [-900.0, -900.0]])
    truth = np.array([True, False])
    doc = geojson(default_mission, np.empty((0, 2)), [], detections, detections[:1], truth, confirmed)
    kinds = [(f["properties"]["kind"], f["properties"].get("true")) for f in doc["features"]]
    assert ("detection", True) in kinds and ("detection", False) in kinds
    (target,) = [f for f in doc["features"] if f["properties"]["kind"] == "confirmed_target"]
    assert target["properties"]["p"] == 0.97
    assert target["geometry"]["coordinates"] == [round(confirmed[0].lon_deg, 7), round(confirmed[0].lat_deg, 7)]
    png, gj = write_report(tmp_path, default_mission, prior, final, np.empty((0, 2)), [], detections, detections[:1],
                           "test", detection_true=truth, confirmed=confirmed)
    assert png.stat().st_size > 10_000 and json.loads(gj.read_text()) == doc
