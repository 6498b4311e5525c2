"""The planner worker process: plans, keeps its tree for reuse, and stops within its timeout."""

from __future__ import annotations

import time

from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.service.planner_worker import PlannerWorker, PlanRequest


def _request(mission, planning_time_s: float, reuse: bool = False) -> PlanRequest:
    s = mission.vehicle.start
    prob = BeliefGrid.from_mission(mission).prob.copy()
    return PlanRequest(mission, prob, (s.east_m, s.north_m, s.alt_agl_m, s.yaw_rad), mission.vehicle.budget_m,
                       "tigris", 0, PlanningLimit(planning_time_s), reuse)


def test_worker_plans_and_returns_no_tree(default_mission):
    worker = PlannerWorker()
    try:
        plan = worker.submit(_request(default_mission, 0.3)).result(timeout=120)
    finally:
        worker.close()
    assert plan.reward > 0 and plan.search is None and plan.length_m <= default_mission.vehicle.budget_m + 1e-6


def test_close_ends_a_long_plan_instead_of_waiting_for_it(default_mission):
    worker = PlannerWorker()
    worker.submit(_request(default_mission, 0.2)).result(timeout=120)  # the process is up
    processes = list(worker._pool._processes.values())
    long = worker.submit(_request(default_mission, 60.0))
    worker.close(timeout_s=1.0)
    # The executor's manager thread reaps the process as well; when its waitpid wins, is_alive()
    # here reads True for a moment after the process has gone. Allow that moment, not a plan.
    reaped_by = time.monotonic() + 5.0
    while any(p.is_alive() for p in processes) and time.monotonic() < reaped_by:
        time.sleep(0.05)
    assert not any(p.is_alive() for p in processes)
    # Had close() waited for it, the 60 s plan would have finished with a result.
    assert not long.done() or long.cancelled() or long.exception() is not None
