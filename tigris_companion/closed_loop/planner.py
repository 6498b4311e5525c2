"""The planner of a lock-step flight: in-process, a fixed iteration budget, a plan costs simulated time.

Same face as `service.planner_worker.PlannerWorker` (`warm`, `submit(request) -> Future[Plan]`,
`close()`), so the Supervisor cannot tell them apart. A request is planned at once, from the
belief it carries (the belief at submit time), with `iterations_per_s x request.time_limit_s`
iterations of the planner; its Future completes only when the simulated clock reaches submit
time + `time_limit_s` (`release`, called after every SITL step), while the aircraft flies on.
The warm-up (the compiled kernels built or loaded) runs in the constructor, before READY.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from concurrent.futures import Future

from tigris_companion.config import Mission
from tigris_companion.planning.plan import Plan
from tigris_companion.service.planner_worker import PlanRequest, plan_request, warm_up

PLANNERS = ("tigris", "rig-tree", "lawnmower", "survey", "tigris-once")  # tigris-once: TIGRIS planned
# once at take-off, never replanned (no period, no on-detection, no entropy trigger)
DEFAULT_ITERATIONS_PER_S = 25.0  # TIGRIS's first plan on the default mission: 2 s of wall time on the shared
# development machine gave 49 and 58 iterations; 50 grow a tree of about 2,000 nodes in about 1.2 s of one core
# (docs/closed-loop.md, "Lock-step")


def plan_iterations(iterations_per_s: float, planning_time_s: float) -> int:
    """The iteration budget of one plan: `iterations_per_s` x `planning_time_s`, at least one."""
    return max(1, round(iterations_per_s * planning_time_s))


class LockstepPlanner:
    """Plans in this process at submit time; each Future is released `time_limit_s` of simulated time later."""

    def __init__(self, mission: Mission, planner: str, clock: Callable[[], float], iterations_per_s: float):
        if not iterations_per_s > 0:
            raise ValueError(f"iterations_per_s must be positive, got {iterations_per_s}")
        self.clock = clock
        self.iterations_per_s = iterations_per_s
        self._previous: dict[str, Plan] = {}  # this flight's last plan with its tree (reuse_tree)
        self._due: list[tuple[float, Future, Plan | Exception]] = []  # (release time [s], future, outcome)
        self.warm: Future | None = Future()
        self.warm.set_result(warm_up(mission, planner))

    def submit(self, request: PlanRequest) -> Future:
        future: Future = Future()
        budget = plan_iterations(self.iterations_per_s, request.time_limit_s)
        try:
            outcome: Plan | Exception = plan_request(dataclasses.replace(request, iterations=budget), self._previous)
        except Exception as err:  # noqa: BLE001 - the Supervisor handles a failed plan, as from the worker
            outcome = err
        self._due.append((self.clock() + request.time_limit_s, future, outcome))
        return future

    def release(self, now_s: float) -> None:
        """Complete the plans whose simulated planning time is over at `now_s` [s]."""
        while self._due and self._due[0][0] <= now_s:
            _, future, outcome = self._due.pop(0)
            if isinstance(outcome, Exception):
                future.set_exception(outcome)
            else:
                future.set_result(outcome)

    def close(self, timeout_s: float = 0.0) -> None:
        """Drop the plans not yet released (nothing runs in the background, so nothing waits)."""
        for _, future, _ in self._due:
            future.cancel()
        self._due.clear()
        self._previous.clear()
