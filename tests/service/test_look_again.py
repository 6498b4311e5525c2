"""The confirming pass (service/look_again.py): which detections make a possible sighting, and the pass's path."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tigris_companion.closed_loop.clock import EPOCH_UNIX_S
from tigris_companion.closed_loop.lockstep import FlightOptions, fly
from tigris_companion.service.look_again import RUN_IN_M, RUN_OUT_M, LookAgain, Sighting, pass_path, with_pass


def _around(e, n, k, t0=0.0, spread_m=30.0):
    return [(t0 + i, e + spread_m * math.cos(i), n + spread_m * math.sin(i)) for i in range(k)]


def test_three_detections_in_one_place_are_a_sighting_and_two_are_not():
    look = LookAgain(min_detections=3, after_s=10.0, merge_m=100.0)
    detections = _around(500.0, 200.0, 3) + _around(-800.0, 0.0, 2)
    (s,) = look.sightings(detections, confirmed_en_m=[])
    assert s.detections == 3 and math.hypot(s.east_m - 500.0, s.north_m - 200.0) < 30.0 and s.last_s == 2.0
    assert look.sightings(detections, confirmed_en_m=[(520.0, 180.0)]) == []  # a confirmed target there
    assert look.due(detections, [], now_s=11.0) is None  # its last detection is 9 s old
    assert look.due(detections, [], now_s=12.0) == s
    look.mark(s)
    assert look.due(detections + _around(510.0, 190.0, 3, t0=20.0), [], now_s=60.0) is None  # one pass a place


def test_the_pass_runs_straight_at_the_place_and_comes_back_to_where_it_left():
    start = np.array([0.0, 0.0, 120.0, 0.0])
    place = Sighting(2000.0, 800.0, 3, 0.0)
    path = pass_path(start, place, turn_radius_m=100.0, spacing_m=10.0)
    np.testing.assert_allclose(path[0], start)
    np.testing.assert_allclose(path[-1], start, atol=1e-6)
    d = np.hypot(path[:, 0] - place.east_m, path[:, 1] - place.north_m)
    assert d.min() <= RUN_OUT_M + 1.0  # (the turn back, after the run, may swing a little closer)
    heading = math.atan2(place.north_m, place.east_m)
    run_in = int(np.argmax(d <= RUN_IN_M + 1.0))
    run_out = int(np.argmax(d <= RUN_OUT_M + 1.0))
    run = path[run_in:run_out + 1]
    assert len(run) > 40  # the run, from the cutoff in: aimed at the place, the camera ahead of it
    np.testing.assert_allclose(np.cos(run[:, 3] - heading), 1.0, atol=1e-6)
    assert np.all(np.diff(np.hypot(run[:, 0] - place.east_m, run[:, 1] - place.north_m)) < 0)


def test_a_pass_goes_in_where_the_aircraft_will_be_and_the_plan_goes_on_after_it():
    plan = np.column_stack([np.arange(0.0, 3000.0, 10.0), np.zeros(300), np.full(300, 120.0), np.zeros(300)])
    path, rejoin = with_pass(plan, progress_index=20, ahead_m=100.0, sighting=Sighting(1500.0, 900.0, 3, 0.0),
                             turn_radius_m=100.0, spacing_m=10.0)
    np.testing.assert_allclose(path[rejoin], plan[30], atol=1e-6)  # back on the plan where it left it
    np.testing.assert_allclose(path[0], plan[20])
    np.testing.assert_allclose(path[:11], plan[20:31])  # the plan up to where the pass takes effect
    np.testing.assert_allclose(path[-269:], plan[31:])  # and all of it after
    assert np.hypot(path[:, 0] - 1500.0, path[:, 1] - 900.0).min() <= RUN_OUT_M + 1.0


@pytest.mark.slow
def test_no_replan_cuts_a_pass_short(default_mission, tmp_path):
    """Seed 10012 hides the hiker near the start; the aircraft sees it from 430 m and three detections
    ask for a pass at 38 s. With a replan every 20 s a replan would come while the aircraft turns for
    the run-in (so it did in the campaign, at 60 s: the hiker seen, never confirmed). The pass is
    flown to the place first: the track passes within the run's end of it, after the pass began."""
    mission = default_mission.model_copy(update={"vehicle": default_mission.vehicle.model_copy(update={"budget_m": 4000.0})})
    result = fly(mission, FlightOptions(seed=10012, replan_period_s=20.0, out_dir=tmp_path))
    events = [json.loads(line) for line in (result.run_dir / "events.jsonl").read_text().splitlines()]
    passes = [e for e in events if e["event"] == "look_again"]
    assert passes, "no pass: the test would prove nothing"
    first = passes[0]
    after = result.track_s >= first["unix_s"] - EPOCH_UNIX_S
    miss_m = np.hypot(result.track_en_m[after, 0] - first["east_m"], result.track_en_m[after, 1] - first["north_m"])
    assert miss_m.min() <= RUN_OUT_M + 30.0, miss_m.min()
