"""The planner worker warms up before the first real plan: with a cold kernel cache the first
plan still gets its whole planning time (no compiling inside it), and the warm-up leaves no tree
behind for the first plan to re-root."""

from __future__ import annotations

import pytest

from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.service.planner_worker import WARM_UP_ITERATIONS, PlannerWorker, PlanRequest


def _request(mission, planning_time_s: float, reuse: bool) -> PlanRequest:
    s = mission.vehicle.start
    prob = BeliefGrid.from_mission(mission).prob.copy()
    return PlanRequest(mission, prob, (s.east_m, s.north_m, s.alt_agl_m, s.yaw_rad), mission.vehicle.budget_m,
                       "tigris", 0, PlanningLimit(planning_time_s), reuse, clock="cpu")


@pytest.mark.slow
@pytest.mark.own_kernel_cache
def test_a_cold_cache_costs_the_warm_up_not_the_first_plan(default_mission, tmp_path, monkeypatch):
    """NUMBA_CACHE_DIR is an empty directory, so the spawned worker compiles every kernel. The
    warm-up does that (its WARM_UP_ITERATIONS iterations take the compile time); the first and the
    second plan, with the same 1 s limit and seed, then run about as many iterations (ratio, not
    time, asserted). Before the warm-up the first plan of a fresh install ran 1 iteration.

    The limit is 1 s of the worker's CPU time: a compile inside the first plan would still spend it
    (it is the worker's own CPU time), while other processes' load, which the suite's parallel
    workers vary from one second to the next, would not (on the wall clock a busy first second
    and a quiet second one could differ by more than the 0.6 allowed)."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba-cache"))
    worker = PlannerWorker(default_mission, "tigris")
    try:
        warm = worker.warm.result(timeout=600)
        first = worker.submit(_request(default_mission, 1.0, reuse=True)).result(timeout=600)
        second = worker.submit(_request(default_mission, 1.0, reuse=False)).result(timeout=600)
    finally:
        worker.close()
    assert warm.iterations == WARM_UP_ITERATIONS
    assert any((tmp_path / "numba-cache").rglob("*.nbi")), "the worker compiled into the cold cache"
    assert first.reused_nodes == 0, "the warm-up's tree is not the flight's"
    assert second.iterations > 10
    assert first.iterations >= 0.6 * second.iterations, (first.iterations, second.iterations)
