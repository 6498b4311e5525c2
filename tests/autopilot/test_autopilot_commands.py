"""The `mission`, `upload` and `status` commands, in-process, against the independent test vehicle."""

from __future__ import annotations

import json

import pytest

from tigris_companion.autopilot.export import parse_wpl
from tigris_companion.cli import main
from tigris_companion.errors import ExitCode
from tigris_companion.testing.fake_vehicle import FakeVehicle, Faults
from tigris_companion.testing.plan_builders import plan_dict, write_plan_and_mission


@pytest.fixture
def plan_file(tmp_path):
    return write_plan_and_mission(tmp_path, plan_dict())


@pytest.fixture
def unsafe_plan_file(tmp_path):
    # the operator's mission file says 150-200 m; the path flies at 120 m
    return write_plan_and_mission(tmp_path, plan_dict(), name="unsafe.json", alt_band=(150.0, 200.0))


def test_mission_writes_qgc_plan_and_wpl(plan_file, tmp_path, capsys):
    assert main(["mission", str(plan_file), "--out", str(tmp_path / "m.plan")]) == 0
    doc = json.loads((tmp_path / "m.plan").read_text())
    assert doc["fileType"] == "Plan" and doc["mission"]["items"][0]["command"] == 178
    assert main(["mission", str(plan_file), "--out", str(tmp_path / "m.waypoints"), "--autopilot", "px4"]) == 0
    items = parse_wpl((tmp_path / "m.waypoints").read_text())
    assert items[0].seq == 0 and items[1].command == 178 and items[-1].command == 17
    assert "safety checks passed" in capsys.readouterr().out


def test_mission_usage_config_and_safety_errors(plan_file, unsafe_plan_file, tmp_path, capsys):
    assert main(["mission", str(plan_file), "--out", str(tmp_path / "m.kml")]) == ExitCode.USAGE
    assert main(["mission", str(tmp_path / "missing.json"), "--out", str(tmp_path / "m.plan")]) == ExitCode.CONFIG
    assert main(["mission", str(unsafe_plan_file), "--out", str(tmp_path / "u.plan")]) == ExitCode.SAFETY
    assert not (tmp_path / "u.plan").exists()
    err = capsys.readouterr().err
    assert "outside the band [150, 200]" in err and "Traceback" not in err


def test_upload_names_every_field_a_wrong_storage_rule_changed(plan_file, capsys):
    """A vehicle that keeps every field as sent is not ArduPilot: AP_Mission.cpp
    mission_cmd_to_mavlink_int returns DO_CHANGE_SPEED with frame 0 and x = y = z = 0 and every
    located item with its non-INT frame; `upload` prints each differing field of each item."""
    with FakeVehicle(profile="ardupilot", faults=Faults(store_as_sent=True)) as vehicle:
        code = main(["upload", str(plan_file), "--connect", vehicle.url, "--set-auto", "--timeout-s", "30"])
        assert vehicle.custom_mode != 10, "no AUTO on an unverified mission"
    captured = capsys.readouterr()
    assert code == ExitCode.MISSION
    lines = [line.strip() for line in captured.err.splitlines()]
    n_items = sum(1 for line in captured.out.splitlines() if line.startswith("upload: sending"))
    assert n_items == 1
    assert "seq 1: frame is 2, expected 0 (sent 2)" in lines  # the ArduPlane 4.7 report, now complete
    flown = [line for line in lines if line.startswith("seq ") and ": frame is 6, expected 3" in line]
    assert len(flown) == 9  # all 8 waypoints and the loiter, not only the first difference
    assert any("differs from what ardupilot stores, 10 field(s)" in line for line in lines)


@pytest.mark.parametrize("profile", ["ardupilot", "px4"])
def test_upload_prints_stages_and_flies_auto(plan_file, profile, capsys):
    with FakeVehicle(profile=profile) as vehicle:
        code = main(["upload", str(plan_file), "--connect", vehicle.url, "--set-auto", "--timeout-s", "30"])
        out = capsys.readouterr().out
        assert code == 0, out
        assert vehicle.uploads_accepted == 1
        assert vehicle.custom_mode == (10 if profile == "ardupilot" else (4 << 16) | (4 << 24))
    for stage in ("link: HEARTBEAT", "home:", "safety:", "upload: MAV_MISSION_ACCEPTED", "verify:", "set current:",
                  "mode: AUTO", "done: the vehicle holds the new mission"):
        assert stage in out, stage


def test_upload_refuses_unsafe_mission_before_anything_is_sent(unsafe_plan_file, capsys):
    with FakeVehicle(profile="ardupilot") as vehicle:
        assert main(["upload", str(unsafe_plan_file), "--connect", vehicle.url]) == ExitCode.SAFETY
        assert "MISSION_COUNT" not in vehicle.received
    assert "nothing sent" in capsys.readouterr().err


def test_upload_denied_exits_mission_and_says_old_mission_kept(plan_file, capsys):
    with FakeVehicle(profile="ardupilot", faults=Faults(deny_upload=True)) as vehicle:
        assert main(["upload", str(plan_file), "--connect", vehicle.url]) == ExitCode.MISSION
    err = capsys.readouterr().err
    assert "MAV_MISSION_DENIED" in err and "previous mission" in err


def test_no_vehicle_is_a_link_error(plan_file, capsys):
    code = main(["upload", str(plan_file), "--connect", "udpout:127.0.0.1:9", "--heartbeat-timeout-s", "0.3"])
    assert code == ExitCode.LINK
    assert "no HEARTBEAT" in capsys.readouterr().err


def test_status_once_shows_the_vehicle(capsys):
    with FakeVehicle(profile="ardupilot") as vehicle:
        assert main(["status", "--connect", vehicle.url, "--once", "--gather-s", "0.6"]) == 0
    out = capsys.readouterr().out
    assert "ardupilot  mode RTL" in out and "ARMED" in out
    assert "airspeed 20.0 m/s" in out and "47.3977420" in out


def test_status_live_view_redraws_until_the_duration(capsys):
    with FakeVehicle(profile="px4") as vehicle:
        assert main(["status", "--connect", vehicle.url, "--duration-s", "1.2", "--refresh-hz", "4"]) == 0
    out = capsys.readouterr().out
    screens = out.count("tigris-companion status")
    assert screens >= 3  # redrawn at 4 Hz for 1.2 s (not a terminal: screens are appended)
    assert "px4  mode" in out and "link ok" in out


def test_refused_mode_change_says_the_mission_is_in_place(plan_file, capsys):
    with FakeVehicle(profile="ardupilot", faults=Faults(deny_mode=True)) as vehicle:
        assert main(["upload", str(plan_file), "--connect", vehicle.url, "--set-auto"]) == ExitCode.MISSION
        assert vehicle.uploads_accepted == 1 and vehicle.custom_mode == 11
    captured = capsys.readouterr()
    assert "verify:" in captured.out
    assert "MAV_RESULT_DENIED" in captured.err and "holds the new, verified mission" in captured.err
