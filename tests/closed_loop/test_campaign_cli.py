"""`tigris-companion campaign` on the command line: bad arguments are clear errors with exit codes,
and real lock-step flights at a tiny budget fill trials.csv with paired trials."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from tigris_companion.cli import main
from tigris_companion.closed_loop import calibration as calibration_module
from tigris_companion.closed_loop.campaign import CampaignConfig, run_campaign
from tigris_companion.closed_loop.campaign_trial import lockstep_fly
from tigris_companion.config import DEFAULT_MISSION
from tigris_companion.errors import ExitCode


@pytest.mark.parametrize("argv, message", [
    (["--trials", "0"], "--trials: must be positive, got 0"),
    (["--trials", "2", "--planners", "tigris,bogus"], "unknown planner(s) bogus"),
    (["--trials", "2", "--planners", "tigris,tigris"], "a planner is listed twice"),
    (["--trials", "2", "--mission", "m.yaml", "--protocol", "iros2022"], "not allowed with argument"),
    (["--trials", "2", "--jobs", "-1"], "--jobs: must be positive"),
    (["--planners", "tigris"], "the following arguments are required: --trials"),
])
def test_bad_arguments_are_usage_errors(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as exit_:
        main(["campaign", "--out", str(tmp_path / "c"), *argv])
    assert exit_.value.code == ExitCode.USAGE
    assert message in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_a_bad_mission_file_is_a_config_error_naming_the_key(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(DEFAULT_MISSION.read_text().replace("budget_m: 8000.0", "budget_m: -5"))
    code = main(["campaign", "--trials", "1", "--mission", str(bad), "--out", str(tmp_path / "c")])
    err = capsys.readouterr().err
    assert code == ExitCode.CONFIG and "vehicle.budget_m" in err and str(bad) in err and "Traceback" not in err


def test_a_folder_of_another_campaign_is_refused_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "c"
    out.mkdir()
    (out / "campaign.json").write_text('{"protocol": "iros2022"}\n')
    code = main(["campaign", "--trials", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == ExitCode.USAGE and "holds a campaign with other settings (protocol: 'iros2022' here, None asked" in err
    (out / "campaign.json").write_text("{not json")
    assert main(["campaign", "--trials", "1", "--out", str(out)]) == ExitCode.USAGE
    assert "campaign.json is not readable JSON" in capsys.readouterr().err


@pytest.mark.slow
def test_real_lockstep_flights_are_paired_and_recorded(tmp_path, capsys, monkeypatch):
    """Two planners, one trial, 40 simulated seconds each, through the real lock-step flight: both
    flights hide the same target, and the command writes every output with sane figures. At equal CPU
    (the default) RIG-tree's iterations are calibrated first, recorded, and reused when the campaign resumes."""
    targets = {}
    # one plan a measurement, two secant rounds: the campaign's (5 and 6) take minutes on the default mission
    monkeypatch.setattr(calibration_module, "REPEATS", 1)
    monkeypatch.setattr(calibration_module, "ROUNDS", 2)

    out = tmp_path / "c"
    argv = ["campaign", "--trials", "1", "--seed", "3", "--planners", "tigris,rig-tree", "--sim-limit", "40",
            "--out", str(out)]
    code = main(argv)
    said = capsys.readouterr()
    assert code == 0 and "2 flight(s) now, 0 already done" in said.out and "calibrated: " in said.err
    calibration = json.loads((out / "campaign.json").read_text())["calibration"]
    assert calibration["iterations"]["tigris"] == 50 and calibration["iterations"]["rig-tree"] > 50  # a cheaper iteration
    assert main(argv) == 0
    said = capsys.readouterr()
    assert "0 flight(s) now, 2 already done" in said.out and "calibrat" not in said.err
    with open(out / "trials.csv", newline="") as f:
        rows = {r["planner"]: r for r in csv.DictReader(f)}
    assert set(rows) == {"tigris", "rig-tree"}
    for r in rows.values():
        assert r["seed"] == "3" and r["targets"] == "1"
        assert 300.0 < float(r["flown_m"]) < 1200.0  # 40 s at 20 m/s, less the climb-out
        assert float(r["sim_s"]) >= 40.0 and int(r["frames"]) > 0
        assert 0.0 <= float(r["prior_mass_seen"]) < 0.5
    assert rows["tigris"]["prior_mass_seen"] != rows["rig-tree"]["prior_mass_seen"]  # two different tracks
    assert "1 paired trials" in (out / "table.md").read_text() and (out / "found.png").exists()

    def recording_fly(mission, task):
        result = lockstep_fly(mission, task)
        targets[task.planner] = np.asarray(result.targets_en_m)
        return result

    cfg = CampaignConfig(("tigris-once", "rig-tree"), 1, 3, tmp_path / "d", DEFAULT_MISSION.read_text(),
                         str(DEFAULT_MISSION), sim_limit_s=5.0)
    run_campaign(cfg, fly=recording_fly, show_progress=False)
    assert targets["tigris-once"].shape == (1, 2)
    np.testing.assert_array_equal(targets["tigris-once"], targets["rig-tree"])  # paired: the same hidden target
