"""One search flight in lock-step: the SITL and the service in one thread on one simulated clock.

The JSBSim SITL (`sitl.runner.SitlSession`) and the companion service (`Supervisor`) run in
this process and this thread, joined by real MAVLink bytes on loopback UDP and by the real
observation-feed socket, so every message goes through the same link and protocol code as in
the air. The only clock is the SITL aircraft's simulated time (`clock.SimClock`); the service
waits through the link's wait hook, and in lock-step "wait up to w seconds" means: step the
SITL (each step does its own non-blocking endpoint I/O) until one of the service's sockets is
readable or w of simulated time has passed. Blocking work (uploads, command retries) thus
advances simulated time by the exchanges it makes, and nothing depends on the wall clock.

A plan runs a fixed number of iterations and costs a fixed simulated time: those of the
planning limit on a planner doing `iterations_per_s` iterations per simulated second
(`planner.lockstep_limit`, `planner.LockstepPlanner`), so the same mission, options and seed
give the same flight on any machine, under any load. Each plan grows a fresh tree
(`replanning.reuse_tree` off): an iteration's cost grows with the tree (TIGRIS on the default
mission: 60 iterations 2 s, 100 iterations 11 s of one core), so a fixed iteration count on a
re-rooted tree would cost more CPU at every replan, where the wall clock would have given it
fewer iterations.
"""

from __future__ import annotations

import math
import select
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.closed_loop.clock import SimClock
from tigris_companion.closed_loop.planner import DEFAULT_ITERATIONS_PER_S, DEFAULT_PLANNING_LIMIT, LockstepPlanner, lockstep_limit
from tigris_companion.config import Mission
from tigris_companion.errors import ExitCode, TigrisError
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.planners import arm_mission, parse_arm
from tigris_companion.service.confirmed import ConfirmedTarget
from tigris_companion.service.flight_summary import TRUE_DETECTION_RADIUS_M, nearest_targets, read_truth, summarize
from tigris_companion.service.run_store import RunStore
from tigris_companion.service.sitl_settings import sitl_settings
from tigris_companion.service.supervisor import State, Supervisor
from tigris_companion.sitl.jsbsim_model import AirframeError
from tigris_companion.sitl.runner import SitlSession, SitlSettings

__all__ = ["FlightOptions", "FlightProgress", "Confirmation", "TargetFunnel", "FlightResult", "FlightError", "fly"]

STALL_PASSES = 200_000  # service loop passes in a row without simulated time moving: a bug, not a flight
SIM_LIMIT_SLACK_S = 900.0  # the hard limit: twice the budget's flying time plus this [s of simulated time]
PROGRESS_STEP_S = 1.0  # on_progress is called once a simulated second


class FlightError(TigrisError):
    """A lock-step flight did not end in DONE (the hard simulated-time limit, a stall, a service failure)."""

    exit_code = ExitCode.FAILURE


@dataclass(frozen=True)
class FlightOptions:
    planner: str = "tigris"  # an arm (planning/planners.py): a planner, NAME-once or NAME+find
    seed: int = 0  # the trial seed: SITL seed (targets, camera noise, wind) and planner seed
    targets: int | None = 1  # hidden targets drawn from the prior by the SITL's seeded rng (same
    # seed => same targets for every planner: paired trials); None: a Bernoulli draw per cell
    planning_limit: PlanningLimit = DEFAULT_PLANNING_LIMIT  # each plan's, in simulated seconds and iterations
    iterations_per_s: float = DEFAULT_ITERATIONS_PER_S  # planner iterations per simulated second of planning
    replan_period_s: float = 60.0
    sim_limit_s: float | None = None  # end the search (end action) after this much simulated time
    out_dir: Path | None = None  # None: a temporary run folder, removed after
    mission_file: str | None = None  # recorded in each plan.json; None: the mission's name
    wind_en_m_s: tuple[float, float] = (0.0, 0.0)  # the SITL's steady wind (the air mass's velocity east, north)

    def __post_init__(self):
        parse_arm(self.planner)  # refuses an unknown one
        if not (math.isfinite(self.replan_period_s) and self.replan_period_s > 0):
            raise ValueError(f"replan_period_s must be positive and finite, got {self.replan_period_s}")
        lockstep_limit(self.planning_limit, self.iterations_per_s)  # refuses a bad iterations_per_s

    @property
    def plan_cost(self) -> PlanningLimit:
        """What each plan runs and costs: `planner.lockstep_limit`."""
        return lockstep_limit(self.planning_limit, self.iterations_per_s)


@dataclass(frozen=True)
class FlightProgress:
    """Where a flight is, for a progress line: `stage` is "warming up" before the flight, else the service's state."""

    stage: str
    sim_s: float = 0.0  # simulated time [s]
    flown_m: float = 0.0
    budget_m: float = 1.0
    plans: int = 0
    detections: int = 0

    def line(self) -> str:
        if self.stage == "warming up":
            return "warming up the planner (its compiled kernels; about 30 s on a fresh install)"
        return (f"t={self.sim_s:5.0f} s  {self.flown_m / 1000:4.1f}/{self.budget_m / 1000:.1f} km  "
                f"plans={self.plans}  detections={self.detections}  {self.stage}")


@dataclass(frozen=True)
class Confirmation:
    """A cell whose belief reached observations.confirm_threshold, when it first did."""

    t_s: float  # simulated time [s]
    flown_m: float  # distance flown of the budget by then [m]
    east_m: float  # the cell's centre [m]
    north_m: float
    lat_deg: float
    lon_deg: float
    prob: float  # its belief then
    true_target: int  # index into targets_en_m of a true target within TRUE_DETECTION_RADIUS_M, or -1


@dataclass(frozen=True)
class TargetFunnel:
    """Where one hidden target stood on the way to being found: in view, detected, its cell's belief."""

    in_view_frames: int  # frames with it in the footprint within the sensor cutoff
    closest_range_m: float  # the closest slant range of those frames [m] (inf: never in view)
    first_in_view_flown_m: float  # distance flown of the budget when it was first in view [m] (nan: never)
    true_detections: int  # frames that detected it
    first_detection_t_s: float  # simulated time of the first [s] (nan: never detected)
    max_posterior: float  # the highest belief of a cell within TRUE_DETECTION_RADIUS_M of it


def target_funnels(frames: list[dict], n_targets: int, flown_at: Callable[[float], float],
                   max_posterior: np.ndarray) -> tuple[TargetFunnel, ...]:
    """Each target's funnel from the truth log's frames (`in_view`, `truth`), the flown distance at a
    simulated time `flown_at(t_s)`, and the highest belief of each target's cell."""
    out = []
    for k in range(n_targets):
        seen = [(f["t_s"], v["range_m"]) for f in frames for v in f.get("in_view", []) if v["target"] == k]
        detected = [f["t_s"] for f in frames for t in f.get("truth", []) if t["target"] == k]
        out.append(TargetFunnel(len(seen), min((r for _, r in seen), default=math.inf),
                                flown_at(seen[0][0]) if seen else math.nan, len(detected),
                                detected[0] if detected else math.nan, float(max_posterior[k])))
    return tuple(out)


@dataclass(frozen=True)
class FlightResult:
    summary: dict  # what demo writes to summary.json (no wall-clock fields)
    targets_en_m: np.ndarray  # (K, 2) the hidden targets
    confirmations: tuple[Confirmation, ...]
    track_en_m: np.ndarray  # (N, 2) true positions at 10 Hz
    track_s: np.ndarray  # (N,) simulated time [s]
    flown_m: float
    sim_s: float
    replans: int
    uploads: int
    frames: int  # camera frames the service folded into the belief
    entropy_reduction_bits: float
    prior: np.ndarray  # flat per cell, as BeliefGrid.prob
    final_belief: np.ndarray
    plans_en_m: tuple[np.ndarray, ...] = ()  # every plan's dense path (N, 4), for the report
    detections_en_m: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))  # placed detections
    iterations: tuple[int, ...] = ()  # each plan's planner iterations
    run_dir: Path | None = None  # the service's run folder (None once a temporary one is removed)
    last_mission_plan: Path | None = None  # the last uploaded mission as a QGC .plan (in run_dir)
    confirmed: tuple[ConfirmedTarget, ...] = ()  # the final belief's cells at or above confirm_threshold
    funnels: tuple[TargetFunnel, ...] = ()  # per hidden target
    tracks_en_m: tuple[np.ndarray, ...] = ()  # several aircraft (team_flight.py): each one's track, as track_en_m
    tracks_s: tuple[np.ndarray, ...] = ()


def fly(mission: Mission, options: FlightOptions,
        on_progress: Callable[[FlightProgress], None] | None = None) -> FlightResult:
    """Fly one search in lock-step; `on_progress(FlightProgress)` before the planner warms up and once a
    simulated second as it flies.

    Bounded: the search ends with the budget, at `sim_limit_s`, or (FlightError) at a hard
    limit of simulated time. Every socket is closed and a temporary folder removed on return.
    """
    return in_out_dir(options, "tigris-flight-", lambda out, keep: _fly(mission, options, out, on_progress, keep))


def in_out_dir(options: FlightOptions, prefix: str, flight: Callable[[Path, bool], FlightResult]) -> FlightResult:
    """`flight(out, keep)` in `options.out_dir` (kept), or in a temporary folder named `prefix`... (removed after)."""
    if options.out_dir is None:
        out = Path(tempfile.mkdtemp(prefix=prefix, dir=_scratch_dir()))
        try:
            return flight(out, False)
        finally:
            shutil.rmtree(out, ignore_errors=True)
    out = Path(options.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return flight(out, True)


def _scratch_dir() -> str | None:
    """RAM-backed /dev/shm when there is one (the run store's fsyncs cost nothing there), else the default."""
    shm = Path("/dev/shm")
    return str(shm) if shm.is_dir() and shm.stat().st_mode & 0o002 else None


class _Lockstep:
    """Joins the SITL to the service: the link's wait hook, the planner's release, the loop's watch."""

    def __init__(self, sitl: SitlSession, clock: SimClock, planner: LockstepPlanner, mission: Mission,
                 options: FlightOptions):
        self.sitl, self.clock, self.planner, self.options = sitl, clock, planner, options
        self.budget_m = mission.vehicle.budget_m
        self.hard_limit_s = 2 * self.budget_m / mission.vehicle.airspeed_m_s + SIM_LIMIT_SLACK_S
        self.confirmations: list[Confirmation] = []
        # the cells near each target (within the truth rule's radius: a detection lands where the
        # geolocation puts it, and the confirmation merges what lies that close), for its highest belief
        grid, t = BeliefGrid.from_mission(mission), sitl.targets  # the service's grid (a team's sector: its own)
        self.near_cells = [np.flatnonzero(grid.inside & (np.hypot(grid.centres_east_m - e, grid.centres_north_m - n)
                                                         <= TRUE_DETECTION_RADIUS_M)) for e, n in zip(t.east_m, t.north_m)]
        self.max_posterior = np.zeros(len(self.near_cells))  # the highest belief near each target
        self.flown_track: list[tuple[float, float]] = []  # (simulated time [s], distance flown [m]) once a second
        self.stall_passes = 0
        self._last_s = -math.inf
        self._shown = -math.inf
        self.why_stopped = ""
        self.crash: dict | None = None  # where and when the aircraft hit the ground (the flight ends there)

    def wait(self, fds: list[int], wait_s: float) -> list[int]:
        """The link's wait: step the SITL until a socket is readable or `wait_s` of simulated time passed."""
        end_s = self.clock() + wait_s
        while True:
            readable = select.select(fds, [], [], 0.0)[0]
            if readable or self.clock() >= end_s or self.crash is not None:
                return readable
            if not self.step_sitl():
                return readable
            self.planner.release(self.clock())

    def step_sitl(self) -> bool:
        """One SITL step; False (and `crash` recorded, the flight's end) if the aircraft hit the ground."""
        try:
            self.sitl.step()
        except AirframeError as err:
            n = self.sitl.aircraft.nav
            self.crash = {"t_s": round(self.clock(), 3), "east_m": round(n.east_m, 1), "north_m": round(n.north_m, 1),
                          "reason": str(err)}
            self.why_stopped = f"crash: {err}"
            return False
        return True

    def stop(self) -> bool:
        if self.crash is not None:
            return True
        if self.clock() > self.hard_limit_s:
            self.why_stopped = f"the hard limit of {self.hard_limit_s:.0f} s of simulated time"
        elif self.stall_passes > STALL_PASSES:
            self.why_stopped = f"{STALL_PASSES} service loop passes without simulated time moving"
        return bool(self.why_stopped)

    def on_step(self, sup: Supervisor, on_progress: Callable[[FlightProgress], None] | None) -> None:
        now = self.clock()
        self.stall_passes = self.stall_passes + 1 if now == self._last_s else 0
        self._last_s = now
        limit = self.options.sim_limit_s
        if limit is not None and now > limit and sup.state is State.SEARCHING:
            sup.finish("simulated time limit")
        for k, cells in enumerate(self.near_cells):
            if len(cells):
                self.max_posterior[k] = max(self.max_posterior[k], float(sup.belief.prob[cells].max()))
        if not self.flown_track or now >= self.flown_track[-1][0] + 1.0:
            self.flown_track.append((now, sup.odometer.flown_m))
        if len(sup.confirmed) > len(self.confirmations):
            for target in list(sup.confirmed.values())[len(self.confirmations):]:
                self.confirmations.append(self._confirmation(target, now, sup.odometer.flown_m))
        if on_progress is not None and now >= self._shown + PROGRESS_STEP_S:
            self._shown = now
            c = sup.counters
            on_progress(FlightProgress(sup.state.value, now, sup.odometer.flown_m, self.budget_m, c.plans,
                                       c.detections))

    def flown_at(self, t_s: float) -> float:
        """Distance flown [m] of the budget at simulated time `t_s` (from the once-a-second samples)."""
        if not self.flown_track:
            return 0.0
        t, flown = np.array(self.flown_track).T
        return float(np.interp(t_s, t, flown))

    def _confirmation(self, target: ConfirmedTarget, t_s: float, flown_m: float) -> Confirmation:
        t = self.sitl.targets
        true = int(nearest_targets(np.array([[target.east_m, target.north_m]]), np.column_stack([t.east_m, t.north_m]))[0])
        return Confirmation(round(t_s, 3), round(flown_m, 1), target.east_m, target.north_m, target.lat_deg,
                            target.lon_deg, target.prob, true)


def _fly(mission: Mission, options: FlightOptions, out: Path, on_progress, keep: bool) -> FlightResult:
    world, mission = mission, arm_mission(mission, options.planner)  # the SITL flies over the mission's ground
    clock = SimClock()
    truth_log = out / "truth.jsonl"
    sitl = SitlSession(world, SitlSettings(mavlink_url="udpin:127.0.0.1:0", speedup=None, seed=options.seed,
                                             truth_log=truth_log, targets=options.targets,
                                             wind_en_m_s=options.wind_en_m_s),
                       wall_clock=clock, unix_clock=clock.unix_s)
    try:
        clock.follow(sitl.aircraft)
        settings = sitl_settings(options.planner, options.plan_cost, options.replan_period_s,
                                 options.mission_file or mission.name, sitl.link.local_url(), "udp:127.0.0.1:0",
                                 out / "run", reuse_tree=False)
        if on_progress is not None:
            on_progress(FlightProgress("warming up"))
        planner = LockstepPlanner(mission, settings.replanning.planner, clock)
        lock = _Lockstep(sitl, clock, planner, mission, options)
        store = RunStore.create(Path(settings.data_dir), {"mission": mission.name, "planner": options.planner,
                                                          "lockstep": True, "seed": options.seed}, clock=clock.unix_s)
        sup = Supervisor(settings, mission, store=store, clock=clock, seed=options.seed, worker=planner,
                         stop_requested=lock.stop)
        try:
            sup.open()
            sup.link.wait = lock.wait
            host, port = sup.feed.address
            sitl.send_frames_to(f"udp:{host}:{port}")
            try:
                final = sup.run(on_step=lambda s: lock.on_step(s, on_progress))
            except TigrisError as err:
                raise FlightError(f"{options.planner} seed {options.seed}: {err}") from err
        finally:
            sup.close()
    finally:
        sitl.close()
    if final is not State.DONE and lock.crash is None:
        raise FlightError(f"{options.planner} seed {options.seed}: the flight stopped in {final.value} at "
                          f"t={clock():.0f} s: {lock.why_stopped} (events: {sup.store.run_dir / 'events.jsonl'})")
    return _result(sup, lock, mission, options, truth_log, keep)


def _result(sup: Supervisor, lock: _Lockstep, mission: Mission, options: FlightOptions, truth_log: Path,
            keep: bool) -> FlightResult:
    targets, poses, frames = read_truth(truth_log)
    summary = summarize(sup, targets, frames, lock.clock.unix_s())
    summary["planner"] = options.planner
    summary["crash"] = lock.crash
    agl = [p["agl_m"] for p in poses if "agl_m" in p]  # over a mission's terrain (sitl/runner.py)
    summary["lowest_agl_m"] = min(agl) if agl else None  # the flown track's least height above the DEM [m]
    summary["lockstep"] = {"seed": options.seed, "planning_time_s": options.plan_cost.time_s,
                           "iterations_per_s": options.iterations_per_s, "sim_s": round(lock.clock(), 3)}
    track = np.array([[p["east_m"], p["north_m"]] for p in poses]).reshape(-1, 2)
    return FlightResult(
        summary=summary, targets_en_m=targets.reshape(-1, 2), confirmations=tuple(lock.confirmations),
        track_en_m=track, track_s=np.array([p["t_s"] for p in poses], dtype=float), flown_m=sup.odometer.flown_m,
        sim_s=lock.clock(), replans=sup.counters.replans, uploads=sup.counters.uploads,
        frames=sup.counters.frames_applied, entropy_reduction_bits=sup.prior_entropy_bits - sup.belief.entropy_bits(),
        prior=BeliefGrid.from_mission(mission).prob, final_belief=sup.belief.prob.copy(), plans_en_m=tuple(sup.plans),
        detections_en_m=np.array(sup.detections_en_m, dtype=float).reshape(-1, 2),
        iterations=tuple(summary["plan_iterations"]), run_dir=sup.store.run_dir if keep else None,
        last_mission_plan=sup.last_mission_plan if keep else None,
        confirmed=tuple(sup.beliefs.confirmed_targets()),
        funnels=target_funnels(frames, len(targets), lock.flown_at, lock.max_posterior))
