"""The settings the demo and lock-step flights fly with: objects, never YAML text; `replanning.replan`."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from pydantic import ValidationError

from tigris_companion.errors import ConfigError
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.planners import ARMS, arm_mission, parse_arm
from tigris_companion.service.settings import ReplanSettings, Settings, parse_settings
from tigris_companion.service.sitl_settings import sitl_settings


def _settings(arm: str, monkeypatch) -> Settings:
    def no_yaml(*args, **kw):
        raise AssertionError("settings parsed from YAML text")

    monkeypatch.setattr("tigris_companion.service.settings.parse_yaml_model", no_yaml)
    return sitl_settings(arm, PlanningLimit(2.0, 50), 60.0, "m.yaml", "udpin:127.0.0.1:0", "udp:127.0.0.1:0",
                         Path("runs"))


def test_a_replanning_arm_keeps_every_trigger(monkeypatch):
    r = _settings("tigris", monkeypatch).replanning
    assert (r.planner, r.replan, r.period_s, r.on_detection, r.entropy_drop_bits) == ("tigris", True, 60.0, True, 25.0)
    assert (r.planning_time_s, r.planning_iterations, r.min_interval_s) == (2.0, 50, 20.0)


@pytest.mark.parametrize("arm, planner", [("tigris-once", "tigris"), ("rig-tree-once", "rig-tree"),
                                          ("lawnmower", "lawnmower"), ("survey", "survey")])
def test_planned_once_arms_turn_every_trigger_off(monkeypatch, arm, planner):
    r = _settings(arm, monkeypatch).replanning
    assert (r.planner, r.replan, r.period_s, r.on_detection, r.entropy_drop_bits) == (planner, False, None, False, None)
    assert r.wind_change_m_s is None


def test_arms_come_from_the_planner_registry():
    assert ARMS == ("tigris", "rig-tree", "lawnmower", "survey", "tigris-once", "rig-tree-once", "tigris+find",
                    "rig-tree+find", "tigris+flat", "rig-tree+flat", "lawnmower+flat", "survey+flat", "tigris+calm",
                    "rig-tree+calm")
    assert parse_arm("tigris") == ("tigris", True, None, True, True)
    assert parse_arm("survey") == ("survey", False, None, True, True)
    assert parse_arm("tigris+find") == ("tigris", True, "find_probability", True, True)
    assert parse_arm("survey+flat") == ("survey", False, None, False, True)
    assert parse_arm("tigris+calm") == ("tigris", True, None, True, False)
    for wrong in ("survey-once", "survey+find", "tigris-once+find", "tigris+find+flat", "survey+calm"):
        with pytest.raises(ValueError, match=f"unknown planner '{re.escape(wrong)}'"):
            parse_arm(wrong)


def test_a_calm_arm_plans_as_if_the_air_were_still(monkeypatch):
    """NAME+calm: the planner before issue 28, whatever wind the autopilot reports; a plain arm plans in it."""
    assert _settings("tigris+calm", monkeypatch).replanning.wind == "calm"
    assert _settings("tigris", monkeypatch).replanning.wind == "estimate"


def test_a_flat_arm_flies_the_mission_without_its_terrain(tmp_path):
    """NAME+flat: the service's mission has no terrain (no DEM, no clearance, heights above the origin); the
    mission file's own stays as it was, for the SITL."""
    from tigris_companion.config import load_mission
    from tigris_companion.package_data import MISSION_DIR

    mountain = load_mission(MISSION_DIR / "mountain-creek.yaml")
    flat = arm_mission(mountain, "tigris+flat")
    assert flat.terrain is None and flat.ground is None
    assert mountain.ground is not None and arm_mission(mountain, "tigris") is mountain
    assert flat.vehicle == mountain.vehicle and flat.prior == mountain.prior


def test_a_find_arm_flies_the_mission_with_the_find_objective(default_mission, monkeypatch):
    """The arm changes the reward objective and nothing else; a plain arm flies the mission file's."""
    found = arm_mission(default_mission, "tigris+find")
    assert found.reward.objective == "find_probability" and default_mission.reward.objective == "entropy"
    assert found.model_copy(update={"reward": default_mission.reward}) == default_mission
    assert arm_mission(default_mission, "tigris") is default_mission
    r = _settings("tigris+find", monkeypatch).replanning
    assert (r.planner, r.replan) == ("tigris", True)


def test_plan_once_refuses_a_trigger_beside_it():
    with pytest.raises(ValidationError, match="remove period_s"):
        ReplanSettings(replan=False, period_s=30.0)
    text = "link: {url: 'udpin:127.0.0.1:14551'}\nmission_file: m.yaml\ndata_dir: runs\n" \
           "replanning:\n  replan: false\n  on_detection: true\n"
    with pytest.raises(ConfigError) as info:
        parse_settings(text, "s.yaml")
    [problem] = info.value.problems
    assert (problem.path, problem.line) == ("replanning", 5) and "remove on_detection" in problem.message
    plain = parse_settings(text.replace("  on_detection: true\n", ""), "s.yaml").replanning
    assert (plain.period_s, plain.on_detection, plain.entropy_drop_bits) == (None, False, None)
