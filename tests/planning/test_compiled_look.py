"""The planner's compiled twins agree with the reference numpy code they replace.

reward.look_kernel (one fused loop) against Problem.look (sensor.tpr, Bayes posterior, entropy,
reward.optimistic_look) for the logistic and the table sensor; the find objective's compiled look
against Problem.look's numpy form (reward.find_look), and its chance against the confirmation rule;
the compiled area-margin check against Problem.within_area.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from tigris_companion.belief.coverage import Seen
from tigris_companion.belief.reward import confirm_chance, look_kernel, path_look
from tigris_companion.config import TableSensor
from tigris_companion.planning.problem import Problem
from tigris_companion.planning.tigris import _within_margin
from tigris_companion.planning.tree import Tree


@pytest.fixture(scope="module")
def tree(default_mission):
    return Tree(Problem.from_mission(default_mission))


@pytest.fixture(scope="module", params=["logistic", "table"])
def problem(request, default_mission):
    """The default mission's problem, with its logistic sensor or a table one."""
    if request.param == "logistic":
        return Problem.from_mission(default_mission)
    table = TableSensor(model="table", range_m=[0.0, 150.0, 400.0, 700.0], tpr=[0.97, 0.9, 0.7, 0.55], cutoff_m=650.0)
    return Problem.from_mission(default_mission.model_copy(update={"sensor": table}))


def compiled_look(problem, p, seen):
    return look_kernel(np.ascontiguousarray(p, dtype=float), seen.range_m, problem.look_args)


PROBS = st.one_of(st.sampled_from([0.0, 1.0, 0.5, 0.5 - 1e-12, 1e-12, 1 - 1e-12]), st.floats(0, 1))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(p=arrays(np.float64, st.integers(0, 40), elements=PROBS),
       r=st.lists(st.floats(0, 900), min_size=40, max_size=40))
def test_compiled_look_equals_problem_look(problem, p, r):
    seen = Seen(np.arange(len(p), dtype=np.int64), np.array(r[: len(p)]))
    after_ref, reward_ref = problem.look(p, seen)
    after, reward = compiled_look(problem, p, seen)
    np.testing.assert_allclose(after, after_ref, rtol=1e-12, atol=1e-15)
    assert reward == pytest.approx(reward_ref, rel=1e-9, abs=1e-12)


def test_compiled_look_at_the_cutoff_says_nothing(problem):
    """Beyond the cutoff TPR = 0.5: the posterior is the prior and the reward is zero."""
    p = np.array([0.1, 0.6])
    after, reward = compiled_look(problem, p, Seen(np.arange(2, dtype=np.int64), np.full(2, problem.sensor.cutoff_m + 1)))
    np.testing.assert_allclose(after, p, rtol=1e-12)
    assert reward == pytest.approx(0.0, abs=1e-12)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(pts=arrays(np.float64, (5, 2), elements=st.floats(-3500, 3500)))
def test_compiled_margin_check_equals_within_area(tree, pts):
    problem = tree.problem
    poses = np.column_stack([pts, np.full((5, 2), 100.0)])
    for k in range(1, 6):
        expected = problem.within_area(poses[:k])
        got = _within_margin(np.ascontiguousarray(problem.area_en_m), poses[:k], float(problem.mission.area.margin_m))
        assert got == expected


@pytest.fixture(scope="module")
def find_problem(problem):
    """`problem` with the find objective (belief/reward.py), over a belief with a spread of values."""
    mission = problem.mission.model_copy(update={"reward": problem.mission.reward.model_copy(
        update={"objective": "find_probability"})})
    found = Problem.from_mission(mission)
    found.belief.prob[:40] = np.linspace(1e-6, 0.99, 40)
    return Problem(mission, found.belief, found.start, found.budget_m)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(share=arrays(np.float64, st.integers(0, 40), elements=st.floats(0, 1)),
       r=st.lists(st.floats(0, 900), min_size=40, max_size=40))
def test_compiled_find_look_equals_problem_look(find_problem, share, r):
    """The compiled find look (reward.path_look) and the numpy reference agree on the unfound mass and the gain."""
    cells = np.arange(len(share), dtype=np.int64)
    values = share * find_problem.belief.prob[cells]  # unfound mass: at most the belief
    seen = Seen(cells, np.array(r[: len(share)]))
    after_ref, gain_ref = find_problem.look(values, seen)
    after, gain = path_look(np.ascontiguousarray(values), cells, find_problem.belief.prob, seen.range_m,
                            find_problem.look_args)
    np.testing.assert_allclose(after, after_ref, rtol=1e-12, atol=1e-15)
    assert gain == pytest.approx(gain_ref, rel=1e-9, abs=1e-15)
    assert np.all(after <= values)  # a look never adds unfound mass
    assert gain == pytest.approx(float(np.sum(values - after)), rel=1e-9, abs=1e-15)  # it moves it to found


def test_the_find_chance_follows_the_confirmation_rule(find_problem):
    """k detections at range r take the belief over the threshold: P = TPR(r)^k; none at or above it, none
    beyond the cutoff; one detection away is worth TPR, and closer is worth more."""
    sensor, threshold = find_problem.sensor, find_problem.confirm_threshold
    r = np.array([150.0, 300.0, 500.0, sensor.cutoff_m + 1.0])
    tpr, fpr = sensor.tpr(r), sensor.fpr(r, 50)
    for p in (1e-4, 0.02, 0.5, 0.89):
        chance = confirm_chance(np.full(4, p), tpr, fpr, threshold)
        lr = tpr[:3] / fpr[:3]
        k = [next(k for k in range(1, 50) if p * l**k / (p * l**k + 1 - p) >= threshold) for l in lr]
        np.testing.assert_allclose(chance[:3], tpr[:3] ** np.array(k), rtol=1e-12)
        assert chance[3] == 0.0 and chance[0] > chance[1] > chance[2] > 0
    assert np.all(confirm_chance(np.full(4, threshold + 1e-6), tpr, fpr, threshold) == 0.0)
    # one detection from the threshold (as after a first sighting): a look is worth its TPR
    np.testing.assert_allclose(confirm_chance(np.full(3, 0.85), tpr[:3], fpr[:3], threshold), tpr[:3])
