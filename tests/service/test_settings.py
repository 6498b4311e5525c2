"""The service settings file: every problem at once, with key path, line and bad value."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from tigris_companion.config import load_mission
from tigris_companion.errors import ConfigError, ExitCode
from tigris_companion.service.settings import (
    area_margin_m,
    check_against_mission,
    load_settings,
    parse_settings,
    safety_band_m,
)

REPO = Path(__file__).resolve().parents[2]
MINIMAL = "link:\n  url: udpin:127.0.0.1:14551\nmission_file: m.yaml\ndata_dir: runs\n"


def problems(text: str, **kw) -> dict[str, tuple[int | None, str]]:
    with pytest.raises(ConfigError) as info:
        parse_settings(textwrap.dedent(text), "s.yaml", **kw)
    assert info.value.exit_code == ExitCode.CONFIG
    return {p.path: (p.line, p.message) for p in info.value.problems}


@pytest.mark.parametrize("name", ["companion.yaml", "companion-sitl.yaml"])
def test_deploy_examples_load_and_fit_the_mission(name, default_mission):
    s = load_settings(REPO / "deploy" / name)
    assert Path(s.mission_file) == (REPO / "mission" / "default.yaml").resolve()
    mission = load_mission(s.mission_file)
    check_against_mission(s, mission, name)
    lo, hi = safety_band_m(s, mission)
    assert lo <= mission.vehicle.altitude_agl_m.min_m <= mission.vehicle.altitude_agl_m.max_m <= hi
    assert s.observation_address == ("127.0.0.1", 14600)


def test_defaults_fill_every_section():
    s = parse_settings(MINIMAL)
    assert s.link.own_component_id == 191
    assert s.link.autopilot == "auto"
    assert s.observations.max_pose_gap_s == 0.5
    assert s.observations.url == "udp:127.0.0.1:14600"
    assert s.replanning.planner == "tigris"
    assert s.control.end_action == "loiter"
    assert s.shutdown.graceful_timeout_s == 10.0
    assert s.link.mission_timeouts.protocol().item_s == 0.25
    assert s.link.command_timeouts.protocol().retries == 5


def test_every_problem_at_once_with_line_and_value():
    found = problems("""\
        link:
          url: bogus:1:2
          own_component_id: 300
          autopilot: betaflight
        mission_file: m.yaml
        data_dir: runs
        observations:
          url: tcp:127.0.0.1:14600
          max_pose_gap_s: -1
          colour: red
        replanning:
          planner: astar
          period_s: "60"
        control:
          end_action: land
        """)
    assert found["link.own_component_id"][0] == 3 and "300" in found["link.own_component_id"][1]
    assert found["link.autopilot"][0] == 4 and "betaflight" in found["link.autopilot"][1]
    assert found["observations.max_pose_gap_s"][0] == 9 and "-1" in found["observations.max_pose_gap_s"][1]
    assert found["observations.colour"] == (10, "unknown key")
    assert found["replanning.planner"][0] == 12 and "astar" in found["replanning.planner"][1]
    assert found["replanning.period_s"][0] == 13 and "'60'" in found["replanning.period_s"][1]  # strict: no strings for numbers
    assert found["control.end_action"][0] == 15


def test_semantic_problems_after_the_types_are_right(tmp_path):
    (tmp_path / "real.yaml").write_text("x")
    found = problems("""\
        link:
          url: bogus:1:2
        mission_file: missing.yaml
        data_dir: runs
        observations:
          url: tcp:127.0.0.1:14600
        replanning:
          period_s: 5
          min_interval_s: 10
        """, base_dir=tmp_path)
    assert found["link.url"][0] == 2 and "bogus:1:2" in found["link.url"][1]
    assert found["observations.url"][0] == 6 and "udp:HOST:PORT" in found["observations.url"][1]
    assert found["replanning.period_s"][0] == 8
    assert found["mission_file"][0] == 3 and "missing.yaml" in found["mission_file"][1]


def test_missing_required_keys_and_duplicates():
    found = problems("link:\n  autopilot: px4\n  autopilot: ardupilot\n")
    assert found["link.url"][1] == "Field required"
    assert "mission_file" in found and "data_dir" in found
    assert found["link.autopilot"] == (3, "duplicate key")


def test_same_component_as_the_autopilot_is_refused():
    found = problems(MINIMAL.replace("url:", "own_component_id: 1\n  url:"))
    assert "own_component_id equals autopilot_component_id" in found["link"][1]


def test_not_a_mapping_and_not_yaml():
    assert "(top level)" in problems("- a\n- b\n")
    assert problems("link: [\n")["(file)"][1].startswith("not valid YAML")


def test_relative_paths_resolve_against_the_settings_file(tmp_path):
    (tmp_path / "conf").mkdir()
    (tmp_path / "conf" / "m.yaml").write_text("name: x\n")
    (tmp_path / "conf" / "s.yaml").write_text(MINIMAL)
    s = load_settings(tmp_path / "conf" / "s.yaml")
    assert s.mission_path == tmp_path / "conf" / "m.yaml"
    assert s.data_path == tmp_path / "conf" / "runs"


def test_unreadable_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_settings(tmp_path / "nope.yaml")


def test_limits_override_and_cross_check(default_mission):
    s = parse_settings(MINIMAL + "limits:\n  altitude_agl_m: {min_m: 110, max_m: 140}\n  area_margin_m: 20\n")
    assert safety_band_m(s, default_mission) == (110.0, 140.0)
    assert area_margin_m(s, default_mission) == 20.0
    with pytest.raises(ConfigError, match="does not contain the mission's planning band"):
        check_against_mission(s, default_mission, "s.yaml")
    plain = parse_settings(MINIMAL)
    assert area_margin_m(plain, default_mission) == default_mission.area.margin_m
    bad = problems(MINIMAL + "limits:\n  altitude_agl_m: {min_m: 150, max_m: 100}\n")
    assert "above max_m" in bad["limits.altitude_agl_m"][1]


def _serve_settings(tmp_path, link_url: str, obs_url: str) -> Path:
    from tigris_companion.config import DEFAULT_MISSION

    path = tmp_path / "companion.yaml"
    path.write_text(f"link: {{url: '{link_url}'}}\nmission_file: {DEFAULT_MISSION}\ndata_dir: data\n"
                    f"observations: {{url: '{obs_url}'}}\n")
    return path


def test_settings_that_cannot_be_honoured_stop_serve_with_exit_2_before_anything_opens(tmp_path, capsys):
    """A tcp: host that does not resolve (.invalid never does, RFC 2606), an observation port in use,
    an address that is not this machine's: every one named, exit code 2, no traceback."""
    import socket

    from tigris_companion.cli import main

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        code = main(["serve", "--config", str(_serve_settings(tmp_path, "tcp:no-such-host.invalid:5760", f"udp:127.0.0.1:{port}"))])
    err = capsys.readouterr().err
    assert code == ExitCode.USAGE == 2
    assert "link.url: host 'no-such-host.invalid' does not resolve" in err
    assert f"observations.url: cannot listen on 127.0.0.1:{port}: Address already in use" in err
    assert "Traceback" not in err and not (tmp_path / "data").exists()

    code = main(["serve", "--config", str(_serve_settings(tmp_path, "udpin:127.0.0.1:0", "udp:192.0.2.1:14600"))])
    assert code == 2 and "cannot listen on 192.0.2.1:14600: Cannot assign requested address" in capsys.readouterr().err


def test_the_next_stretch_is_written_before_the_horizon_is_flown():
    found = problems("""\
        link:
          url: udpin:0.0.0.0:14550
        mission_file: m.yaml
        data_dir: runs
        uplink:
          horizon_m: 1000
          extend_at_m: 1500
        """)
    assert found["uplink"][0] == 6 and "must be below horizon_m" in found["uplink"][1]
