"""How long a planner may compute: a time, an iteration count, or both (like OMPL's termination conditions).

With both, the planner stops at whichever is reached first. An iteration count alone is
deterministic (the same plan on any machine); a time is what a flight can afford. Set in the
mission file (`planner.planning_time_s`, `planner.planning_iterations`), the service settings
(`replanning.*`, the same names) and on the command line (`--planning-time`, `--planning-iterations`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tigris_companion.config import Mission


@dataclass(frozen=True)
class PlanningLimit:
    time_s: float | None = None  # [s] of the planner's clock
    iterations: int | None = None

    def __post_init__(self) -> None:
        if self.time_s is None and self.iterations is None:
            raise ValueError("a planning limit needs a time, an iteration count or both")
        if self.time_s is not None and not (isinstance(self.time_s, (int, float)) and math.isfinite(self.time_s)
                                            and self.time_s > 0):
            raise ValueError(f"the planning time must be a positive finite number of seconds, got {self.time_s!r}")
        if self.iterations is not None and not (isinstance(self.iterations, int) and not isinstance(self.iterations, bool)
                                                and self.iterations > 0):
            raise ValueError(f"the planning iterations must be a positive integer, got {self.iterations!r}")

    def reached(self, iterations: int, elapsed_s: float) -> bool:
        """Whether a planner that did `iterations` in `elapsed_s` [s] must stop."""
        return ((self.iterations is not None and iterations >= self.iterations)
                or (self.time_s is not None and elapsed_s >= self.time_s))

    def fraction(self, iterations: int, elapsed_s: float) -> float:
        """How much of the limit is used (the larger share of the two), for a progress bar."""
        return max(0.0 if self.iterations is None else iterations / self.iterations,
                   0.0 if self.time_s is None else elapsed_s / self.time_s)

    @property
    def counts_iterations(self) -> bool:
        """True for an iteration count alone: progress and anytime checkpoints are then in iterations, else seconds."""
        return self.time_s is None

    def __str__(self) -> str:
        parts = ([] if self.time_s is None else [f"{self.time_s:g} s"]) + \
                ([] if self.iterations is None else [f"{self.iterations} iterations"])
        return " or ".join(parts)


def mission_planning_limit(mission: Mission) -> PlanningLimit:
    """The mission file's `planner.planning_time_s` and `planner.planning_iterations`."""
    return PlanningLimit(mission.planner.planning_time_s, mission.planner.planning_iterations)
