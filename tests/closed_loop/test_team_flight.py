"""Two aircraft in lock-step (closed_loop/team_flight.py): their own SITLs, sysids, bands and services on one
simulated clock, sharing frames over the team link; the same seed flies the same team flight."""

from __future__ import annotations

import numpy as np
import pytest

from tigris_companion.closed_loop.lockstep import FlightOptions
from tigris_companion.closed_loop.team_flight import (TeamOptions, aircraft_missions, altitude_bands, fly_team,
                                                      sectors, team_arm)

pytestmark = pytest.mark.slow


def test_two_shared_aircraft_fold_each_others_frames_once_and_fly_the_same_again(default_mission, tmp_path):
    runs = []
    for k in range(2):
        options = FlightOptions(planner="tigris", seed=7, sim_limit_s=30.0, out_dir=tmp_path / f"team-{k}")
        runs.append(fly_team(default_mission, options, TeamOptions(2, "shared", loss=0.3)))
    r = runs[0]
    a1, a2 = r.summary["per_aircraft"]
    for me, other in ((a1, a2), (a2, a1)):  # each folded the other's frames once (the last few may be in flight)
        own_other = other["frames"] - other["peer_frames"]
        assert own_other - 6 <= me["peer_frames"] <= own_other, (me, other)
    assert r.summary["radio"]["lost"] > 0.2 * r.summary["radio"]["sent"]  # the 30 % loss was applied
    t1, t2 = r.tracks_en_m
    assert np.hypot(*(t1[0] - t2[0])) > 250.0  # two aircraft, apart
    runs_dirs = sorted(p.name for p in (tmp_path / "team-0").iterdir())
    assert runs_dirs == ["run-1", "run-2", "truth-1.jsonl", "truth-2.jsonl"]
    np.testing.assert_array_equal(r.final_belief, runs[1].final_belief)  # lock-step: the same seed, the same flight
    assert r.summary["per_aircraft"] == runs[1].summary["per_aircraft"]


def test_a_team_gets_disjoint_bands_its_share_of_the_budget_and_sectors_of_equal_mass(default_mission):
    assert altitude_bands(100.0, 150.0, 2) == [(100.0, 118.75), (131.25, 150.0)]  # the gap: at most half a share
    bands = altitude_bands(100.0, 300.0, 3)
    assert all(b[0] - a[1] == pytest.approx(20.0) for a, b in zip(bands, bands[1:])) and bands[-1][1] == pytest.approx(300.0)
    missions = aircraft_missions(default_mission, TeamOptions(3, "split"))
    assert [m.vehicle.budget_m for m, _ in missions] == [default_mission.vehicle.budget_m / 3] * 3
    from tigris_companion.belief.grid import BeliefGrid
    whole = BeliefGrid.from_mission(default_mission).prob.sum()
    masses = [BeliefGrid.from_mission(m).prob.sum() for m, _ in missions]
    assert sum(masses) == pytest.approx(whole, rel=0.03) and max(masses) - min(masses) < 0.1 * whole
    assert len(sectors(default_mission, 2)) == 2
    assert team_arm("tigris@2:split") == ("tigris", TeamOptions(2, "split")) and team_arm("survey") == ("survey", None)
    with pytest.raises(ValueError, match="coordination"):
        team_arm("tigris@2:together")


def test_a_team_flies_in_lock_step_only_and_bad_team_options_are_usage_errors(tmp_path, capsys):
    from tigris_companion.cli import main
    from tigris_companion.errors import ExitCode

    assert main(["demo", "--aircraft", "2", "--realtime", "--out", str(tmp_path / "d")]) == ExitCode.USAGE
    assert "lock-step only" in capsys.readouterr().err
    for argv in (["--team-loss", "1.0"], ["--aircraft", "0"], ["--coordination", "together"]):
        with pytest.raises(SystemExit) as stop:
            main(["campaign", "--trials", "1", "--out", str(tmp_path / "c"), *argv])
        assert stop.value.code == ExitCode.USAGE
        assert argv[0] in capsys.readouterr().err
    assert main(["campaign", "--trials", "1", "--aircraft", "9", "--out", str(tmp_path / "c")]) == ExitCode.USAGE
    assert "at most 8" in capsys.readouterr().err
