"""Equal compute: the calibration finds the iterations that cost TIGRIS's CPU, and a campaign records it."""

from __future__ import annotations

import json

import pytest

from tigris_companion.closed_loop.calibration import Calibration, calibrate
from tigris_companion.closed_loop.campaign import CampaignConfig


def _cost(per_iteration_s: dict[str, float], exponent: float = 1.3):
    """A plan's CPU as a power of its iterations, each planner its own factor (a tree search's iteration
    costs more as the tree grows: the exponent above one)."""
    def cost(problem, planner, iterations):
        return per_iteration_s[planner] * iterations**exponent
    return cost


def test_the_calibration_gives_each_tree_search_tigris_s_cpu(default_mission):
    cost = _cost({"tigris": 0.02, "rig-tree": 0.009})
    found = calibrate(default_mission, ("tigris", "survey", "rig-tree", "tigris-once"), 50, cost=cost)
    assert set(found.iterations) == {"tigris", "rig-tree"}  # the survey has no iterations
    assert found.iterations["tigris"] == 50
    assert found.iterations["rig-tree"] == pytest.approx(50 * (0.02 / 0.009) ** (1 / 1.3), rel=0.03)
    assert found.cpu_s["rig-tree"] == pytest.approx(found.cpu_s["tigris"], rel=0.05)
    assert Calibration.from_json(json.loads(json.dumps(found.to_json()))) == \
        Calibration(found.iterations, {k: round(v, 4) for k, v in found.cpu_s.items()})


def test_a_calibrated_campaign_plans_each_planner_at_its_own_rate(tmp_path):
    cal = Calibration({"tigris": 50, "rig-tree": 120}, {"tigris": 1.2, "rig-tree": 1.2})
    cfg = CampaignConfig(("tigris", "rig-tree", "survey", "rig-tree-once"), 1, 0, tmp_path, "x", calibration=cal)
    assert cfg.rate("tigris") == 25.0 and cfg.rate("rig-tree") == 60.0 and cfg.rate("rig-tree-once") == 60.0
    assert cfg.rate("survey") == cfg.iterations_per_s
    manifest = cfg.manifest()
    assert manifest["compute"] == "equal-cpu" and manifest["calibration"]["iterations"]["rig-tree"] == 120
    assert CampaignConfig(("tigris",), 1, 0, tmp_path, "x").manifest()["compute"] == "equal-iterations"
