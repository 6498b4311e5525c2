"""One planner registry (planning/planners.py) for run_planner, the benchmarks and the settings."""

from __future__ import annotations

import numpy as np
import pytest

from tigris_companion.bench import iros2022
from tigris_companion.errors import ConfigError
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import COVERAGE_PATHS, run_planner
from tigris_companion.planning.planners import COVERAGE_PATTERNS, PLANNERS, SEARCH_FLAGS, TREE_SEARCHES
from tigris_companion.planning.problem import Problem
from tigris_companion.planning.tigris import TreeSearch
from tigris_companion.service.settings import parse_settings

SETTINGS = "link:\n  url: udpin:127.0.0.1:14551\nmission_file: m.yaml\ndata_dir: runs\nreplanning:\n  planner: {}\n"


@pytest.fixture(scope="module")
def scenario_problem() -> Problem:
    return Problem.from_mission(iros2022.scenario(3).mission())


def test_every_name_is_a_tree_search_or_a_coverage_pattern():
    assert set(COVERAGE_PATHS) == set(COVERAGE_PATTERNS)
    assert PLANNERS == ("tigris", "rig-tree", "lawnmower", "survey")
    assert TREE_SEARCHES == {"tigris": (True, True), "rig-tree": (False, False)}
    assert list(SEARCH_FLAGS) == ["rig-tree", "uniform+edge", "informed+node", "tigris"]
    assert SEARCH_FLAGS["uniform+edge"] == (False, True) and SEARCH_FLAGS["informed+node"] == (True, False)


@pytest.mark.parametrize("planner", ["tigris", "rig-tree"])
def test_run_planner_grows_the_tree_its_switches_grow(scenario_problem, planner):
    """run_planner's tree is the one a TreeSearch with the registry's switches grows, and not the other's."""
    plan = run_planner(scenario_problem, planner, seed=1, limit=PlanningLimit(iterations=6))
    trees = {name: TreeSearch(scenario_problem, *flags, np.random.default_rng(1)).run(PlanningLimit(iterations=6)).tree
             for name, flags in TREE_SEARCHES.items()}
    assert plan.tree_size == trees[planner].size
    assert np.array_equal(plan.search.tree.pose[: plan.tree_size], trees[planner].pose[: plan.tree_size])
    other = next(name for name in trees if name != planner)
    assert not (trees[other].size == plan.tree_size
                and np.array_equal(trees[other].pose[: plan.tree_size], plan.search.tree.pose[: plan.tree_size]))


def test_settings_and_run_planner_accept_the_same_names(scenario_problem):
    for name in PLANNERS:
        assert parse_settings(SETTINGS.format(name)).replanning.planner == name
    with pytest.raises(ConfigError):
        parse_settings(SETTINGS.format("uniform+edge"))  # a benchmark half, not a planner to fly
    with pytest.raises(ValueError, match="choose one of tigris, rig-tree, lawnmower, survey"):
        run_planner(scenario_problem, "uniform+edge", seed=0, limit=PlanningLimit(iterations=1))
