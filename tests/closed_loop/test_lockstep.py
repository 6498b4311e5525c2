"""Lock-step flights (issue 12 §1): the SITL and the service on one simulated clock.

The flights fly the default mission with a short budget (2,000 m, about 100 s of simulated
time) so that each costs seconds of CPU; the SITL is the real JSBSim one, joined to the
service by MAVLink on loopback UDP and by the real observation-feed socket.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.cli import main
from tigris_companion.closed_loop import lockstep
from tigris_companion.closed_loop.clock import EPOCH_UNIX_S, SimClock
from tigris_companion.closed_loop.lockstep import FlightOptions, FlightResult, fly
from tigris_companion.closed_loop.planner import DEFAULT_PLANNING_LIMIT, LockstepPlanner, lockstep_limit
from tigris_companion.config import DEFAULT_MISSION, Mission, load_mission
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.planners import ARMS
from tigris_companion.service.demo import DemoOptions, run_demo
from tigris_companion.service.planner_worker import PlanRequest
from tigris_companion.sitl.runner import SitlSession, SitlSettings

pytestmark = pytest.mark.slow

BUDGET_M = 2000.0
HOG = "while True: pass"


@pytest.fixture(scope="module")
def short(default_mission) -> Mission:
    v = default_mission.vehicle.model_copy(update={"budget_m": BUDGET_M})
    return default_mission.model_copy(update={"vehicle": v})


@pytest.fixture(scope="module")
def quiet_flight(short, tmp_path_factory) -> FlightResult:
    """One TIGRIS flight on an otherwise quiet process, its run folder kept."""
    return fly(short, FlightOptions(seed=4, out_dir=tmp_path_factory.mktemp("quiet")))


def _events(result: FlightResult) -> list[dict]:
    return [json.loads(line) for line in (result.run_dir / "events.jsonl").read_text().splitlines()]


def _no_settings_yaml(monkeypatch) -> None:
    """Settings parsed from YAML text fail the test: a flight builds its Settings as objects."""
    def refuse(*args, **kw):
        raise AssertionError("settings parsed from YAML text")

    monkeypatch.setattr("tigris_companion.service.settings.parse_yaml_model", refuse)


def test_a_demo_beside_a_cpu_hog_writes_the_same_summary(tmp_path, monkeypatch):
    """Two lock-step `demo` runs of the same mission file and seed write the same summary.json
    (apart from its `wall_clock` key), the same truth log and the same last mission, although a
    busy-loop process competes for the CPU during the second (the outcome does not depend on
    how fast the machine runs it). Neither parses settings YAML."""
    data = yaml.safe_load(DEFAULT_MISSION.read_text())
    data["vehicle"]["budget_m"] = BUDGET_M
    mission_path = tmp_path / "mission.yaml"
    mission_path.write_text(yaml.safe_dump(data, sort_keys=False))
    mission = load_mission(mission_path)
    _no_settings_yaml(monkeypatch)
    run_demo(DemoOptions(mission_path=mission_path, out_dir=tmp_path / "quiet", seed=4), mission)
    hog = subprocess.Popen([sys.executable, "-c", HOG])  # one: the machine is shared
    try:
        run_demo(DemoOptions(mission_path=mission_path, out_dir=tmp_path / "loaded", seed=4), mission)
    finally:
        hog.kill()
        hog.wait()
    quiet, loaded = (json.loads((tmp_path / name / "summary.json").read_text()) for name in ("quiet", "loaded"))
    assert quiet.pop("wall_clock")["cpu_s"] > 0 and loaded.pop("wall_clock")["cpu_s"] > 0
    assert quiet["state"] == "DONE" and quiet["plans"] >= 2 and quiet["frames_applied"] > 100
    assert json.dumps(loaded, sort_keys=True) == json.dumps(quiet, sort_keys=True)
    for name in ("truth.jsonl", "last-mission.plan"):
        assert (tmp_path / "loaded" / name).read_bytes() == (tmp_path / "quiet" / name).read_bytes(), name


def test_another_seed_flies_another_search(short, quiet_flight):
    """The seed reaches the SITL (the hidden target) and the flight (a different course)."""
    other = fly(short, FlightOptions(seed=5))
    assert not np.array_equal(other.targets_en_m, quiet_flight.targets_en_m)
    assert other.summary != quiet_flight.summary


def test_the_first_plan_gets_its_full_limit_after_the_warm_up(quiet_flight):
    """Every plan runs iterations_per_s x planning_time_s iterations, the first included (at least
    half of the second's, as issue 12 asks), and the planner warmed up before the vehicle was
    reported known (READY) and the first plan was asked for."""
    iterations = quiet_flight.iterations
    assert len(iterations) >= 2 and iterations[0] >= iterations[1] / 2
    assert set(iterations) == {50}  # 25 per simulated second, 2 s
    names = [e["event"] for e in _events(quiet_flight)]
    assert names.index("planner_warm") < names.index("vehicle_known") < names.index("planned")


def test_a_plan_costs_its_planning_time_of_simulated_flight(quiet_flight):
    """Each plan's Future completes planning_time_s (2 s) of simulated time after it was asked
    for: the event log's vehicle time from the state change into (RE)PLANNING to `planned`."""
    asked, gaps = None, []
    for e in _events(quiet_flight):
        if e["event"] == "state" and e["state"] in ("PLANNING", "REPLANNING"):
            asked = e["vehicle_unix_s"]
        elif e["event"] == "planned":
            gaps.append(e["vehicle_unix_s"] - asked)
    assert gaps and all(1.75 <= g <= 2.3 for g in gaps), gaps  # vehicle time is the newest telemetry's


def test_tigris_once_uploads_once_and_never_replans(short, monkeypatch):
    """tigris-once: one TIGRIS plan at take-off over the whole budget, flown to its end (its
    settings built as objects, with replanning.replan false), stretch after stretch: the vehicle
    holds `uplink.horizon_m` of it at a time, and the next stretch is written as it is flown."""
    _no_settings_yaml(monkeypatch)
    longer = short.model_copy(update={"vehicle": short.vehicle.model_copy(update={"budget_m": 2.5 * BUDGET_M})})
    result = fly(longer, FlightOptions(planner="tigris-once", seed=4))
    s = result.summary
    assert s["planner"] == "tigris-once" and s["state"] == "DONE"
    assert (s["plans"], s["uploads"] - s["passes"], s["replans"], result.replans) == (1, 1, 0, 0)  # (and each
    # confirming pass over a possible sighting an upload: service/look_again.py)
    assert s["extensions"] >= 1 and s["upload_failures"] == 0
    assert result.iterations == (lockstep_limit(DEFAULT_PLANNING_LIMIT, lockstep.DEFAULT_ITERATIONS_PER_S).iterations,)
    assert result.flown_m > 0.8 * 2.5 * BUDGET_M  # beyond the first stretch's 2 km


def test_a_flights_funnel_follows_its_target_from_view_to_confirmation(quiet_flight):
    """One funnel per hidden target, from the truth log and the belief as it was: frames in view at least
    the true detections, a closest range within the sensor cutoff, and a target found only where the belief
    near it reached the confirmation threshold."""
    (funnel,) = quiet_flight.funnels
    assert funnel.in_view_frames >= funnel.true_detections >= 0
    if funnel.in_view_frames:
        assert 0 < funnel.closest_range_m <= 600.0 and 0 <= funnel.first_in_view_flown_m <= quiet_flight.flown_m
    found = any(c.true_target >= 0 for c in quiet_flight.confirmations)
    assert not found or (funnel.true_detections > 0 and funnel.max_posterior >= 0.9)
    assert 0.0 < funnel.max_posterior <= 1.0


def test_a_flight_crosses_process_boundaries(short, quiet_flight):
    """fly() can run in a worker process: its mission and options pickle, and so does its result."""
    options = FlightOptions(planner="tigris-once", seed=9, sim_limit_s=30.0)
    assert pickle.loads(pickle.dumps((short, options))) == (short, options)
    back = pickle.loads(pickle.dumps(quiet_flight))
    assert back.summary == quiet_flight.summary and np.array_equal(back.final_belief, quiet_flight.final_belief)


def _open_fds() -> set[str]:
    return {os.readlink(f"/proc/self/fd/{fd}") for fd in os.listdir("/proc/self/fd") if os.path.exists(f"/proc/self/fd/{fd}")}


def _children() -> set[str]:
    return {c for task in os.listdir("/proc/self/task")
            for c in Path(f"/proc/self/task/{task}/children").read_text().split()}


def test_a_flight_reports_its_progress_from_the_warm_up_on(short):
    """What the demo's progress line shows: the warm-up first, then once a simulated second the state,
    the distance, the plans and the detections, time and distance never going back."""
    seen = []
    result = fly(short, FlightOptions(planner="lawnmower", seed=2, sim_limit_s=40.0), on_progress=seen.append)
    assert seen[0].stage == "warming up" and "warming up the planner" in seen[0].line()
    flying = seen[1:]
    assert len(flying) >= 30 and all(b.sim_s - a.sim_s >= 1.0 for a, b in zip(flying, flying[1:]))
    assert all(b.flown_m >= a.flown_m for a, b in zip(flying, flying[1:]))
    assert flying[-1].plans == 1 and flying[-1].sim_s <= result.sim_s
    assert "plans=1" in flying[-1].line() and " km " in flying[-1].line()


def test_a_flight_leaves_no_socket_process_or_folder_behind(short, tmp_path, monkeypatch):
    """After fly() with no out_dir: the same open files (no socket left), no child process, no
    extra thread, and its temporary run folder removed."""
    monkeypatch.setattr(lockstep, "_scratch_dir", lambda: str(tmp_path))
    before_fds, before_threads = _open_fds(), len(os.listdir("/proc/self/task"))
    before_children = _children()  # an earlier test of the session may have left a pool's worker running
    result = fly(short, FlightOptions(planner="lawnmower", seed=2, sim_limit_s=40.0))
    assert result.summary["state"] == "DONE" and result.run_dir is None
    assert [p for p in _open_fds() - before_fds if p.startswith("socket:")] == []
    assert _children() - before_children == set() and len(os.listdir("/proc/self/task")) == before_threads
    assert list(tmp_path.iterdir()) == []


def test_the_clock_moves_only_when_the_sitl_steps(short, tmp_path):
    """SimClock reads the SITL aircraft's time: wall time passing and service work do not move it;
    each SITL step moves it by one controller step (1/40 s). The lock-step wait steps the SITL
    until a socket is readable, or for the asked simulated time when none is."""
    clock = SimClock()
    assert clock() == 0.0 and clock.unix_s() == EPOCH_UNIX_S
    with SitlSession(short, SitlSettings(mavlink_url="udpin:127.0.0.1:0", speedup=None), wall_clock=clock,
                     unix_clock=clock.unix_s) as sitl:
        clock.follow(sitl.aircraft)
        t0 = clock()
        subprocess.run([sys.executable, "-c", "pass"], check=True)  # wall time passes
        assert clock() == t0
        for _ in range(4):
            sitl.step()
        assert clock() - t0 == pytest.approx(0.1, abs=1e-9)
        planner = LockstepPlanner(short, "lawnmower", clock)
        wait = lockstep._Lockstep(sitl, clock, planner, short, FlightOptions()).wait
        r, w = os.pipe()
        try:
            t1 = clock()
            assert wait([r], 0.5) == [] and clock() - t1 == pytest.approx(0.5, abs=0.025)
            os.write(w, b"x")
            t2 = clock()
            assert wait([r], 5.0) == [r] and clock() == t2  # readable: no step at all
        finally:
            os.close(r)
            os.close(w)


def test_a_plan_is_released_after_its_simulated_planning_time(short):
    """The in-process planner plans at submit time, from the request's belief, and its Future is
    done only once the clock reaches submit time + the limit's time; it runs the limit's iterations."""
    now = [100.0]
    planner = LockstepPlanner(short, "tigris", lambda: now[0])
    assert planner.warm.done() and planner.warm.result().iterations > 0
    start = tuple(float(v) for v in (short.vehicle.start.east_m, short.vehicle.start.north_m, 120.0, math.pi / 4))
    request = PlanRequest(short, BeliefGrid.from_mission(short).prob.copy(), start, BUDGET_M, "tigris", 3,
                          PlanningLimit(1.5, 15))
    future = planner.submit(request)
    planner.release(101.4)
    assert not future.done()
    planner.release(101.5)
    assert future.done() and future.result().iterations == 15
    second = planner.submit(request)
    planner.close()
    assert second.cancelled()


def test_flight_options_refuse_an_unknown_planner():
    assert "tigris-once" in ARMS
    with pytest.raises(ValueError, match="unknown planner 'rrt'"):
        FlightOptions(planner="rrt")
    with pytest.raises(ValueError, match="iterations_per_s"):
        FlightOptions(iterations_per_s=0.0)


def test_the_demo_offers_tigris_once(capsys):
    """`demo --planner` lists tigris-once among its choices (and refuses an unknown one)."""
    with pytest.raises(SystemExit):
        main(["demo", "--planner", "no-such-planner"])
    assert "tigris-once" in capsys.readouterr().err
