"""`terrain:` in a mission file: the DEM is read with the mission (relative to the file), its ground
reaches the upload's safety limits, and a bad DEM is a config error naming terrain.dem, its line and
the file, with an exit code and nothing planned."""

from __future__ import annotations

import numpy as np
import pytest

from tests.terrain.dems import write_hgt
from tigris_companion.autopilot.safety import limits_for_mission
from tigris_companion.cli import main
from tigris_companion.config import DEFAULT_MISSION, load_mission
from tigris_companion.errors import ConfigError, ExitCode


def _mission_file(folder, dem: str, clearance: str = "") -> tuple:
    text = DEFAULT_MISSION.read_text() + f"\nterrain:\n  dem: {dem}\n  step_m: 60\n" + clearance
    path = folder / "hills.yaml"
    path.write_text(text)
    return path, text.splitlines().index(f"  dem: {dem}") + 1


def test_a_missions_dem_is_read_beside_it_and_reaches_the_safety_limits(tmp_path):
    write_hgt(tmp_path, 39, -75, lambda lat, lon: 20.0 + 0 * lat)
    path, _ = _mission_file(tmp_path, "N39W075.hgt", "safety:\n  min_clearance_m: 80\n")
    mission = load_mission(path)
    ground = mission.ground
    assert ground is not None and ground.source == str(tmp_path / "N39W075.hgt")
    assert np.nanmax(np.abs(ground.heights_amsl_m - 20.0)) == 0.0
    limits = limits_for_mission(mission)
    assert limits.ground is ground and limits.min_clearance_m == 80.0
    assert load_mission(DEFAULT_MISSION).ground is None  # flat ground: no DEM, no clearance check


def test_a_missing_dem_is_a_config_error_at_its_line(tmp_path):
    path, line = _mission_file(tmp_path, "N40W075.hgt")
    with pytest.raises(ConfigError) as info:
        load_mission(path)
    (problem,) = info.value.problems
    assert (problem.path, problem.line) == ("terrain.dem", line)
    assert str(tmp_path / "N40W075.hgt") in problem.message and "cannot read the DEM" in problem.message


def test_plan_refuses_a_mission_whose_dem_misses_the_area(tmp_path, capsys):
    write_hgt(tmp_path, 39, -76, lambda lat, lon: 20.0 + 0 * lat)
    path, _ = _mission_file(tmp_path, "N39W076.hgt")
    out = tmp_path / "plan.json"
    assert main(["plan", str(path), "--planning-iterations", "1", "--out", str(out)]) == ExitCode.CONFIG
    err = capsys.readouterr().err
    assert "terrain.dem" in err and "does not cover the search area plus 500 m" in err and "Traceback" not in err
    assert not out.exists()
