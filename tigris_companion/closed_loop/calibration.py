"""Equal compute: each tree search's iterations per plan, set so that every planner spends the same CPU.

A lock-step flight gives every plan a fixed iteration budget (deterministic whatever the machine's
load), but one TIGRIS iteration costs about twice a RIG-tree one: equal iterations are not equal
compute. `calibrate` measures, on this machine, the CPU seconds of the mission's first plan with the
reference planner at its budget (the median of `REPEATS` plans, seeds 0, 1, ...), then finds for
every other tree search the iteration count whose plan costs the same (a secant on log CPU against
log iterations, up to `ROUNDS` rounds, until a plan costs within `TOLERANCE` of the target). The counts are fixed before the first flight and recorded in
the campaign's campaign.json; a resumed campaign reuses them. Coverage patterns (the survey, the
lawnmower) have no iterations: their paths cost no search. A NAME-once arm plans as NAME does; a
NAME+find arm (another reward objective) is calibrated on its own (`calibration_key`).
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

from tigris_companion.bench.trial import warm_kernels
from tigris_companion.config import Mission
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import run_planner
from tigris_companion.planning.planners import FLAT, ONCE, TREE_SEARCHES, arm_mission, parse_arm
from tigris_companion.planning.problem import Problem

REPEATS = 5  # plans per measurement (their median)
ROUNDS = 6  # secant rounds for each other planner, at most
TOLERANCE = 0.05  # a count whose plan costs within 5 % of the reference's CPU ends the rounds
# (three rounds of three plans left RIG-tree 37 % over TIGRIS's CPU beside a busy machine's other work)
REFERENCE = "tigris"


@dataclass(frozen=True)
class Calibration:
    """Iterations per plan of each tree search, and the CPU seconds a plan cost at them."""

    iterations: dict[str, int]
    cpu_s: dict[str, float]

    def to_json(self) -> dict:
        return {"reference": REFERENCE, "iterations": self.iterations,
                "cpu_s": {k: round(v, 4) for k, v in self.cpu_s.items()}}

    @classmethod
    def from_json(cls, doc: dict) -> Calibration:
        return cls({k: int(v) for k, v in doc["iterations"].items()}, {k: float(v) for k, v in doc["cpu_s"].items()})


def plan_cpu_s(problem: Problem, planner: str, iterations: int) -> float:
    """The median CPU seconds [s] of `REPEATS` plans of `iterations`, this process's CPU clock."""
    spent = []
    for seed in range(REPEATS):
        t0 = time.process_time()
        run_planner(problem, planner, seed=seed, limit=PlanningLimit(time_s=None, iterations=iterations))
        spent.append(time.process_time() - t0)
    return statistics.median(spent)


def calibration_key(arm: str) -> str:
    """Which calibrated count an arm flies: NAME-once and NAME+flat plan as NAME; NAME and NAME+find have their own."""
    return arm.removesuffix(ONCE).removesuffix(FLAT)


def calibrate(mission: Mission, arms: tuple[str, ...], reference_iterations: int,
              cost: Callable[[Problem, str, int], float] = plan_cpu_s,
              wind_en_m_s: tuple[float, float] = (0.0, 0.0)) -> Calibration:
    """The iterations of each tree search among `arms` for the CPU of `reference_iterations` of TIGRIS;
    `cost(problem, planner, iterations)` measures a plan (the CPU clock, `plan_cpu_s`). In a wind, the arms
    that plan in it (all but NAME+calm) are measured planning in it."""
    problem = Problem.from_mission(mission, wind_en_m_s=wind_en_m_s)
    warm_kernels(problem, 0)
    keys = sorted({calibration_key(a) for a in arms if parse_arm(a).planner in TREE_SEARCHES} | {REFERENCE})
    target = cost(problem, REFERENCE, reference_iterations)
    iterations, cpu = {REFERENCE: reference_iterations}, {REFERENCE: target}
    for key in (k for k in keys if k != REFERENCE):
        a = parse_arm(key)
        planner = a.planner
        arm_problem = Problem.from_mission(arm_mission(mission, key), wind_en_m_s=wind_en_m_s if a.wind else (0.0, 0.0))
        n, c = reference_iterations, cost(arm_problem, planner, reference_iterations)
        points = [(n, c)]
        for _ in range(ROUNDS):
            if abs(math.log(points[-1][1] / target)) <= math.log1p(TOLERANCE):
                break
            if len(points) == 1 or points[-1][0] == points[-2][0]:
                n = max(1, round(n * target / c))  # CPU about proportional to iterations at first
            else:
                (n0, c0), (n1, c1) = points[-2], points[-1]
                slope = (math.log(c1) - math.log(c0)) / (math.log(n1) - math.log(n0)) if c1 > 0 and c0 > 0 else 1.0
                n = max(1, round(n1 * (target / c1) ** (1.0 / max(slope, 0.2))))
            c = cost(arm_problem, planner, n)
            points.append((n, c))
        n, c = min(points, key=lambda p: abs(math.log(p[1] / target)))
        iterations[key], cpu[key] = n, c
    return Calibration(iterations, cpu)
