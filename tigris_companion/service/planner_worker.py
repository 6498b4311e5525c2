"""Planning off the main loop: one worker process, so telemetry and observations keep flowing.

The planner is CPU-bound Python; in a thread it would starve the loop that sends heartbeats
and drains the observation socket. A single spawned worker process plans while the main loop
keeps running, and reports back a `Plan`.

Warm-up: the worker's first job is a tiny plan (`WARM_UP_ITERATIONS` iterations of the
mission's own problem with the service's planner), which compiles the numba kernels, or loads
them from the cache, inside the worker. The service reports READY only once it is done
(`PlannerWorker.warm`), so a cold cache costs start-up time and never the first plan's planning limit;
the warm-up plan is no plan of the flight (it is not counted, kept, nor re-rooted).
"""

from __future__ import annotations

import atexit
import dataclasses
import multiprocessing
import os
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.belief.reward import DEFAULT_CONFIRM_THRESHOLD
from tigris_companion.config import Mission
from tigris_companion.geometry import arc_length_m
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import Plan, run_planner
from tigris_companion.planning.problem import Problem
from tigris_companion.service.replan import join_paths
from tigris_companion.service.transit import outside_m, transit_path


@dataclass(frozen=True)
class PlanRequest:
    mission: Mission
    belief_prob: np.ndarray  # flat P(target) per cell, as BeliefGrid.prob
    start: tuple[float, float, float, float]  # east_m, north_m, up_m, yaw_rad
    budget_m: float
    planner: str
    seed: int
    limit: PlanningLimit  # the planner's compute
    reuse_tree: bool = False  # grow on the worker's previous tree, re-rooted at this start
    clock: str = "wall"  # the limit's clock (CLOCKS): "wall", a flight's; "cpu", the worker's own CPU time
    confirm_threshold: float = DEFAULT_CONFIRM_THRESHOLD  # the service's, for the find objective
    wind_en_m_s: tuple[float, float] = (0.0, 0.0)  # the air mass's velocity east, north: the plan's trochoids'


# "cpu" gives a plan the same work on a busy machine as on an idle one (a test comparing two plans'
# iterations); it counts the worker process's CPU time, a compile inside the plan included.
CLOCKS = {"wall": time.monotonic, "cpu": time.process_time}


def problem_for(request: PlanRequest) -> Problem:
    belief = BeliefGrid.from_mission(request.mission)
    belief.prob[:] = request.belief_prob
    return Problem.from_mission(request.mission, start=request.start, belief=belief, budget_m=request.budget_m,
                                confirm_threshold=request.confirm_threshold, wind_en_m_s=request.wind_en_m_s)


_previous: dict[str, Plan] = {}  # per worker process: the last plan of each mission, with its tree


def _search(request: PlanRequest, previous: dict[str, Plan]) -> Plan:
    reuse = previous.get(request.mission.name) if request.reuse_tree else None
    plan = run_planner(problem_for(request), request.planner, seed=request.seed, limit=request.limit,
                       clock=CLOCKS[request.clock], reuse=reuse)
    previous[request.mission.name] = plan
    return plan


def _after_transit(request: PlanRequest) -> tuple[np.ndarray, PlanRequest]:
    """The transit into the area from the request's start, and the request from its end with the budget left."""
    m = request.mission
    transit = transit_path(m.area_en_m, request.start, m.vehicle.min_turn_radius_m, m.planner.sample_spacing_m)
    return transit, dataclasses.replace(request, start=tuple(float(v) for v in transit[-1]),
                                        budget_m=max(request.budget_m - float(arc_length_m(transit)[-1]), 0.0))


def plan_request(request: PlanRequest, previous: dict[str, Plan] | None = None) -> Plan:
    """Run one request (in the worker, or in-process); the returned plan carries no tree.

    `previous` keeps the last plan of each mission with its tree, for `reuse_tree` (default:
    this process's own store, the worker's; an in-process planner passes its own).

    A start outside the area's margin, or one the tree cannot extend (at the edge, heading out),
    gets a Dubins transit to the nearest pose inside first (service/transit.py); the search starts
    there with the budget the transit left, and the returned path is the transit followed by the
    search. A plan whose search still found no edge (no budget left for one) ends where the transit does.
    """
    previous = _previous if previous is None else previous
    transit = np.empty((0, 4))
    if outside_m(request.mission.area_en_m, request.start) > request.mission.area.margin_m:
        transit, request = _after_transit(request)
    plan = _search(request, previous)
    if len(plan.poses_enu) < 2 and len(transit) == 0:
        transit, request = _after_transit(request)
        plan = _search(request, previous)
    # the tree stays here; only the plan crosses back
    return dataclasses.replace(plan, search=None, poses_enu=join_paths(transit, plan.poses_enu))


WARM_UP_ITERATIONS = 30


@dataclass(frozen=True)
class WarmUp:
    """What the worker's warm-up did: its iterations and the worker's time for them [s]."""

    iterations: int
    elapsed_s: float


def warm_up(mission: Mission, planner: str) -> WarmUp:
    """In the worker: plan once, briefly, so the compiled kernels are built or loaded before the first real plan."""
    plan = run_planner(Problem.from_mission(mission), planner, seed=0, limit=PlanningLimit(iterations=WARM_UP_ITERATIONS))
    return WarmUp(plan.iterations, plan.planning_time_s)


PARENT_CHECK_S = 1.0  # how often the worker checks that the service is still alive


def _exit_with_parent(parent_pid: int) -> None:
    """In the worker: end the process once the service is gone (killed with SIGKILL, say).

    Also drops the kept trees before the interpreter's teardown, which would otherwise find
    OMPL objects still alive and report them as leaks.
    """
    atexit.register(_previous.clear)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_CHECK_S)
        os._exit(0)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


class PlannerWorker:
    """`submit(request) -> Future[Plan]`; one plan at a time; `close()` ends the process.

    With a mission, the worker warms up first (`warm_up`; `warm` is its future): a plan submitted
    meanwhile waits its turn, and its planning limit starts only when it runs. The worker ends by
    itself within a second when the service process dies without closing it.
    """

    def __init__(self, mission: Mission | None = None, planner: str = "tigris"):
        self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_exit_with_parent, initargs=(os.getpid(),))
        self.warm: Future | None = None if mission is None else self._pool.submit(warm_up, mission, planner)

    def submit(self, request: PlanRequest) -> Future:
        return self._pool.submit(plan_request, request)

    def close(self, timeout_s: float = 10.0) -> None:
        """End the worker: a plan still running gets `timeout_s` to finish, then the process is killed."""
        processes = list(getattr(self._pool, "_processes", {}).values())  # the executor's own, to bound the wait
        self._pool.shutdown(wait=False, cancel_futures=True)
        deadline = time.monotonic() + timeout_s
        for process in processes:
            process.join(max(deadline - time.monotonic(), 0.0))
            if process.is_alive():
                process.terminate()
                process.join(5.0)  # SIGTERM ends it at once; a loaded machine may take a moment to reap it
