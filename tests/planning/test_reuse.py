"""Tree reuse between replans: the old tree re-rooted at a start on its best path."""

from __future__ import annotations

import numpy as np
import pytest

from tigris_companion.geometry import arc_length_m
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.problem import Problem
from tigris_companion.planning.reuse import locate_on_path, reroot
from tigris_companion.planning.tigris import TreeSearch


@pytest.fixture(scope="module")
def grown(default_mission):
    problem = Problem.from_mission(default_mission)
    search = TreeSearch(problem, informed=True, edge_reward=True, rng=np.random.default_rng(4))
    result = search.run(PlanningLimit(iterations=6))
    return default_mission, problem, result


def test_reroot_keeps_the_reachable_subtree_with_shifted_costs(grown):
    mission, problem, result = grown
    old, best = result.tree, result.best_node
    path = old.dense_path(best)
    s = arc_length_m(path)
    k = int(np.searchsorted(s, 700.0))  # fly 700 m of the old plan, then replan from there
    start = path[k]
    new_problem = Problem.from_mission(mission, start=start, belief=problem.belief, budget_m=problem.budget_m - s[k])
    tree, kept = reroot(old, best, new_problem, edge_reward=True)
    assert kept > 0 and tree.size == kept + 1
    np.testing.assert_allclose(tree.pose[0], start)
    # The old best path's end is still in the tree, s[k] metres closer to the root.
    end = old.pose[best]
    hits = np.flatnonzero(np.all(np.isclose(tree.pose[: tree.size], end), axis=1))
    assert len(hits) == 1
    assert tree.cost_m[hits[0]] == pytest.approx(old.cost_m[best] - s[k], abs=1.0)
    assert np.all(tree.cost_m[: tree.size] <= new_problem.budget_m + 1e-6)
    # Rewards only grow along a path (each step adds a non-negative reward).
    assert np.all(tree.reward[1 : tree.size] >= tree.reward[tree.parent[1 : tree.size]] - 1e-9)


def test_a_start_off_the_path_keeps_nothing(grown):
    mission, problem, result = grown
    off = np.array([1000.0, 1000.0, 120.0, 0.0])
    assert locate_on_path(result.tree, result.best_node, off) is None
    tree, kept = reroot(result.tree, result.best_node, Problem.from_mission(mission, start=off), edge_reward=True)
    assert kept == 0 and tree.size == 1


def test_budget_cut_drops_far_nodes(grown):
    mission, problem, result = grown
    old, best = result.tree, result.best_node
    path = old.dense_path(best)
    start = path[int(np.searchsorted(arc_length_m(path), 300.0))]
    short = Problem.from_mission(mission, start=start, belief=problem.belief, budget_m=600.0)
    tree, kept = reroot(old, best, short, edge_reward=True)
    assert np.all(tree.cost_m[: tree.size] <= 600.0 + 1e-6)
    full = Problem.from_mission(mission, start=start, belief=problem.belief, budget_m=problem.budget_m - 300.0)
    assert kept < reroot(old, best, full, edge_reward=True)[1]


def test_in_wind_the_kept_costs_are_air_metres(default_mission):
    """A tree grown in a 10 m/s wind, re-rooted 700 air metres along its best path: the old best end is as many
    air metres closer to the root (to the chords' 1 %), not the ground metres (which differ by up to half)."""
    from tigris_companion.geometry import air_length_m

    wind = (8.0, 6.0)
    problem = Problem.from_mission(default_mission, wind_en_m_s=wind)
    old = TreeSearch(problem, informed=True, edge_reward=True, rng=np.random.default_rng(4)).run(
        PlanningLimit(iterations=6))
    tree_old, best = old.tree, old.best_node
    path = tree_old.dense_path(best)
    air = air_length_m(path, problem.wind_ratio_en)
    k = int(np.searchsorted(air, 700.0))
    assert abs(arc_length_m(path[: k + 1])[-1] - air[k]) > 50.0  # the ground metres would be far off
    new = Problem.from_mission(default_mission, start=path[k], belief=problem.belief,
                               budget_m=problem.budget_m - air[k], wind_en_m_s=wind)
    tree, kept = reroot(tree_old, best, new, edge_reward=True)
    hits = np.flatnonzero(np.all(np.isclose(tree.pose[: tree.size], tree_old.pose[best]), axis=1))
    assert kept > 0 and len(hits) == 1
    assert tree.cost_m[hits[0]] == pytest.approx(tree_old.cost_m[best] - air[k], rel=0.01)
