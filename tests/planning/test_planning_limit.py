"""The planning limit: a time, an iteration count or both, whichever is reached first."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.planners import SEARCH_FLAGS
from tigris_companion.planning.tigris import TreeSearch


@pytest.mark.parametrize("time_s, iterations", [(None, None), (0.0, None), (-1.0, None), (math.inf, None),
                                                 (math.nan, None), (None, 0), (None, 2.5), (None, True), (1.0, -3)])
def test_a_limit_is_refused_unless_positive_finite_and_present(time_s, iterations):
    with pytest.raises(ValueError, match="planning"):
        PlanningLimit(time_s, iterations)


def test_both_stop_at_whichever_comes_first():
    limit = PlanningLimit(2.0, 10)
    assert not limit.reached(9, 1.9)
    assert limit.reached(10, 0.1) and limit.reached(3, 2.0)
    assert limit.fraction(5, 1.5) == 0.75 and not limit.counts_iterations
    assert PlanningLimit(iterations=10).counts_iterations and str(limit) == "2 s or 10 iterations"


def test_a_search_with_both_stops_at_the_iteration_count(problem):
    """With a long time and a short count the count ends the search (and the other way round)."""
    flags = SEARCH_FLAGS["tigris"]
    result = TreeSearch(problem, *flags, np.random.default_rng(1)).run(PlanningLimit(600.0, 7))
    assert result.iterations == 7
    later = itertools.chain([0.0], itertools.repeat(100.0))  # the clock starts, then reads 100 s
    result = TreeSearch(problem, *flags, np.random.default_rng(1)).run(PlanningLimit(3.0, 10_000),
                                                                       clock=lambda: next(later))
    assert result.iterations == 0
