"""Deciding and running replans: when (the triggers), from where (the lookahead), the plan in its worker, retries.

A plan is in one of three places (`Replanner.job`): none is being made (None), one waits for
its retry time (`RetryAt`), or one is being made (`PendingPlan`, with the mission it starts from).
What comes of a start or a plan is reported as an `Outcome`; the supervisor makes the transition.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

import numpy as np

from tigris_companion.belief.reward import RewardWeights, look_args
from tigris_companion.config import Mission
from tigris_companion.geometry import air_length_m, arc_length_m, wind_ratio
from tigris_companion.planning.plan import Plan, plan_json
from tigris_companion.planning.planners import replans
from tigris_companion.service.belief_keeper import BeliefKeeper
from tigris_companion.service.journal import Journal
from tigris_companion.service.mission_keeper import ActiveMission, MissionKeeper
from tigris_companion.service.planner_worker import (
    PlannerWorker,
    PlanRequest,
    problem_for,
)
from tigris_companion.service.replan import ReplanPolicy, join_paths, lookahead_m
from tigris_companion.service.settings import Settings, planning_limit
from tigris_companion.service.states import Counters
from tigris_companion.service.telemetry import Telemetry
from tigris_companion.service.transitions import Event, Outcome
from tigris_companion.team.looks import ahead_of, with_looks_to_come
from tigris_companion.team.separation import first_conflict
from tigris_companion.team.wire import PeerPlan

log = logging.getLogger("tigris_companion.service")

FIRST_PLAN_RETRY_S = 5.0  # after a failed first plan or upload, plan again after this long
START_EVENTS = (Event.PLAN_SUBMITTED, Event.NO_BUDGET, Event.FINAL_LEG)  # what `Replanner.start` reports
POLL_EVENTS = (*START_EVENTS, Event.BUDGET_SPENT, Event.PLAN_FAILED_RETRY, Event.PLAN_FAILED_KEPT)  # and `poll`


@dataclass(frozen=True)
class RetryAt:
    """No plan is being made; the next one starts at `at_s` [clock s] (the aircraft will have moved)."""

    at_s: float


@dataclass(frozen=True)
class PendingPlan:
    """A plan being made, and the mission (and the pose along it) it will start from."""

    future: Future
    request: PlanRequest
    from_mission: ActiveMission | None
    start_index: int | None  # index of the plan's start pose on from_mission's path

    def committed_prefix(self, pose, flown_m: float) -> np.ndarray:
        """The old path from where the aircraft is now to the new plan's start (empty for a first plan)."""
        if self.from_mission is None or self.start_index is None:
            return np.empty((0, 4))
        index = self.from_mission.track(pose, flown_m)
        return self.from_mission.progress.poses[min(index, self.start_index) : self.start_index + 1]


@dataclass(frozen=True)
class PlanMark:
    """The vehicle's time and the belief when the last plan started: what the triggers compare with."""

    vehicle_unix_s: float | None
    entropy_bits: float
    likely_targets: int
    wind_en_m_s: tuple[float, float] = (0.0, 0.0)  # the wind the plan was made in


@dataclass(frozen=True)
class ReadyPlan:
    """A plan back from the worker, as the plan document and the dense path to upload (committed prefix first)."""

    doc: dict
    path: np.ndarray


class Replanner:
    """Plans in the worker process, so that the loop never waits for one."""

    def __init__(self, settings: Settings, mission: Mission, journal: Journal, counters: Counters,
                 telemetry: Telemetry, beliefs: BeliefKeeper, keeper: MissionKeeper, worker: PlannerWorker,
                 seed: int, clock: Callable[[], float]):
        self.settings = settings
        self.mission = mission
        self.journal = journal
        self.counters = counters
        self.telemetry = telemetry
        self.beliefs = beliefs
        self.keeper = keeper
        self.worker = worker
        self.seed = seed
        self.clock = clock
        self.job: PendingPlan | RetryAt | None = None
        self.mark = PlanMark(None, beliefs.prior_entropy_bits, 0)
        self.final_leg = False  # the budget left is the current mission's: no more replans
        self.refused = False  # the last plan was refused for crossing another aircraft's: plan again soon
        self.plans: list[np.ndarray] = []  # every plan's dense path, for the report
        self.wind_en_m_s = (0.0, 0.0)  # the wind to plan in (the supervisor's, from the wind rule), east and north

    @property
    def replanning(self) -> bool:
        """Whether this flight replans: `replanning.replan` and a planner that does (planners.replans)."""
        return self.settings.replanning.replan and replans(self.settings.replanning.planner)

    @property
    def remaining_budget_m(self) -> float:
        return self.mission.vehicle.budget_m - self.telemetry.odometer.flown_m

    def warm(self) -> bool:
        """True once the worker's warm-up (the compiled kernels) is done; a failed one is logged, not fatal."""
        warm = self.worker.warm
        if warm is None or not warm.done():
            return warm is None
        self.worker.warm = None
        try:
            w = warm.result()
            self.journal.event("planner_warm", iterations=w.iterations, elapsed_s=round(w.elapsed_s, 2))
        except Exception as err:  # the first real plan then compiles; the flight goes on
            log.error("planner warm-up failed: %s", err)
            self.journal.event("planner_warm_failed", error=repr(err))
        return True

    def due(self) -> str | None:
        """Why a replan is due now (the `replanning` triggers, never within `min_interval_s`), or None."""
        if self.final_leg:
            return None
        newest = self.telemetry.history.newest_unix_s
        since = 0.0 if newest is None or self.mark.vehicle_unix_s is None else newest - self.mark.vehicle_unix_s
        if since < self.settings.replanning.min_interval_s:
            return None
        if self.refused:  # (not after the whole period: the plan flown may be the one that crosses)
            return "the last plan crossed another aircraft's"
        rs = self.settings.replanning
        policy = ReplanPolicy(rs.period_s or 0.0, rs.on_detection, rs.entropy_drop_bits or 0.0,
                              rs.wind_change_m_s or 0.0)
        (e, n), (e0, n0) = self.plan_wind_en_m_s, self.mark.wind_en_m_s
        return policy.due(since_last_s=since,
                          detections_since=self.beliefs.likely_targets() - self.mark.likely_targets,
                          entropy_drop_bits=self.mark.entropy_bits - self.beliefs.entropy_bits(),
                          wind_change_m_s=math.hypot(e - e0, n - n0))

    @property
    def _wind_ratio_en(self) -> tuple[float, float]:
        """The plan wind over the airspeed: what turns the flown path's ground metres into the budget's air metres."""
        return wind_ratio(self.plan_wind_en_m_s, self.mission.vehicle.airspeed_m_s)

    @property
    def plan_wind_en_m_s(self) -> tuple[float, float]:
        """The wind the next plan is made in: the estimate's (`replanning.wind: estimate`), else calm."""
        return self.wind_en_m_s if self.settings.replanning.wind == "estimate" else (0.0, 0.0)

    def start(self, why: str) -> Outcome | None:
        """Submit a plan from where the aircraft will be once the new mission takes effect (PLAN_SUBMITTED, with `why`).

        NO_BUDGET or FINAL_LEG when too little budget is left for one edge; None when nothing
        starts (a plan is being made, no pose yet, or the final leg already flown out).
        """
        if isinstance(self.job, PendingPlan):
            return None
        pose = self.telemetry.history.latest()
        if pose is None:
            return None
        rs, vehicle, active = self.settings.replanning, self.mission.vehicle, self.keeper.active
        limit = planning_limit(self.settings, self.mission)
        start = np.array([pose.east_m, pose.north_m, pose.up_m, pose.yaw_rad])
        ahead, committed_m = None, 0.0
        if active is not None:
            active.track(pose, self.telemetry.odometer.flown_m)
            prog = active.progress
            look_m = lookahead_m(vehicle.airspeed_m_s, limit.time_s, rs.upload_time_s, self.telemetry.rate.rate)
            if self._wind_ratio_en == (0.0, 0.0):
                ahead = prog.ahead(look_m)
                committed_m = float(prog.s_m[ahead] - prog.s_m[prog.index])
            else:  # the lookahead and the budget are air metres: the ground covered in that time is not
                air = air_length_m(prog.poses[prog.index:], self._wind_ratio_en)
                ahead = prog.index + min(int(np.searchsorted(air, look_m)), len(air) - 1)
                committed_m = float(air[ahead - prog.index])
            start = prog.poses[ahead].copy()
        start[2] = min(max(start[2], vehicle.altitude_agl_m.min_m), vehicle.altitude_agl_m.max_m)
        budget = self.remaining_budget_m - committed_m
        if budget < self.mission.planner.extend_distance_m / 5:
            if active is None:
                return Outcome(Event.NO_BUDGET, "no budget to plan with")
            if self.final_leg:
                return None
            self.final_leg = True  # too little budget after the committed path: fly the mission out
            return Outcome(Event.FINAL_LEG, "final leg: no more replans")
        wind = self.plan_wind_en_m_s
        # the last tree's edges are trochoids in the last plan's wind: a plan in another wind grows a new one
        reuse = rs.reuse_tree and wind == self.mark.wind_en_m_s
        request = PlanRequest(self.mission, self._belief_to_plan_from(), tuple(float(v) for v in start), budget,
                              rs.planner, self.seed + self.counters.plans + self.counters.plan_failures,
                              limit, reuse, confirm_threshold=self.settings.observations.confirm_threshold,
                              wind_en_m_s=wind)
        try:
            future = self.worker.submit(request)
        except BrokenProcessPool:  # the worker died (e.g. killed for memory): start a new one
            log.error("the planner worker died; starting a new one")
            self.journal.event("planner_worker_restarted")
            self.worker = PlannerWorker(self.mission, rs.planner)  # the plan waits for its warm-up, not on its budget
            future = self.worker.submit(request)
        self.job = PendingPlan(future, request, active, ahead)
        self.mark = PlanMark(self.telemetry.history.newest_unix_s, self.beliefs.entropy_bits(),
                             self.beliefs.likely_targets(), wind)
        return Outcome(Event.PLAN_SUBMITTED, why)

    def _belief_to_plan_from(self) -> np.ndarray:
        """The belief, after the looks the plans of the aircraft ranked before this one promise
        (team.plan_looks_s; team/looks.py `ahead_of`)."""
        team, ts = self.beliefs.team, self.settings.team
        now = self.telemetry.history.newest_unix_s
        plans = [] if team is None or ts.plan_looks_s is None else ahead_of(ts.aircraft_id, team.plans)
        if not plans or now is None:
            return self.beliefs.belief.prob.copy()
        look = look_args(self.beliefs.sensor, RewardWeights.from_config(self.mission.reward), "entropy")
        prob, touched = with_looks_to_come(self.beliefs.belief.prob, plans, now, ts.plan_looks_s,
                                           self.beliefs.coverage, look)
        self.journal.event("looks_to_come", aircraft=[p.origin for p in plans], cells=touched)
        return prob

    def own_plan(self, poses: np.ndarray, plan_id: int) -> PeerPlan | None:
        """What this aircraft will fly, for the team: `poses` from now at the airspeed, in its band."""
        now, ts = self.telemetry.history.newest_unix_s, self.settings.team
        if now is None or ts is None or len(poses) < 2:
            return None
        band = self.mission.vehicle.altitude_agl_m
        return PeerPlan.along(ts.aircraft_id, plan_id, poses, now, self.mission.vehicle.airspeed_m_s,
                              (band.min_m, band.max_m))

    def conflict(self, poses: np.ndarray, committed_m: float = 0.0):
        """The first conflict of a plan's `poses` with another aircraft's current plan (team.separation), or None;
        not in its first `committed_m`, which the aircraft flies whatever the plan."""
        team = self.beliefs.team
        own = self.own_plan(poses, 0) if team is not None and team.plans else None
        if own is None:
            return None
        return first_conflict(own, list(team.plans.values()), self.settings.team.separation.rule(),
                              after_s=committed_m / own.speed_m_s)

    def poll(self) -> ReadyPlan | Outcome | None:
        """PLANNING / REPLANNING: the plan once it is back, what came of it otherwise, or None meanwhile.

        A plan due for its retry is started (`start`'s outcome); BUDGET_SPENT drops a plan whose
        budget ran out while it was made; a failed plan is PLAN_FAILED_RETRY or PLAN_FAILED_KEPT.
        """
        job = self.job
        if not isinstance(job, PendingPlan):
            if job is None or self.clock() >= job.at_s:
                return self.start("retry")
            return None
        if self.remaining_budget_m <= 0:  # spent while the plan was being made: it has nothing left to fly
            self.job = None
            self.journal.event("plan_dropped", why="budget spent while planning")
            return Outcome(Event.BUDGET_SPENT, "budget spent")
        if not job.future.done():
            return None
        self.job = None
        try:
            plan: Plan = job.future.result()
        except Exception as err:  # the worker died or the planner failed: keep flying what we have
            log.error("planning failed: %s", err)
            self.journal.event("plan_failed", error=repr(err))
            return self._after_failed_plan()
        if len(plan.poses_enu) < 2:  # no edge: no budget for one, or a start the tree cannot extend
            start = [round(v, 1) for v in job.request.start]
            log.warning("the plan has no edge (budget %.0f m from %s)", job.request.budget_m, start)
            self.journal.event("plan_empty", budget_m=round(job.request.budget_m, 1), start=list(job.request.start))
            return self._after_failed_plan()
        self.counters.plans += 1
        self.plans.append(plan.poses_enu)
        doc = plan_json(plan, problem_for(job.request), "prior.npy", str(self.settings.mission_path))
        self.journal.store.save_plan(doc)
        committed = job.committed_prefix(self.telemetry.history.latest(), self.telemetry.odometer.flown_m)
        committed_m = float(arc_length_m(committed)[-1]) if len(committed) > 1 else 0.0
        conflict = self.conflict(join_paths(committed, plan.poses_enu), committed_m)
        self.refused = conflict is not None
        if conflict is not None:  # refused; the next plan (another seed, from further on) after min_interval_s
            self.counters.plan_conflicts += 1
            log.warning("plan refused: %s", conflict.line())
            self.journal.event("plan_conflict", **conflict.__dict__)
            self.journal.say(f"plan refused: crosses {conflict.origin}", "warning")
            return self._after_failed_plan()
        self.journal.event("planned", planner=plan.planner, seed=plan.seed, reward=plan.frame_reward,
                           length_m=plan.length_m, iterations=plan.iterations, tree_size=plan.tree_size,
                           reused_nodes=plan.reused_nodes, committed_poses=len(committed))
        return ReadyPlan(doc, join_paths(committed, plan.poses_enu))

    def _after_failed_plan(self) -> Outcome:
        """Keep flying the verified mission, or plan again in a while (the aircraft will have moved)."""
        self.counters.plan_failures += 1
        if self.keeper.active is None:
            self.retry_later()
            return Outcome(Event.PLAN_FAILED_RETRY)
        return Outcome(Event.PLAN_FAILED_KEPT, "keeping the last verified mission")

    def retry_later(self) -> None:
        """No plan now: the next one starts FIRST_PLAN_RETRY_S from now."""
        self.job = RetryAt(self.clock() + FIRST_PLAN_RETRY_S)
