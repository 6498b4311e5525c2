"""Run a campaign: every planner flies the same seeded searches in lock-step, resumable, on any executor.

Trial k flies seed S + k with every planner (paired trials: the same hidden targets, drawn from
the prior). Each finished flight is appended to the output folder at once, so a campaign stopped
with Ctrl-C resumes where it was; the report (table.md, found.png) is rewritten as flights arrive.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from tigris_companion.bench import execute, iros2022
from tigris_companion.bench.runner import BenchSummary
from tigris_companion.closed_loop import campaign_report
from tigris_companion.closed_loop.calibration import Calibration, calibration_key
from tigris_companion.closed_loop.campaign_store import CampaignStore
from tigris_companion.closed_loop.campaign_trial import MASS_STEP_M, FlightOutcome, FlightTask, run_flight, warm_flight
from tigris_companion.closed_loop.planner import DEFAULT_ITERATIONS_PER_S, DEFAULT_PLANNING_LIMIT
from tigris_companion.closed_loop.team_flight import team_arm
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.progress import trial_bar

PROTOCOLS = (iros2022.NAME,)  # --protocol: a mission per seed instead of one mission file
REPORT_EVERY = 10  # flights between rewrites of table.md and found.png


@dataclass(frozen=True)
class CampaignConfig:
    planners: tuple[str, ...]
    trials: int
    first_seed: int
    out: Path
    mission_text: str | None = None  # the mission file's text (None with a protocol)
    mission_source: str = "<mission>"
    protocol: str | None = None
    jobs: int = 1
    cluster: str | None = None
    cluster_timeout_s: float = 30.0
    targets: int | None = 1
    planning_limit: PlanningLimit = DEFAULT_PLANNING_LIMIT
    replan_period_s: float = 60.0
    iterations_per_s: float = DEFAULT_ITERATIONS_PER_S
    sim_limit_s: float | None = None
    calibration: Calibration | None = None  # equal CPU (closed_loop/calibration.py); None: equal iterations
    wind_m_s: float = 0.0  # each trial's steady wind speed, from a direction its seed draws (campaign_trial.py)
    team_loss: float = 0.0  # team arms (NAME@N:COORDINATION): each datagram between the aircraft lost with this

    def seeds(self) -> range:
        return range(self.first_seed, self.first_seed + self.trials)

    def task(self, seed: int, planner: str) -> FlightTask:
        if self.protocol is not None:
            text, source = iros2022.scenario(seed).text, f"{self.protocol} scenario {seed}"
        else:
            text, source = self.mission_text, self.mission_source
        return FlightTask(seed, planner, text, source, self.targets, self.planning_limit, self.replan_period_s,
                          self.rate(planner), self.sim_limit_s, self.wind_m_s, self.team_loss)

    def rate(self, arm: str) -> float:
        """The arm's planner iterations per simulated second: the calibrated count over the planning time
        (equal CPU), else `iterations_per_s` for all (equal iterations)."""
        key = calibration_key(team_arm(arm)[0])
        if self.calibration is None or key not in self.calibration.iterations:
            return self.iterations_per_s
        return self.calibration.iterations[key] / self.planning_limit.time_s

    def tasks(self) -> list[FlightTask]:
        """Seed by seed, so that an interrupted campaign leaves complete pairs."""
        return [self.task(seed, planner) for seed in self.seeds() for planner in self.planners]

    def manifest(self) -> dict:
        sha = None if self.mission_text is None else hashlib.sha256(self.mission_text.encode()).hexdigest()
        return {"protocol": self.protocol, "mission": None if self.protocol else self.mission_source,
                "mission_sha256": sha, "targets": self.targets, "planning_time_s": self.planning_limit.time_s,
                "planning_iterations": self.planning_limit.iterations,
                "replan_period_s": self.replan_period_s, "iterations_per_s": self.iterations_per_s,
                "compute": "equal-iterations" if self.calibration is None else "equal-cpu",
                "calibration": None if self.calibration is None else self.calibration.to_json(),
                "sim_limit_s": self.sim_limit_s, "wind_m_s": self.wind_m_s, "team_loss": self.team_loss,
                "mass_step_m": MASS_STEP_M,
                "first_seed": self.first_seed,
                "trials": self.trials, "planners": list(self.planners)}


def run_campaign(cfg: CampaignConfig, fly: Callable | None = None, show_progress: bool | None = None,
                 on_result: Callable[[FlightOutcome], None] | None = None) -> BenchSummary:
    """Fly the trials not yet in `cfg.out`/trials.csv, then write table.md and found.png.

    `fly(mission, task)` replaces the lock-step flight (None: `lockstep.fly`); it must be picklable
    for a pool or a cluster.
    """
    store = CampaignStore(cfg.out, cfg.manifest())
    tasks = cfg.tasks()
    todo = [t for t in tasks if (t.seed, t.planner) not in store.done]
    fn = run_flight if fly is None else functools.partial(run_flight, fly=fly)
    warm = warm_flight if fly is None else None
    ran = 0
    with trial_bar(len(tasks), len(tasks) - len(todo), "campaign", show_progress) as bar:
        def consume(outcome: FlightOutcome) -> None:
            nonlocal ran
            store.append(outcome)
            ran += 1
            if on_result is not None:
                on_result(outcome)
            bar.update(1)
            if ran % REPORT_EVERY == 0:
                campaign_report.write(cfg)

        execute.drain(execute.run_all(todo, cfg.jobs, cfg.cluster, cfg.cluster_timeout_s, fn, warm), consume)
    table, plot = campaign_report.write(cfg)
    return BenchSummary(ran, len(tasks) - len(todo), table, plot)
