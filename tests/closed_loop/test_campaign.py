"""`campaign` bookkeeping: paired seeds, trials.csv and mass_seen.csv, resume after an interruption,
refusal of a changed configuration, the table's figures, and the prior mass the footprint saw.

The flights here are a deterministic stand-in of `lockstep.fly` (a straight track from the mission's
start, confirmations chosen by seed), so the bookkeeping is checked exactly; the mass-seen sweep runs
the project's real coverage code on the real default mission.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field

import math

import numpy as np
import pytest

from tigris_companion.bench.store import BenchStoreError
from tigris_companion.closed_loop.campaign import CampaignConfig, run_campaign
from tigris_companion.closed_loop.campaign_trial import TRIAL_FIELDS, prior_mass_seen
from tigris_companion.closed_loop.lockstep import TargetFunnel
from tigris_companion.config import DEFAULT_MISSION
from tigris_companion.errors import ExitCode
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.problem import Problem

PLANNERS = ("tigris", "lawnmower")


@dataclass(frozen=True)
class Conf:
    t_s: float
    flown_m: float
    true_target: int


@dataclass(frozen=True)
class Flown:
    targets_en_m: np.ndarray
    confirmations: tuple
    track_en_m: np.ndarray
    flown_m: float
    sim_s: float
    replans: int
    uploads: int
    frames: int
    entropy_reduction_bits: float
    funnels: tuple = ()
    summary: dict = field(default_factory=dict)  # FlightResult's (a crash is summary["crash"])
    tracks_en_m: tuple = ()  # FlightResult's: one aircraft
    tracks_s: tuple = ()


def straight_track(mission, length_m: float, step_m: float = 20.0) -> np.ndarray:
    s = mission.vehicle.start
    d = np.arange(0.0, length_m + 1e-9, step_m)
    return np.column_stack([s.east_m + d * np.cos(s.yaw_rad), s.north_m + d * np.sin(s.yaw_rad)])


def fake_fly(mission, task) -> Flown:
    """TIGRIS finds on even seeds at 1000 m; the lawnmower on seeds divisible by 3 at 1500 m, and
    confirms a false target at 500 m on seed 1. Tracks of 2000 + 100 * seed metres."""
    confs = []
    if task.planner == "tigris" and task.seed % 2 == 0:
        confs.append(Conf(50.0, 1000.0, 0))
    if task.planner == "lawnmower":
        if task.seed % 3 == 0:
            confs.append(Conf(75.0, 1500.0, 0))
        if task.seed == 1:
            confs.append(Conf(25.0, 500.0, -1))
    length = 2000.0 + 100.0 * task.seed
    found = any(c.true_target >= 0 for c in confs)
    funnel = TargetFunnel(in_view_frames=12 if found or task.seed == 7 else 0, closest_range_m=300.0 if found else
                          (550.0 if task.seed == 7 else math.inf), first_in_view_flown_m=900.0 if found or task.seed == 7
                          else math.nan, true_detections=3 if found else 0, first_detection_t_s=20.0 if found else math.nan,
                          max_posterior=0.95 if found else 0.1)
    return Flown(np.array([[float(task.seed), 0.0]]), tuple(confs), straight_track(mission, length), length,
                 length / 20.0, 3, 4, 100, 12.5, (funnel,))


class Recorder:
    """`fake_fly`, remembering each (seed, planner) it flew; raises KeyboardInterrupt on call `stop_at`."""

    def __init__(self, stop_at: int | None = None):
        self.flown: list[tuple[int, str]] = []
        self.stop_at = stop_at

    def __call__(self, mission, task):
        if self.stop_at is not None and len(self.flown) == self.stop_at:
            raise KeyboardInterrupt
        self.flown.append((task.seed, task.planner))
        return fake_fly(mission, task)


def _config(out, trials=3, first_seed=0, planning_time_s=2.0, jobs=1):
    return CampaignConfig(PLANNERS, trials, first_seed, out, DEFAULT_MISSION.read_text(), str(DEFAULT_MISSION),
                          planning_limit=PlanningLimit(planning_time_s), jobs=jobs)


def _rows(folder, name="trials.csv"):
    with open(folder / name, newline="") as f:
        return list(csv.DictReader(f))


def _stable(folder):
    """trials.csv without the timings, in (seed, planner) order, and mass_seen.csv in order."""
    rows = sorted(_rows(folder), key=lambda r: (int(r["seed"]), r["planner"]))
    trials = [{k: v for k, v in r.items() if k not in ("wall_s", "cpu_s")} for r in rows]
    return trials, sorted(tuple(r.values()) for r in _rows(folder, "mass_seen.csv"))


def test_every_planner_flies_the_same_seeds_and_every_output_is_written(tmp_path):
    fly = Recorder()
    summary = run_campaign(_config(tmp_path, trials=3, first_seed=7), fly=fly, show_progress=False)
    assert summary.ran == 6 and summary.skipped == 0
    assert sorted(fly.flown) == sorted((s, p) for s in (7, 8, 9) for p in PLANNERS)  # trial k: seed S + k, paired
    rows = _rows(tmp_path)
    assert tuple(rows[0]) == TRIAL_FIELDS
    by = {(int(r["seed"]), r["planner"]): r for r in rows}
    tig8, mow9 = by[(8, "tigris")], by[(9, "lawnmower")]
    assert (tig8["found"], tig8["true_confirmed"], tig8["false_confirmations"]) == ("1", "1", "0")
    assert (tig8["first_true_flown_m"], tig8["first_true_t_s"], tig8["confirmations"]) == ("1000.0", "50.0", "1000.0:50.0:0")
    assert (mow9["found"], mow9["first_true_flown_m"]) == ("1", "1500.0")
    assert by[(7, "tigris")]["found"] == "0" and by[(7, "tigris")]["first_true_flown_m"] == ""
    assert (tig8["replans"], tig8["uploads"], tig8["frames"], tig8["flown_m"]) == ("3", "4", "100", "2800.0")
    assert (tig8["in_view_frames"], tig8["closest_range_m"], tig8["true_detections"], tig8["max_posterior"]) == \
        ("12", "300.0", "3", "0.9500")
    tig9 = by[(9, "tigris")]  # never in view: no range, no first distance
    assert (tig9["in_view_frames"], tig9["closest_range_m"], tig9["first_in_view_flown_m"]) == ("0", "", "")
    # TIGRIS: in view on seeds 7 and 8 of 7..9, detected and found on 8 only
    funnel = (tmp_path / "table.md").read_text().split("## The funnel")[1].split("##")[0]
    tigris_row = next(line for line in funnel.splitlines() if line.startswith("| TIGRIS |"))
    assert tigris_row.startswith("| TIGRIS | 0.667 | 0.333 | 0.333 | 0.333 | 0.500 |")
    assert tigris_row.endswith("| 30 / 30 (n = 1) |")  # found at 50 s, first detected at 20 s
    for name in ("table.md", "found.png", "campaign.json", "mass_seen.csv"):
        assert (tmp_path / name).exists()
    assert (tmp_path / "found.png").read_bytes()[:4] == b"\x89PNG"


def test_false_confirmations_are_counted_and_listed_in_time_order(tmp_path):
    run_campaign(_config(tmp_path, trials=1, first_seed=1), fly=fake_fly, show_progress=False)
    (mow,) = [r for r in _rows(tmp_path) if r["planner"] == "lawnmower"]
    assert (mow["found"], mow["true_confirmed"], mow["false_confirmations"], mow["confirmations"]) == ("0", "0", "1", "500.0:25.0:-1")


def test_an_interrupted_campaign_resumes_without_flying_anything_twice(tmp_path):
    """Ctrl-C after 3 flights keeps them; the rerun flies only the other 3, and the files equal an uninterrupted run's."""
    with pytest.raises(KeyboardInterrupt):
        run_campaign(_config(tmp_path / "cut"), fly=Recorder(stop_at=3), show_progress=False)
    assert len(_rows(tmp_path / "cut")) == 3
    again = Recorder()
    summary = run_campaign(_config(tmp_path / "cut"), fly=again, show_progress=False)
    assert (summary.ran, summary.skipped) == (3, 3) and len(again.flown) == 3
    run_campaign(_config(tmp_path / "whole"), fly=fake_fly, show_progress=False)
    assert _stable(tmp_path / "cut") == _stable(tmp_path / "whole")


def test_more_trials_in_the_same_folder_fly_only_the_new_seeds(tmp_path):
    run_campaign(_config(tmp_path, trials=2), fly=fake_fly, show_progress=False)
    fly = Recorder()
    run_campaign(_config(tmp_path, trials=3), fly=fly, show_progress=False)
    assert sorted(fly.flown) == [(2, "lawnmower"), (2, "tigris")]
    assert "3 paired trials" in (tmp_path / "table.md").read_text()


def test_a_torn_last_line_is_dropped_and_that_flight_flown_again(tmp_path):
    run_campaign(_config(tmp_path, trials=2), fly=fake_fly, show_progress=False)
    whole = _stable(tmp_path)
    lines = (tmp_path / "trials.csv").read_text().splitlines(keepends=True)
    (tmp_path / "trials.csv").write_text("".join(lines[:-1]) + lines[-1][:15])  # the last row cut mid-write
    last = _rows(tmp_path)[-1]
    fly = Recorder()
    run_campaign(_config(tmp_path, trials=2), fly=fly, show_progress=False)
    assert fly.flown == [(int(last["seed"]), last["planner"])]
    assert _stable(tmp_path) == whole  # its orphan mass_seen rows were dropped, not doubled


def test_a_folder_with_other_settings_is_refused_by_name(tmp_path):
    run_campaign(_config(tmp_path, trials=1), fly=fake_fly, show_progress=False)
    with pytest.raises(BenchStoreError, match=r"holds a campaign with other settings \(planning_time_s: 2.0 here, 3.0 asked\)") as err:
        run_campaign(_config(tmp_path, trials=1, planning_time_s=3.0), fly=fake_fly, show_progress=False)
    assert err.value.exit_code == ExitCode.USAGE


def test_table_gives_p_found_with_wilson_intervals_and_the_paired_test(tmp_path):
    """Seeds 0-5: TIGRIS finds on 0, 2, 4; the lawnmower on 0, 3. Wilson 3/6 = [0.188, 0.812], 2/6 = [0.097, 0.700]
    (scipy's binomtest proportion_ci, method wilson); discordant 2 and 1, exact two-sided p = 1."""
    run_campaign(_config(tmp_path, trials=6), fly=fake_fly, show_progress=False)
    table = (tmp_path / "table.md").read_text()
    assert "6 paired trials" in table
    assert "| TIGRIS | 0.500 [0.188, 0.812] | 3 / 6 | 1000 (n = 3) | 50 (n = 3) | 0.000 |" in table
    assert "| Lawnmower | 0.333 [0.097, 0.700] | 2 / 6 | 1500 (n = 2) | 75 (n = 2) | 0.167 |" in table
    assert "| Lawnmower | 1 | 2 | 1 | 2 | 1.50 | 1.0000 | 0.5000 |" in table
    assert "## Paired: TIGRIS minus each baseline" in table
    assert any(line.startswith("| Lawnmower | prior mass seen | ") for line in table.splitlines())


def test_pool_gives_the_serial_results(tmp_path):
    run_campaign(_config(tmp_path / "serial", trials=2), fly=fake_fly, show_progress=False)
    run_campaign(_config(tmp_path / "pool", trials=2, jobs=2), fly=fake_fly, show_progress=False)
    assert _stable(tmp_path / "pool") == _stable(tmp_path / "serial")


def test_prior_mass_seen_is_the_union_of_the_camera_frames_along_the_track(default_mission):
    """The chunked sweep along a straight track covers what the level camera's frames see from every
    5 m of it (Coverage.frame), and not much more; it grows with distance and stays within [0, 1]."""
    problem = Problem.from_mission(default_mission)
    track = straight_track(default_mission, 3000.0)
    at_m, mass = prior_mass_seen(problem, track)
    assert at_m[0] == 0.0 and at_m[-1] == pytest.approx(3000.0) and np.all(np.diff(at_m) > 0)
    assert mass[0] == 0.0 and np.all(np.diff(mass) >= 0) and 0.02 < mass[-1] < 1.0
    up, yaw = problem.start[2], default_mission.vehicle.start.yaw_rad
    frames = set()
    for e, n in straight_track(default_mission, 3000.0, step_m=5.0):
        frames.update(problem.coverage.frame((e, n, up, yaw)).cells.tolist())
    prior, inside = problem.belief.prob, problem.belief.inside
    frame_mass = prior[list(frames)].sum() / prior[inside].sum()
    assert mass[-1] >= frame_mass - 1e-9
    assert mass[-1] == pytest.approx(frame_mass, rel=0.03)


def test_a_track_outside_the_area_sees_no_prior_mass(default_mission):
    far = np.column_stack([np.linspace(50_000.0, 52_000.0, 50), np.full(50, 50_000.0)])
    _, mass = prior_mass_seen(Problem.from_mission(default_mission), far)
    assert mass[-1] == 0.0


def test_dask_cluster_gives_the_serial_results(tmp_path):
    import distributed  # in the [test] extra
    run_campaign(_config(tmp_path / "serial", trials=2), fly=fake_fly, show_progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        cfg = CampaignConfig(PLANNERS, 2, 0, tmp_path / "dask", DEFAULT_MISSION.read_text(), str(DEFAULT_MISSION),
                             cluster=cluster.scheduler_address)
        run_campaign(cfg, fly=fake_fly, show_progress=False)
    assert _stable(tmp_path / "dask") == _stable(tmp_path / "serial")


def test_in_wind_every_planner_of_a_trial_flies_the_same_wind_on_a_flight_time_budget(tmp_path):
    """--wind-m-s: each seed draws its wind's direction (the same for every planner), the speed is the one
    asked for, and the mission's budget becomes flight time at its airspeed; the figures go to campaign.json."""
    from dataclasses import replace

    cfg = replace(_config(tmp_path / "w", trials=3), wind_m_s=10.0)
    winds = {s: {cfg.task(s, p).wind_en_m_s for p in PLANNERS} for s in cfg.seeds()}
    assert all(len(w) == 1 for w in winds.values()) and len({w.pop() for w in winds.values()}) == 3
    task = cfg.task(0, "tigris")
    assert math.hypot(*task.wind_en_m_s) == pytest.approx(10.0)
    m, calm = task.mission(), _config(tmp_path / "c").task(0, "tigris").mission()
    assert m.vehicle.counts_flight_time and not calm.vehicle.counts_flight_time
    assert m.vehicle.budget_s == pytest.approx(calm.vehicle.budget_m / calm.vehicle.airspeed_m_s)
    assert cfg.manifest()["wind_m_s"] == 10.0


def test_in_wind_the_mass_seen_is_swept_at_the_crab_angle(default_mission):
    """A track flown across a 10 m/s wind: the camera points 30 degrees into it, so the mass it sees is
    not what the same track sees in calm air (here 4.6 % more: the footprint swings towards the trail's corridor)."""
    track = straight_track(default_mission, 3000.0)
    s = default_mission.vehicle.start
    across = (-10.0 * math.sin(s.yaw_rad), 10.0 * math.cos(s.yaw_rad))  # blowing to the track's left
    _, calm = prior_mass_seen(Problem.from_mission(default_mission), track)
    _, windy = prior_mass_seen(Problem.from_mission(default_mission, wind_en_m_s=across), track)
    assert windy[-1] > 1.03 * calm[-1]
