"""Looking again at a possible sighting: a confirming pass, what a crew does before it goes home.

A *possible sighting* is a place where the detector has reported `look_again_detections` or
more detections within `observations.confirm_merge_m` of one another, that is not (yet) a
confirmed target. A target seen from afar, at a true-positive rate little better than chance,
gives several detections and as many misses, which can leave its cell's belief well short of
the confirmation threshold when the camera moves on; false alarms (a few percent of frames, at
random points of the footprint) seldom fall three times in one place. Once a sighting's last
detection is `look_again_after_s` of vehicle time old (the camera no longer looks there, and the
planner did not go back), the service flies a confirming pass over it, whatever the planner (the
survey too): a Dubins curve from the pose the aircraft reaches once the pass takes effect to a
run-in pose `RUN_IN_M` short of the place, heading at it, a straight run to `RUN_OUT_M` short of
it (a forward camera sees it from the cutoff down to its footprint's near edge along that run,
at the sensor's best ranges), and a Dubins curve back onto the plan where it was left. Each
sighting gets one pass; the pass costs budget as any flight does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tigris_companion.geometry import arc_length_m
from tigris_companion.planning.dubins import DubinsCurves

RUN_IN_M = 650.0  # the run-in pose lies this far short of the place [m]: just beyond the sensor cutoff
RUN_OUT_M = 120.0  # the run ends this far short of it [m]: the footprint's near edge has passed it


@dataclass(frozen=True)
class Sighting:
    east_m: float  # the detections' mean [m]
    north_m: float
    detections: int
    last_s: float  # vehicle time [s] of its last detection


class LookAgain:
    """Clusters the placed detections; `due` gives the sighting that needs a pass, `mark` remembers it was flown."""

    def __init__(self, min_detections: int, after_s: float, merge_m: float):
        self.min_detections, self.after_s, self.merge_m = min_detections, after_s, merge_m
        self.looked: list[tuple[float, float]] = []  # where passes went
        self._pass: tuple[np.ndarray, int] | None = None  # the last pass's path and its index back on the plan

    def sightings(self, detections: list[tuple[float, float, float]],
                  confirmed_en_m: list[tuple[float, float]]) -> list[Sighting]:
        """Clusters of (vehicle time [s], east [m], north [m]) detections of `min_detections` or more, far from
        confirmed targets and earlier passes, the most detected first."""
        clusters: list[list[tuple[float, float, float]]] = []
        for t, e, n in detections:
            home = next((c for c in clusters if math.hypot(e - c[0][1], n - c[0][2]) <= self.merge_m), None)
            (home.append if home is not None else lambda d: clusters.append([d]))((t, e, n))
        done = list(confirmed_en_m) + self.looked
        out = []
        for c in clusters:
            if len(c) < self.min_detections:
                continue
            e, n = float(np.mean([d[1] for d in c])), float(np.mean([d[2] for d in c]))
            if not any(math.hypot(e - x, n - y) <= self.merge_m for x, y in done):
                out.append(Sighting(e, n, len(c), max(d[0] for d in c)))
        return sorted(out, key=lambda s: -s.detections)

    def due(self, detections: list[tuple[float, float, float]], confirmed_en_m: list[tuple[float, float]],
            now_s: float) -> Sighting | None:
        """The most detected sighting whose last detection is `after_s` old, or None."""
        return next((s for s in self.sightings(detections, confirmed_en_m) if now_s - s.last_s >= self.after_s), None)

    def mark(self, sighting: Sighting) -> None:
        self.looked.append((sighting.east_m, sighting.north_m))

    def flying(self, path: np.ndarray, rejoin_index: int) -> None:
        """A pass is on its way to the vehicle: `path` (from `with_pass`) is back on the plan at `rejoin_index`."""
        self._pass = (path, rejoin_index)

    def in_pass(self, active) -> bool:
        """The verified path `active` (a Tracked) is the pass's and the aircraft is not yet back on the plan:
        no replan may cut it short (a periodic one at 60 s cut passes of 1 to 2 km before they reached
        the place)."""
        return self._pass is not None and active.poses_enu is self._pass[0] and active.progress.index < self._pass[1]


def pass_path(start: np.ndarray, sighting: Sighting, turn_radius_m: float, spacing_m: float) -> np.ndarray:
    """Dense poses (N, 4) of the confirming pass from `start` (east, north, up, yaw) back to `start`."""
    curves = DubinsCurves(turn_radius_m)
    east, north, up = float(start[0]), float(start[1]), float(start[2])
    heading = math.atan2(sighting.north_m - north, sighting.east_m - east)
    ux, uy = math.cos(heading), math.sin(heading)
    run_in = np.array([sighting.east_m - RUN_IN_M * ux, sighting.north_m - RUN_IN_M * uy, up, heading])
    run_out = np.array([sighting.east_m - RUN_OUT_M * ux, sighting.north_m - RUN_OUT_M * uy, up, heading])
    legs = [curves.sample(start, run_in, spacing_m), curves.sample(run_in, run_out, spacing_m),
            curves.sample(run_out, np.asarray(start, dtype=float), spacing_m)]
    return np.concatenate([legs[0], legs[1][1:], legs[2][1:]])


def with_pass(poses_enu: np.ndarray, progress_index: int, ahead_m: float, sighting: Sighting, turn_radius_m: float,
              spacing_m: float) -> tuple[np.ndarray, int]:
    """The dense path from the aircraft's progress on `poses_enu`: the plan to `ahead_m` further (where the
    pass takes effect), the pass, and the rest of the plan from where it was left; and the index on
    it where the pass is back on the plan."""
    s_m = arc_length_m(poses_enu)
    ahead = min(int(np.searchsorted(s_m, s_m[progress_index] + ahead_m)), len(poses_enu) - 1)
    detour = pass_path(poses_enu[ahead], sighting, turn_radius_m, spacing_m)
    lead = poses_enu[progress_index:ahead + 1]
    return np.concatenate([lead, detour[1:], poses_enu[ahead + 1:]]), len(lead) + len(detour) - 2
