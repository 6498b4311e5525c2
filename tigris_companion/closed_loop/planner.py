"""The planner of a lock-step flight: in-process, a fixed iteration count, a plan costs simulated time.

Same face as `service.planner_worker.PlannerWorker` (`warm`, `submit(request) -> Future[Plan]`,
`close()`), so the Supervisor cannot tell them apart. A request is planned at once, from the
belief it carries (the belief at submit time), with `request.limit.iterations` iterations of
the planner; its Future completes only when the simulated clock reaches submit time +
`request.limit.time_s` (`release`, called after every SITL step), while the aircraft flies on.
`lockstep_limit` turns a flight's planning limit into that pair. The warm-up (the compiled
kernels built or loaded) runs in the constructor, before READY.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from concurrent.futures import Future

from tigris_companion.config import Mission
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import Plan
from tigris_companion.service.planner_worker import PlanRequest, plan_request, warm_up

DEFAULT_PLANNING_LIMIT = PlanningLimit(time_s=2.0)  # demo and campaign: what a plan costs without the options
DEFAULT_ITERATIONS_PER_S = 25.0  # TIGRIS's first plan on the default mission: 2 s of wall time on the shared
# development machine gave 49 and 58 iterations; 50 grow a tree of about 2,000 nodes in 1.2-1.5 s of one core
# (docs/closed-loop.md, "Lock-step")


def lockstep_limit(limit: PlanningLimit, iterations_per_s: float) -> PlanningLimit:
    """What one lock-step plan runs and costs under `limit` on a planner that does `iterations_per_s`
    iterations per simulated second: both the iterations and the simulated time, at whichever of
    `limit`'s two is reached first (a time gives `iterations_per_s` x its seconds, at least one)."""
    if not (math.isfinite(iterations_per_s) and iterations_per_s > 0):
        raise ValueError(f"iterations_per_s must be positive and finite, got {iterations_per_s}")
    by_time = None if limit.time_s is None else max(1, round(iterations_per_s * limit.time_s))
    if by_time is None or (limit.iterations is not None and limit.iterations < by_time):
        return PlanningLimit(limit.iterations / iterations_per_s, limit.iterations)
    return PlanningLimit(limit.time_s, by_time)


class LockstepPlanner:
    """Plans in this process at submit time, `limit.iterations` of them; each Future is released
    `limit.time_s` of simulated time later (a request's limit gives both: `lockstep_limit`)."""

    def __init__(self, mission: Mission, planner: str, clock: Callable[[], float]):
        self.clock = clock
        self._previous: dict[str, Plan] = {}  # this flight's last plan with its tree (reuse_tree)
        self._due: list[tuple[float, Future, Plan | Exception]] = []  # (release time [s], future, outcome)
        self.warm: Future | None = Future()
        self.warm.set_result(warm_up(mission, planner))

    def submit(self, request: PlanRequest) -> Future:
        limit = request.limit
        if limit.time_s is None or limit.iterations is None:
            raise ValueError(f"a lock-step plan needs both the iterations it runs and the time it costs, got {limit}")
        future: Future = Future()
        try:
            outcome: Plan | Exception = plan_request(
                dataclasses.replace(request, limit=PlanningLimit(iterations=limit.iterations)), self._previous)
        except Exception as err:  # noqa: BLE001 - the Supervisor handles a failed plan, as from the worker
            outcome = err
        self._due.append((self.clock() + limit.time_s, future, outcome))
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
