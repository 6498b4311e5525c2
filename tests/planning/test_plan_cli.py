"""`tigris-companion plan`: the plan file and picture, and user mistakes as readable errors."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from tigris_companion.cli import main
from tigris_companion.config import DEFAULT_MISSION
from tigris_companion.errors import ExitCode


def test_plan_writes_json_prior_and_picture(tmp_path, capsys):
    out = tmp_path / "p" / "plan.json"
    png = tmp_path / "plan.png"
    assert main(["plan", "--planning-iterations", "3", "--seed", "5", "--out", str(out), "--plot", str(png)]) == 0
    doc = json.loads(out.read_text())
    assert doc["format"] == "tigris-companion/plan" and doc["planner"] == "tigris" and doc["seed"] == 5
    assert doc["iterations"] == 3 and doc["planning_limit"] == {"time_s": None, "iterations": 3} and doc["tree_size"] > 1
    poses = np.array(doc["path"]["poses_enu"])
    assert poses.shape[1] == 4 and len(doc["path"]["geodetic"]) == len(poses)
    assert np.hypot(*np.diff(poses[:, :2], axis=0).T).max() <= 10.0 + 1e-3
    assert doc["length_m"] <= doc["budget_m"]
    lat, lon, alt = doc["path"]["geodetic"][0]
    assert abs(lat - 39.6865) < 0.001 and abs(lon + 74.6175) < 0.001  # the start, 1.5 km SW of the origin
    assert alt == pytest.approx(doc["origin"]["alt_amsl_m"] + poses[0, 2], abs=1e-3)
    prior = np.load(out.parent / doc["grid"]["prior_file"])
    assert list(prior.shape) == doc["grid"]["shape"] and np.isnan(prior).any()
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    assert "reward" in capsys.readouterr().out


def test_malformed_mission_is_one_readable_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(DEFAULT_MISSION.read_text().replace("airspeed_m_s: 20.0", "airspeed_m_s: fast"))
    proc = subprocess.run([sys.executable, "-m", "tigris_companion.cli", "plan", str(bad), "--out", str(tmp_path / "x.json")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == ExitCode.CONFIG
    assert "Traceback" not in proc.stderr
    assert "vehicle.airspeed_m_s" in proc.stderr and "'fast'" in proc.stderr and str(bad) in proc.stderr
    assert not (tmp_path / "x.json").exists()


def test_bad_arguments_exit_with_usage(capsys):
    with pytest.raises(SystemExit) as info:
        main(["plan", "--start", "1,2,three,4"])
    assert info.value.code == ExitCode.USAGE
    assert "expected east_m,north_m,up_m,yaw_deg" in capsys.readouterr().err


def test_start_outside_altitude_band_is_refused(tmp_path, capsys):
    assert main(["plan", "--planning-iterations", "1", "--start", "0,0,900,0", "--out", str(tmp_path / "p.json")]) == ExitCode.CONFIG
    assert "outside the altitude band" in capsys.readouterr().err
