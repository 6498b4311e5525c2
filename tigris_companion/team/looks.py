"""The other aircraft's plans as looks to come: the optimistic update the tree uses, along their paths.

Before a plan, the belief it starts from is updated as if the camera of each aircraft ranked
before this one (`ahead_of`: the aircraft ids in order) had already seen what its current plan
sweeps in the next `horizon_s` (from now on, at its speed), each cell at its closest slant range,
with the optimistic measurement of the planner's reward (belief/reward.py `look_kernel`: a target
expected where the belief is at or above 0.5, none elsewhere). So a cell an aircraft ahead will see
in the next minutes is worth little now: the planner goes elsewhere. The service's own belief is not
touched; only the plan's copy is.

Why a ranking (prioritised, sequential planning) and not every aircraft yielding to every other:
the aircraft replan at about the same times, each from the others' last plans. Where two plans
both promised a place, both aircraft then left it to the other, and nobody went: measured on the
default mission (docs/closed-loop.md, "Several aircraft"), a target seen at long range was never
looked at again. With the ranking the first aircraft plans as if alone and each next one fills in
around those before it, which cannot leave a place to nobody.
"""

from __future__ import annotations

import numpy as np

from tigris_companion.belief.coverage import Coverage
from tigris_companion.belief.reward import LookArgs, look_kernel
from tigris_companion.team.wire import PeerPlan


def ahead_of(own_id: str, plans: dict[str, PeerPlan]) -> list[PeerPlan]:
    """The plans of the aircraft ranked before `own_id` (ids in string order), the ones it yields to."""
    return [plans[origin] for origin in sorted(plans) if origin < own_id]


def ahead(plan: PeerPlan, now_unix_s: float, horizon_s: float) -> np.ndarray:
    """The dense poses (N, 4: east, north, up, yaw) of the plan from `now_unix_s` to `horizon_s` later."""
    t = plan.times_s()
    xyz = plan.poses_enu_m
    lo, hi = max(now_unix_s, t[0]), min(now_unix_s + horizon_s, t[-1])
    if hi <= lo:
        return np.empty((0, 4))
    keep = (t > lo) & (t < hi)
    at = np.concatenate([[lo], t[keep], [hi]])
    pts = np.column_stack([np.interp(at, t, xyz[:, k]) for k in range(3)])
    d = np.diff(pts[:, :2], axis=0)
    yaw = np.arctan2(d[:, 1], d[:, 0])
    return np.column_stack([pts, np.concatenate([yaw, yaw[-1:]])])


def with_looks_to_come(prob: np.ndarray, plans: list[PeerPlan], now_unix_s: float, horizon_s: float,
                       coverage: Coverage, look: LookArgs) -> tuple[np.ndarray, int]:
    """A copy of the belief `prob` after the looks the `plans` promise; and how many cells they touch."""
    out = np.array(prob, dtype=float)
    touched = 0
    for plan in plans:
        poses = ahead(plan, now_unix_s, horizon_s)
        if len(poses) < 2:
            continue
        seen = coverage.edge(poses)
        if len(seen.cells):
            out[seen.cells] = look_kernel(out[seen.cells], seen.range_m, look)[0]
            touched += len(seen.cells)
    return out, touched
