"""The settings' `team:` section: every bad value named by its key; the band must lie inside the mission's."""

from __future__ import annotations

import pytest

from tigris_companion.errors import ConfigError
from tigris_companion.service.settings import check_against_mission, parse_settings

BASE = "link: {url: 'udpout:127.0.0.1:9', autopilot: ardupilot}\nmission_file: m.yaml\ndata_dir: runs\n"


def _team(text: str):
    return parse_settings(BASE + "team:\n" + text)


def test_a_team_section_is_read_with_its_defaults():
    s = _team("  aircraft_id: a1\n  peers: ['10.0.0.2:14700', '10.0.0.3:14700']\n")
    assert s.team.peer_addresses() == [("10.0.0.2", 14700), ("10.0.0.3", 14700)]
    assert s.team.plan_looks_s == 180.0 and s.team.separation.rule().vertical_m == 30.0 and s.team.key() is None
    assert parse_settings(BASE).team is None  # alone


@pytest.mark.parametrize("text, key", [
    ("  aircraft_id: a1\n  peers: ['10.0.0.2']\n", "team.peers[0]"),  # no port
    ("  aircraft_id: a1\n  peers: ['pilot.local:14700']\n", "team.peers[0]"),  # not an IPv4 literal
    ("  aircraft_id: 'a 1'\n  peers: ['10.0.0.2:14700']\n", "team.aircraft_id"),
    ("  aircraft_id: a1\n  peers: []\n", "team.peers"),
    ("  aircraft_id: a1\n  peers: ['10.0.0.2:14700']\n  url: 'tcp:0.0.0.0:1'\n", "team.url"),
    ("  aircraft_id: a1\n  peers: ['10.0.0.2:14700']\n  separation: {vertical_m: -1}\n", "team.separation.vertical_m"),
    ("  aircraft_id: a1\n  peers: ['10.0.0.2:14700']\n  colour: red\n", "team.colour"),
])
def test_bad_team_settings_are_named(text, key):
    with pytest.raises(ConfigError) as err:
        _team(text)
    assert key in str(err.value), str(err.value)


def test_the_band_must_lie_inside_the_missions(default_mission):
    s = _team("  aircraft_id: a1\n  peers: ['10.0.0.2:14700']\n  altitude_agl_m: {min_m: 90, max_m: 120}\n"
              "replanning: {planning_time_s: 1}\n")
    with pytest.raises(ConfigError, match="team.altitude_agl_m"):
        check_against_mission(s, default_mission, "s.yaml")
