"""Stretches of a plan and the two mission regions they are written into (pure).

A receding horizon: the vehicle holds only the next stretch of the plan (``horizon_m`` of path,
at most a region's items), ending in NAV_LOITER_UNLIM, and the service writes the next one as
it is flown.

On an autopilot that writes an upload into the mission it flies, item by item (ArduPilot), a
new stretch is written where the aircraft is not flying: the mission is home and two regions
of ``region_items`` slots (``Slots``). The aircraft flies one region, which ends in its loiter
and never runs into the other; a stretch is written into the other region with a partial
write, read back, and only then made current. Until then the vehicle flies the verified
stretch it had, whatever became of the transfer. Slots after a stretch's loiter hold copies
of that loiter (the first upload) or what an earlier stretch left there: never reached.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from tigris_companion.autopilot.messages import MissionItem
from tigris_companion.autopilot.mission_items import MissionOptions, mission_body
from tigris_companion.autopilot.plan_file import PlanFile


@dataclass(frozen=True)
class Stretch:
    """The items of one stretch of a plan path, numbered from 0, and where each waypoint lies on the path."""

    items: list[MissionItem]  # DO_CHANGE_SPEED, the chord waypoints, NAV_LOITER_UNLIM
    path_index: list[int | None]  # per item: the index of its pose on the plan path (None: no point on it)
    start_index: int  # the stretch runs from this pose of the plan path ...
    end_index: int  # ... to this one, where its loiter begins
    final: bool  # it ends where the plan does

    def numbered_from(self, first_seq: int) -> list[MissionItem]:
        return [item.with_seq(first_seq + k) for k, item in enumerate(self.items)]


def cut_stretch(plan: PlanFile, options: MissionOptions, start_index: int, horizon_m: float,
                max_items: int) -> Stretch:
    """The stretch of ``plan.poses_enu`` from ``start_index`` to ``horizon_m`` [m] of path further (or the
    plan's end), shortened until its items fit in ``max_items``."""
    poses = plan.poses_enu
    start = min(max(start_index, 0), len(poses) - 2)
    s_m = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poses[start:, :2], axis=0), axis=1))])
    end = start + max(int(np.searchsorted(s_m, horizon_m, side="right")) - 1, 1)
    end = min(end, len(poses) - 1)
    while True:
        stretch = _stretch(plan, options, start, end)
        if len(stretch.items) <= max_items or end - start <= 1:
            return stretch
        end = start + max((end - start) * 3 // 4, 1)


def _stretch(plan: PlanFile, options: MissionOptions, start: int, end: int) -> Stretch:
    part = dataclasses.replace(plan, poses_enu=plan.poses_enu[start : end + 1])
    items, keep = mission_body(part, options, first_seq=0)
    index: list[int | None] = [None] + [start + k for k in keep] + [None]
    return Stretch(items, index, start, end, end == len(plan.poses_enu) - 1)


@dataclass(frozen=True)
class Slots:
    """Home (``base`` slots: 1 on ArduPilot, which keeps home at seq 0) and two regions of ``region_items``."""

    base: int
    region_items: int

    def start(self, region: int) -> int:
        return self.base + region * self.region_items

    @property
    def count(self) -> int:
        return self.base + 2 * self.region_items

    def region_of(self, seq: int) -> int | None:
        if not self.base <= seq < self.count:
            return None
        return (seq - self.base) // self.region_items

    def filled(self, region: int, stretch: Stretch) -> list[MissionItem]:
        """A region holding ``stretch``, its free slots copies of the stretch's loiter."""
        items = stretch.numbered_from(self.start(region))
        loiter = items[-1]
        return items + [loiter.with_seq(self.start(region) + k) for k in range(len(items), self.region_items)]

    def whole(self, home: list[MissionItem], stretch: Stretch) -> list[MissionItem]:
        """The first upload: home, ``stretch`` in region 0, and every slot after it a copy of its loiter."""
        first = self.filled(0, stretch)
        loiter = first[-1]
        return list(home[: self.base]) + first + [loiter.with_seq(self.start(1) + k) for k in range(self.region_items)]
