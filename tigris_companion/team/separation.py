"""Deconfliction: does a plan pass another aircraft's within a separation, at about the same time (pure numpy)?

Both paths are flown at their speed from their start times (`PeerPlan.times_s`). A conflict is
a pair of positions, one on each path, closer than `horizontal_m` over the ground and
`vertical_m` in height, at times less than `time_s` apart: the window covers the difference
between when a plan says an aircraft will be somewhere and when it gets there (wind, turns
flown wide, a late upload). Paths are compared at points every `step_m` or closer, over the own
plan's next `horizon_s` (bounded work: MAX_SAMPLES points a path, whatever a peer sends).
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


MAX_SAMPLES = 1000  # per path and check: the pairwise check is MAX_SAMPLES^2 at most, whatever a plan's length


def resample(plan: PeerPlan, step_m: float, from_s: float, to_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(times [s], positions (N, 3)) along the plan between vehicle times `from_s` and `to_s`, `step_m`
    apart or as close as MAX_SAMPLES allow (empty when the plan is not flown then)."""
    xyz = plan.poses_enu_m
    t = plan.times_s()
    lo, hi = max(from_s, t[0]), min(to_s, t[-1])
    if hi < lo:
        return np.empty(0), np.empty((0, 3))
    n = int(min(MAX_SAMPLES, max(2, np.ceil((hi - lo) * plan.speed_m_s / step_m) + 1)))
    at = np.linspace(lo, hi, n)
    return at, np.column_stack([np.interp(at, t, xyz[:, k]) for k in range(3)])


def first_conflict(own: PeerPlan, others: list[PeerPlan], sep: Separation, step_m: float = 20.0,
                   horizon_s: float = 600.0, after_s: float = 0.0) -> Conflict | None:
    """The earliest conflict of `own` with any of `others` between `after_s` and `horizon_s` from its start
    (None: none). `after_s`: the part already committed, which no new plan can change."""
    start = own.start_unix_s
    t_own, p_own = resample(own, step_m, start + after_s, start + max(horizon_s, after_s))
    found: Conflict | None = None
    for other in others:
        t_o, p_o = resample(other, step_m, start - sep.time_s, start + horizon_s + sep.time_s)
        if not len(t_o) or not len(t_own):
            continue
        near_t = np.abs(t_own[:, None] - t_o[None, :]) < sep.time_s
        h = np.hypot(p_own[:, None, 0] - p_o[None, :, 0], p_own[:, None, 1] - p_o[None, :, 1])
        v = np.abs(p_own[:, None, 2] - p_o[None, :, 2])
        bad = near_t & (h < sep.horizontal_m) & (v < sep.vertical_m)
        if not bad.any():
            continue
        i, j = np.argwhere(bad)[0]  # the earliest along the own plan
        c = Conflict(other.origin, float(t_own[i] - start), float(h[i, j]), float(v[i, j]),
                     float(p_own[i, 0]), float(p_own[i, 1]))
        if found is None or c.after_s < found.after_s:
            found = c
    return found
