"""`mission` / `upload` take their safety limits from the operator's mission file (checked by its hash), not the plan."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

import numpy as np
import pytest

from tigris_companion.autopilot.mavlink_ids import MavCmd
from tigris_companion.autopilot.mission_items import MissionOptions, plan_to_items
from tigris_companion.commands.operator_args import resolve
from tigris_companion.autopilot.plan_file import load_plan, plan_from_dict
from tigris_companion.autopilot.safety import SafetyLimits, violations
from tigris_companion.cli import main
from tigris_companion.errors import ExitCode
from tigris_companion.testing.plan_builders import ORIGIN, plan_dict, straight_arc_poses, write_plan_and_mission


def _edit(path, change) -> None:
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def _export(path, tmp_path, *extra) -> int:
    return main(["mission", str(path), "--out", str(tmp_path / "out.plan"), *extra])


def test_an_honest_plan_exports_with_the_mission_files_limits(tmp_path, capsys):
    assert _export(write_plan_and_mission(tmp_path, plan_dict()), tmp_path) == 0


@pytest.mark.parametrize("what, change", [
    ("enlarged area", lambda d: d["area"].update(polygon_en_m=[[-90e3, -90e3], [90e3, -90e3], [90e3, 90e3], [-90e3, 90e3]])),
    ("band from 0 m", lambda d: d["vehicle"].update(altitude_agl_m={"min": 0.5, "max": 5000.0})),
])
def test_an_edited_plan_cannot_widen_its_own_limits(tmp_path, capsys, what, change):
    """The path is moved 47 km away / down to 1 m; the plan's own area / band are widened to match."""
    path = write_plan_and_mission(tmp_path, plan_dict())

    def edit(d):
        change(d)
        poses = np.array(d["path"]["poses_enu"])
        if what == "enlarged area":
            poses[:, 0] += 47_000.0
        else:
            poses[:, 2] = 1.0
        d["path"]["poses_enu"] = poses.tolist()
        d["path"]["geodetic"] = None

    _edit(path, edit)
    assert _export(path, tmp_path) == ExitCode.SAFETY
    err = capsys.readouterr().err
    assert ("outside the search area" in err) if what == "enlarged area" else ("altitude 1.0 m above ground" in err)


def test_airspeed_and_turn_radius_come_from_the_mission_file(tmp_path, capsys):
    """An airspeed of 1e6 m/s and a turn radius of 0.001 m in the plan are not what is exported."""
    path = write_plan_and_mission(tmp_path, plan_dict())
    _edit(path, lambda d: d["vehicle"].update(airspeed_m_s=1e6, min_turn_radius_m=0.001))
    assert _export(path, tmp_path) == 0
    items = json.loads((tmp_path / "out.plan").read_text())["mission"]["items"]
    speed = next(i for i in items if i["command"] == MavCmd.DO_CHANGE_SPEED)
    assert speed["params"][1] == 20.0  # the mission file's airspeed
    loiter = next(i for i in items if i["command"] == MavCmd.NAV_LOITER_UNLIM)
    assert abs(loiter["params"][2]) >= 100.0  # at least the mission file's turn radius


def test_loiter_radius_below_the_turn_radius_is_refused(tmp_path, capsys):
    path = write_plan_and_mission(tmp_path, plan_dict())
    assert _export(path, tmp_path, "--loiter-radius-m", "40") == ExitCode.SAFETY
    assert "below the vehicle's turn radius 100 m" in capsys.readouterr().err


def test_a_changed_mission_file_is_refused(tmp_path, capsys):
    path = write_plan_and_mission(tmp_path, plan_dict())
    mission = tmp_path / "plan.mission.yaml"
    mission.write_text(mission.read_text().replace("margin_m: 150.0", "margin_m: 5000.0"))
    assert _export(path, tmp_path) == ExitCode.SAFETY
    assert "is not the mission file the plan was made from" in capsys.readouterr().err


def test_a_plan_without_a_mission_hash_is_refused(tmp_path, capsys):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan_dict()))
    assert _export(path, tmp_path) == ExitCode.SAFETY
    assert "records no mission_sha256" in capsys.readouterr().err


def test_the_mission_flag_finds_a_moved_mission_file(tmp_path, capsys):
    path = write_plan_and_mission(tmp_path, plan_dict())
    moved = tmp_path / "elsewhere.yaml"
    (tmp_path / "plan.mission.yaml").rename(moved)
    assert _export(path, tmp_path) == ExitCode.SAFETY
    assert "mission file not found" in capsys.readouterr().err
    assert _export(path, tmp_path, "--mission", str(moved)) == 0


def test_settings_limits_tighten_the_band(tmp_path, capsys):
    path = write_plan_and_mission(tmp_path, plan_dict())
    settings = tmp_path / "companion.yaml"
    settings.write_text("link: {url: 'udpin:0.0.0.0:14550'}\nmission_file: plan.mission.yaml\ndata_dir: data\n"
                        "limits: {max_items: 5}\n")
    assert _export(path, tmp_path, "--settings", str(settings)) == ExitCode.SAFETY
    assert "exceed the autopilot's limit of 5" in capsys.readouterr().err


@pytest.mark.parametrize("margin_m, expected_m", [(None, 150.0), (50.0, 50.0), (1000.0, 150.0)])
def test_the_margin_is_the_mission_files_unless_the_flag_tightens_it(tmp_path, margin_m, expected_m):
    """--margin-m has no default of its own: unset, the mission's area.margin_m (150 m) applies."""
    plan = load_plan(write_plan_and_mission(tmp_path, plan_dict(), margin_m=150.0))
    args = argparse.Namespace(mission=None, settings=None, margin_m=margin_m, max_items=700)
    assert resolve(plan, args).margin_m == expected_m


def test_a_leg_between_two_waypoints_inside_a_concave_area_is_caught():
    """A U-shaped area: both waypoints lie inside the arms, the straight leg crosses the 1000 m-deep notch."""
    u = [[-1500, -1500], [1500, -1500], [1500, 1500], [500, 1500], [500, -500], [-500, -500], [-500, 1500], [-1500, 1500]]
    poses = straight_arc_poses(straight_m=2000.0, turn_rad=0.0, tail_m=0.0, start=(-1000.0, 1000.0))
    plan = replace(plan_from_dict(plan_dict(poses)), polygon_en_m=np.array(u, dtype=float))
    items = plan_to_items(plan, MissionOptions(kind="ardupilot", max_deviation_m=50.0))
    limits = SafetyLimits(polygon_en_m=plan.polygon_en_m, origin=ORIGIN, alt_min_agl_m=60.0, alt_max_agl_m=200.0,
                          margin_m=150.0, skip_seq0=True)
    waypoints = [i for i in items if i.command == MavCmd.NAV_WAYPOINT and i.seq > 0]
    assert len(waypoints) == 2  # one straight chord from one arm to the other
    found = violations(items, limits)
    assert any("the leg from seq" in v and "outside the search area" in v for v in found), found
    worst = max(float(v.split(" lies ")[1].split(" m")[0]) for v in found if "the leg from" in v)
    assert worst == pytest.approx(500.0, abs=2.0)  # the notch is 1000 m wide: its middle is 500 m from either side
