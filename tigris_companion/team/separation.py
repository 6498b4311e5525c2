"""Deconfliction: does a plan pass another aircraft's within a separation, at about the same time (pure numpy)?

Both paths are flown at their speed from their start times (`PeerPlan.times_s`). A conflict is
a pair of positions, one on each path, closer than `horizontal_m` over the ground and
`vertical_m` in height, at times less than `time_s` apart: the window covers the difference
between when a plan says an aircraft will be somewhere and when it gets there (wind, turns
flown wide, a late upload). Paths are compared at points every `step_m` or closer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tigris_companion.team.wire import PeerPlan


@dataclass(frozen=True)
class Separation:
    horizontal_m: float = 150.0
    vertical_m: float = 30.0
    time_s: float = 30.0


@dataclass(frozen=True)
class Conflict:
    origin: str  # the other aircraft
    after_s: float  # from the own plan's start to the closest pair [s]
    horizontal_m: float
    vertical_m: float
    east_m: float
    north_m: float

    def line(self) -> str:
        return (f"plan crosses {self.origin}'s {self.horizontal_m:.0f} m away, {self.vertical_m:.0f} m apart in height, "
                f"{self.after_s:.0f} s ahead")


def resample(plan: PeerPlan, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(times [s], positions (N, 3)) along the plan, at most `step_m` apart."""
    xyz = plan.poses_enu_m
    t = plan.times_s()
    s = (t - t[0]) * plan.speed_m_s
    at = np.linspace(0.0, s[-1], max(2, int(np.ceil(s[-1] / step_m)) + 1))
    return np.interp(at, s, t), np.column_stack([np.interp(at, s, xyz[:, k]) for k in range(3)])


def first_conflict(own: PeerPlan, others: list[PeerPlan], sep: Separation, step_m: float = 20.0) -> Conflict | None:
    """The earliest conflict of `own` with any of `others` (None: none)."""
    t_own, p_own = resample(own, step_m)
    found: Conflict | None = None
    for other in others:
        t_o, p_o = resample(other, step_m)
        near_t = np.abs(t_own[:, None] - t_o[None, :]) < sep.time_s
        h = np.hypot(p_own[:, None, 0] - p_o[None, :, 0], p_own[:, None, 1] - p_o[None, :, 1])
        v = np.abs(p_own[:, None, 2] - p_o[None, :, 2])
        bad = near_t & (h < sep.horizontal_m) & (v < sep.vertical_m)
        if not bad.any():
            continue
        i, j = np.argwhere(bad)[0]  # the earliest along the own plan
        c = Conflict(other.origin, float(t_own[i] - t_own[0]), float(h[i, j]), float(v[i, j]),
                     float(p_own[i, 0]), float(p_own[i, 1]))
        if found is None or c.after_s < found.after_s:
            found = c
    return found
