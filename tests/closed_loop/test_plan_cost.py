"""What a lock-step plan runs and costs: the planning limit at a fixed rate of iterations per simulated second."""

from __future__ import annotations

import pytest

from tigris_companion.closed_loop.planner import lockstep_limit
from tigris_companion.planning.limit import PlanningLimit


@pytest.mark.parametrize("limit, expected", [
    (PlanningLimit(time_s=2.0), PlanningLimit(2.0, 50)),  # the demo's and campaign's default
    (PlanningLimit(iterations=100), PlanningLimit(4.0, 100)),
    (PlanningLimit(2.0, 30), PlanningLimit(1.2, 30)),  # the iterations are reached first
    (PlanningLimit(2.0, 80), PlanningLimit(2.0, 50)),  # the time is reached first
    (PlanningLimit(time_s=0.01), PlanningLimit(0.01, 1)),  # at least one iteration
])
def test_a_plan_stops_at_whichever_limit_comes_first(limit, expected):
    assert lockstep_limit(limit, 25.0) == expected


def test_the_rate_must_be_positive():
    with pytest.raises(ValueError, match="iterations_per_s"):
        lockstep_limit(PlanningLimit(time_s=2.0), 0.0)
