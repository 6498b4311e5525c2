"""`planner.near_loop`: Algorithm 1's Near loop as written (paper) and the project's earlier shortcut (fast)."""

from __future__ import annotations

import numpy as np
import pytest

from tigris_companion.config import DEFAULT_MISSION, parse_mission
from tigris_companion.errors import ConfigError
from tigris_companion.planning import dubins_closed_form
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.problem import Problem
from tigris_companion.planning.tigris import MIN_STEP_M, TreeSearch


class _Spy(TreeSearch):
    """Records each call of the extension step: (from ids, goal), and the tree state before it."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.calls: list[tuple[np.ndarray, np.ndarray, int]] = []

    def _extend_from(self, from_ids, goal):
        self.calls.append((np.array(from_ids), np.array(goal), self.tree.size))
        return super()._extend_from(from_ids, goal)


def test_paper_runs_the_near_loop_whenever_the_feasible_point_differs_from_the_nearest(problem):
    """Algorithm 1, lines 6-10 (paper's LaTeX): x_feas <- Steer(x_samp, n_nearest); if x_feas != n_nearest,
    every open node within the near radius of x_feas (n_nearest among them) extends towards x_feas."""
    search = _Spy(problem, informed=True, edge_reward=True, rng=np.random.default_rng(5), near_loop="paper")
    search.run(PlanningLimit(iterations=40))
    assert len(search.calls) >= 35  # one call per iteration, bar those where Steer gives nothing
    tree = search.tree
    for from_ids, goal, size in search.calls:
        open_ids = [k for k in range(size) if not tree.closed[k]]
        within = [k for k in open_ids if np.linalg.norm(tree.pose[k, :3] - goal[:3]) <= problem.mission.planner.near_radius_m]
        np.testing.assert_array_equal(from_ids, within)
        # the goal is the end of the nearest node's extension, which is one of the near nodes
        ends = []
        for k in from_ids:
            remaining = problem.budget_m - tree.cost_m[k]
            edge, _ = dubins_closed_form.steer(tree.pose[k], goal, min(500.0, remaining), problem.spacing_m,
                                               problem.dubins.turn_radius_m, problem.dubins.max_climb_slope, MIN_STEP_M)
            ends.append(len(edge) > 0 and np.allclose(edge[-1], goal))
        assert any(ends)


def test_fast_extends_from_the_nearest_node_alone_first(problem):
    search = _Spy(problem, informed=True, edge_reward=True, rng=np.random.default_rng(5), near_loop="fast")
    search.run(PlanningLimit(iterations=40))
    firsts = [c for c in search.calls if len(c[0]) == 1]
    assert len(firsts) >= 40  # every iteration starts with the nearest node alone
    near_loops = len(search.calls) - len(firsts)
    assert near_loops < 40  # and the Near loop is skipped in some


def test_the_mission_picks_the_near_loop_and_a_bad_value_names_the_key():
    base = DEFAULT_MISSION.read_text()
    assert parse_mission(base, "m.yaml").planner.near_loop == "paper"
    fast = parse_mission(base.replace("planner:\n", "planner:\n  near_loop: fast\n"), "m.yaml")
    assert TreeSearch(Problem.from_mission(fast), True, True, np.random.default_rng(0)).near_loop == "fast"
    with pytest.raises(ConfigError) as info:
        parse_mission(base.replace("planner:\n", "planner:\n  near_loop: quick\n"), "m.yaml")
    assert any("near_loop" in str(p) for p in info.value.problems)
