"""One campaign trial: one planner flies one seeded search in lock-step, and the figures it is judged by.

`run_flight` is a pure function of its `FlightTask` (apart from the timings), so it runs the same in
this process, in a process pool or on a Dask worker. The flight itself is `lockstep.fly`; the
campaign passes it in, so that the bookkeeping can be tested with any function of the same shape.
"""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from tigris_companion.autopilot.wind import Wind
from tigris_companion.belief.coverage import sweep_pieces
from tigris_companion.bench.trial import warm_kernels
from tigris_companion.closed_loop.lockstep import FlightOptions, FlightResult, fly
from tigris_companion.closed_loop.planner import DEFAULT_ITERATIONS_PER_S, DEFAULT_PLANNING_LIMIT
from tigris_companion.closed_loop.team_flight import fly_team, team_arm
from tigris_companion.config import Mission, parse_mission
from tigris_companion.geometry import arc_length_m
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.problem import Problem

MASS_STEP_M = 100.0  # spacing of the prior-mass-seen curve along the flown track [m]

TRIAL_FIELDS = (
    "seed", "planner", "targets", "true_confirmed", "false_confirmations", "found", "first_true_flown_m",
    "first_true_t_s", "confirmations", "entropy_reduction_bits", "replans", "uploads", "frames", "flown_m", "sim_s",
    "prior_mass_seen", "in_view_frames", "closest_range_m", "first_in_view_flown_m", "true_detections",
    "first_detection_t_s", "max_posterior", "wall_s", "cpu_s", "crashed", "lowest_agl_m",
)
FUNNEL_FIELDS = ("in_view_frames", "closest_range_m", "first_in_view_flown_m", "true_detections", "first_detection_t_s",
                 "max_posterior")
MASS_FIELDS = ("seed", "planner", "flown_m", "prior_mass_seen")


@dataclass(frozen=True)
class FlightTask:
    """What one trial flies: the mission (as text, so that a cluster worker needs no file) and the flight options."""

    seed: int  # the trial seed: the hidden targets (the same for every planner), the camera and the planner
    planner: str
    mission_text: str
    mission_source: str  # where the text came from, for error messages
    targets: int | None = 1
    planning_limit: PlanningLimit = DEFAULT_PLANNING_LIMIT
    replan_period_s: float = 60.0
    iterations_per_s: float = DEFAULT_ITERATIONS_PER_S  # planner iterations per simulated second of planning
    sim_limit_s: float | None = None
    wind_m_s: float = 0.0  # a steady wind of this speed, from a direction drawn from the seed (`trial_wind_en_m_s`)
    team_loss: float = 0.0  # team arms: each datagram between the aircraft is lost with this probability

    def mission(self) -> Mission:
        """The mission flown; in wind its budget is flight time, the budget's metres at the airspeed (budget_s)."""
        mission = parse_mission(self.mission_text, source=self.mission_source)
        if self.wind_m_s == 0.0 or mission.vehicle.counts_flight_time:
            return mission
        v = mission.vehicle
        return mission.model_copy(update={"vehicle": v.model_copy(update={"budget_s": v.budget_m / v.airspeed_m_s})})

    @property
    def wind_en_m_s(self) -> tuple[float, float]:
        return trial_wind_en_m_s(self.seed, self.wind_m_s)


def trial_wind_en_m_s(seed: int, speed_m_s: float) -> tuple[float, float]:
    """The trial's steady wind east, north [m/s]: `speed_m_s` from a direction uniform over the compass, drawn
    from the seed (the same for every planner of a trial, and apart from the SITL's own draws)."""
    if speed_m_s == 0.0:
        return 0.0, 0.0
    wind = Wind.from_direction(float(np.random.default_rng([seed, 28]).uniform(0.0, 360.0)), speed_m_s, "trial")
    return wind.east_m_s, wind.north_m_s


@dataclass(frozen=True)
class FlightOutcome:
    row: dict  # one trials.csv row (TRIAL_FIELDS)
    mass_seen: tuple[tuple[float, float], ...]  # (distance flown [m], prior mass seen by then), from (0, 0)


def lockstep_fly(mission: Mission, task: FlightTask) -> FlightResult:
    """The real flight: `lockstep.fly` with the task's options; a team arm (NAME@N:COORDINATION) flies
    `team_flight.fly_team` with N aircraft at the task's team radio loss."""
    planner, team = team_arm(task.planner)
    options = FlightOptions(planner=planner, seed=task.seed, targets=task.targets,
                            planning_limit=task.planning_limit, iterations_per_s=task.iterations_per_s,
                            replan_period_s=task.replan_period_s, sim_limit_s=task.sim_limit_s,
                            mission_file=task.mission_source, wind_en_m_s=task.wind_en_m_s)
    if team is None:
        return fly(mission, options)
    return fly_team(mission, options, dataclasses.replace(team, loss=task.team_loss))


def track_poses(track_en_m: np.ndarray, up_m: float, wind_ratio_en: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """(N, 4) poses (east, north, up, yaw) along a flown track (N, 2+); up from a third column when it has one.
    The yaw is the heading that flies each step's course in the wind `wind_ratio_en` (the wind over the
    airspeed): the course itself in calm air, crabbed into the wind otherwise."""
    t = np.asarray(track_en_m, dtype=float)
    up = t[:, 2] if t.shape[1] > 2 else np.full(len(t), float(up_m))
    step = np.diff(t[:, :2], axis=0)
    yaw = np.arctan2(step[:, 1], step[:, 0])
    if wind_ratio_en != (0.0, 0.0):  # air velocity = ground velocity - wind: sin(crab) = -(course x wind) / airspeed
        cross = np.cos(yaw) * wind_ratio_en[1] - np.sin(yaw) * wind_ratio_en[0]
        yaw = yaw + np.arcsin(np.clip(-cross, -1.0, 1.0))
    yaw = np.append(yaw, yaw[-1]) if len(yaw) else np.zeros(len(t))
    return np.column_stack([t[:, 0], t[:, 1], up, yaw])


def prior_mass_seen(problem: Problem, track_en_m: np.ndarray, step_m: float = MASS_STEP_M) -> tuple[np.ndarray, np.ndarray]:
    """Distances flown [m] and the share of the prior mass in cells the footprint covered by then.

    The footprint is the mission camera's, level, sliding along each step of the track, and cells
    count within the sensor cutoff (the coverage sweep of belief/coverage.py). As the targets are
    drawn in proportion to the prior, the share is the chance that a target was in view: the
    ceiling of P(found) at that distance.
    """
    poses = track_poses(track_en_m, problem.start[2], problem.wind_ratio_en)
    if len(poses) < 2:
        return np.zeros(1), np.zeros(1)
    prior = problem.belief.prob
    total = float(prior[problem.belief.inside].sum())
    flown = arc_length_m(poses)
    marks = np.append(np.arange(step_m, flown[-1], step_m), flown[-1])
    seen = np.zeros(prior.size, dtype=bool)
    mass = [0.0]
    first = 0
    for mark in marks:
        last = int(np.searchsorted(flown, mark, side="right")) - 1  # the last pose reached by `mark`
        if last > first:
            cells, _ = sweep_pieces(poses[first:last], poses[first + 1:last + 1], problem.coverage.kernel_args)
            seen[cells] = True
            first = last
        mass.append(float(prior[seen].sum()) / total)
    return np.concatenate([[0.0], marks]), np.array(mass)


def team_mass_seen(problem: Problem, tracks: tuple[np.ndarray, ...], times_s: tuple[np.ndarray, ...],
                   step_s: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """`prior_mass_seen` of several aircraft: the team's distance flown [m] (the sum of theirs) and the share
    of the prior mass in cells any footprint covered by then, every `step_s` of simulated time."""
    poses = [track_poses(t, problem.start[2], problem.wind_ratio_en) for t in tracks]
    flown = [arc_length_m(p) if len(p) > 1 else np.zeros(len(p)) for p in poses]
    prior = problem.belief.prob
    total = float(prior[problem.belief.inside].sum())
    seen = np.zeros(prior.size, dtype=bool)
    first = [0] * len(poses)
    at, mass = [0.0], [0.0]
    end = max(float(t[-1]) for t in times_s if len(t))
    for mark in np.append(np.arange(step_s, end, step_s), end):
        team_m = 0.0
        for k, (p, t) in enumerate(zip(poses, times_s)):
            last = int(np.searchsorted(t, mark, side="right")) - 1
            if last > first[k]:
                cells, _ = sweep_pieces(p[first[k]:last], p[first[k] + 1:last + 1], problem.coverage.kernel_args)
                seen[cells] = True
                first[k] = last
            team_m += float(flown[k][max(last, 0)]) if len(flown[k]) else 0.0
        at.append(team_m)
        mass.append(float(prior[seen].sum()) / total)
    return np.array(at), np.array(mass)


def _confirmation_list(confirmations) -> str:
    """`flown_m:t_s:true_target` per confirmation, in time order, joined by ';' (true_target -1: false)."""
    return ";".join(f"{c.flown_m:.1f}:{c.t_s:.1f}:{c.true_target}" for c in confirmations)


def _cpu_s() -> float:
    """CPU time [s] of this process and of its finished children (a flight may run the SITL in one)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def run_flight(task: FlightTask, fly: Callable = lockstep_fly) -> FlightOutcome:
    """Fly `task` with `fly(mission, task)` and turn its result into a trials.csv row and a mass-seen curve."""
    wall0, cpu0 = time.monotonic(), _cpu_s()
    mission = task.mission()
    result = fly(mission, task)
    wall_s, cpu_s = time.monotonic() - wall0, _cpu_s() - cpu0
    confirmations = sorted(result.confirmations, key=lambda c: c.t_s)
    true = [c for c in confirmations if c.true_target >= 0]
    problem = Problem.from_mission(mission, wind_en_m_s=task.wind_en_m_s)
    if len(result.tracks_en_m) > 1:
        at_m, mass = team_mass_seen(problem, result.tracks_en_m, result.tracks_s)
    else:
        at_m, mass = prior_mass_seen(problem, result.track_en_m)
    row = {
        "seed": task.seed,
        "planner": task.planner,
        "targets": len(result.targets_en_m),
        "true_confirmed": len({c.true_target for c in true}),
        "false_confirmations": len(confirmations) - len(true),
        "found": int(bool(true)),
        "first_true_flown_m": f"{true[0].flown_m:.1f}" if true else "",
        "first_true_t_s": f"{true[0].t_s:.1f}" if true else "",
        "confirmations": _confirmation_list(confirmations),
        "entropy_reduction_bits": f"{result.entropy_reduction_bits:.3f}",
        "replans": result.replans,
        "uploads": result.uploads,
        "frames": result.frames,
        "flown_m": f"{result.flown_m:.1f}",
        "sim_s": f"{result.sim_s:.1f}",
        "prior_mass_seen": f"{mass[-1]:.6f}",
        **funnel_fields(result.funnels),
        "wall_s": f"{wall_s:.2f}",
        "cpu_s": f"{cpu_s:.2f}",
        "crashed": int(result.summary.get("crash") is not None),  # hit the ground (the SITL over a mission's terrain)
        "lowest_agl_m": "" if (low := result.summary.get("lowest_agl_m")) is None else f"{low:.1f}",  # over terrain
    }
    return FlightOutcome(row, tuple((float(a), float(m)) for a, m in zip(at_m, mass)))


def funnel_fields(funnels) -> dict:
    """The trial's funnel over its hidden targets: frames with one in view, the closest range, the distance
    flown when one was first in view, true detections, the highest belief near one ('' where none was)."""
    if not funnels:
        return {k: "" for k in FUNNEL_FIELDS}
    first = min(f.first_in_view_flown_m for f in funnels)
    closest = min(f.closest_range_m for f in funnels)
    detected = min(f.first_detection_t_s for f in funnels)
    return {"in_view_frames": sum(f.in_view_frames for f in funnels),
            "closest_range_m": f"{closest:.1f}" if np.isfinite(closest) else "",
            "first_in_view_flown_m": f"{first:.1f}" if np.isfinite(first) else "",
            "true_detections": sum(f.true_detections for f in funnels),
            "first_detection_t_s": f"{detected:.1f}" if np.isfinite(detected) else "",
            "max_posterior": f"{max(f.max_posterior for f in funnels):.4f}"}


def warm_flight(task: FlightTask) -> None:
    """Compile (or load) the planner and coverage kernels of `task`'s mission into the on-disk cache."""
    warm_kernels(Problem.from_mission(task.mission()), task.seed)
