"""Every planner's path: within budget, continuous, never tighter than the turn radius, reproducible."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tigris_companion.belief.reward import RewardWeights, optimistic_look
from tigris_companion.geometry import arc_length_m
from tigris_companion.planning.evaluate import pieces
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import PLANNERS, min_turn_radius_m, run_planner
from tigris_companion.planning.problem import Problem
from tigris_companion.planning.tree import Tree


def _check_path(problem: Problem, poses: np.ndarray):
    assert len(poses) > 2
    np.testing.assert_allclose(poses[0], problem.start, atol=1e-9)
    length = arc_length_m(poses)[-1]
    assert length <= problem.budget_m + 1e-6
    steps = np.hypot(np.diff(poses[:, 0]), np.diff(poses[:, 1]))
    assert steps.max() <= problem.spacing_m + 1e-6  # continuous: no jumps between dense poses
    # Consecutive poses are joined by a forward curve: each step's direction is near the mean heading.
    heading = np.arctan2(np.diff(poses[:, 1]), np.diff(poses[:, 0]))
    mean_yaw = np.angle(np.exp(1j * poses[:-1, 3]) + np.exp(1j * poses[1:, 3]))
    moving = steps > 1e-6
    assert np.max(np.abs(np.angle(np.exp(1j * (heading - mean_yaw)))[moving])) < 0.05
    assert min_turn_radius_m(poses) >= problem.mission.vehicle.min_turn_radius_m * (1 - 1e-3)
    lo, hi = problem.altitude_band_m
    assert poses[:, 2].min() >= lo - 1e-9 and poses[:, 2].max() <= hi + 1e-9


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**31 - 1), planner=st.sampled_from(("tigris", "rig-tree")))
def test_tree_planners_make_feasible_paths(problem, seed, planner):
    plan = run_planner(problem, planner, seed=seed, limit=PlanningLimit(iterations=4))
    _check_path(problem, plan.poses_enu)
    assert plan.reward >= 0 and plan.tree_size > 1


def test_lawnmower_makes_a_feasible_path(problem):
    plan = run_planner(problem, "lawnmower", seed=0)
    _check_path(problem, plan.poses_enu)
    assert plan.length_m == pytest.approx(problem.budget_m, rel=1e-3)  # it flies the whole budget


def test_iterations_with_a_seed_reproduce_bit_for_bit(problem):
    a = run_planner(problem, "tigris", seed=7, limit=PlanningLimit(iterations=5))
    b = run_planner(problem, "tigris", seed=7, limit=PlanningLimit(iterations=5))
    c = run_planner(problem, "tigris", seed=8, limit=PlanningLimit(iterations=5))
    assert np.array_equal(a.poses_enu, b.poses_enu) and a.reward == b.reward and a.tree_size == b.tree_size
    assert not np.array_equal(a.poses_enu, c.poses_enu)


def test_short_budget_is_respected(default_mission):
    problem = Problem.from_mission(default_mission, budget_m=700.0)
    for planner in PLANNERS:
        plan = run_planner(problem, planner, seed=1, limit=PlanningLimit(iterations=3))
        assert plan.length_m <= 700.0 + 1e-6, planner


def reward_with_a_dense_belief(problem: Problem, edges: list[np.ndarray], edge_reward: bool) -> float:
    """The reward of flying `edges` one after the other, recomputed without the tree or the compiled look.

    One dense belief array updated in flight order, and the numpy look (`Problem.look`), on the
    cells `Coverage` gives: the first pose's frame, then each edge's sweep (when `edge_reward`;
    the end frame's cells excluded) and its end frame. The tree instead reads path beliefs from
    its per-node updates and looks with `reward.look_kernel`.
    """
    belief = problem.belief.prob.ravel().astype(float).copy()
    coverage = problem.coverage

    def look(seen) -> float:
        after, reward = problem.look(belief[seen.cells], seen)
        belief[seen.cells] = after
        return reward

    total = look(coverage.frame(edges[0][0]))
    for edge in edges:
        if edge_reward:
            total += look(coverage.edge(edge))
        total += look(coverage.frame(edge[-1]))
    return total


@pytest.mark.parametrize("planner", ["tigris", "rig-tree"])
def test_tree_reward_equals_a_dense_belief_recomputation_on_its_own_edges(problem, planner):
    """The best node's cumulative reward, recomputed along its own edges outside the tree."""
    plan = run_planner(problem, planner, seed=3, limit=PlanningLimit(iterations=5))  # 5: both best paths have several edges
    tree = plan.search.tree
    edges = [tree.edges[k] for k in tree.path_nodes(plan.search.best_node)[1:]]
    assert len(edges) >= 2
    reference = reward_with_a_dense_belief(problem, edges, edge_reward=planner == "tigris")
    assert plan.internal_reward == pytest.approx(reference, rel=1e-9)


def test_revisiting_gives_less(problem):
    """Path-dependent reward: flying the same edge twice earns less the second time."""
    start = problem.start
    edge = problem.dubins.sample(start, start + np.array([400 * math.cos(start[3]), 400 * math.sin(start[3]), 0, 0]), 10.0)
    tree = Tree(problem)
    k = tree.add_edge(0, edge, 400.0, edge_reward=True)
    r1 = tree.reward[k]
    r2 = tree.score_edge(k, edge, edge_reward=True).reward
    assert 0 < r2 - r1 < r1 - tree.reward[0]


def test_pieces_cut_at_fixed_length():
    poses = np.column_stack([np.arange(0, 1001, 10.0), np.zeros(101), np.full(101, 100.0), np.zeros(101)])
    parts = pieces(poses, 300.0)
    assert [len(p) for p in parts] == [31, 31, 31, 11]
    assert all(np.array_equal(a[-1], b[0]) for a, b in zip(parts[:-1], parts[1:]))


def test_tigris_beats_baselines_on_the_default_mission(problem):
    """A deterministic check at a fixed iteration budget (the timed comparison is a benchmark)."""
    tigris = run_planner(problem, "tigris", seed=0, limit=PlanningLimit(iterations=25))
    lawnmower = run_planner(problem, "lawnmower", seed=0)
    assert tigris.reward > lawnmower.reward
    # the piece evaluator's figure, recomputed outside the tree on the same pieces
    cut = pieces(tigris.poses_enu, problem.mission.eval_piece_m)
    assert tigris.reward == pytest.approx(reward_with_a_dense_belief(problem, cut, edge_reward=True), rel=1e-9)


@given(p=st.floats(0, 1), tpr=st.floats(0.5, 1), rp=st.floats(0, 10), rn=st.floats(0, 10))
def test_rewards_are_never_negative(p, tpr, rp, rn):
    after, reward = optimistic_look(np.array([p]), np.array([tpr]), RewardWeights(rp, rn))
    assert reward[0] >= 0 and 0 <= after[0] <= 1
