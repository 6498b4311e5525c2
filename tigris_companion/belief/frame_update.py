"""One camera frame into the belief grid (pure numpy; updates the grid in place).

The inputs are pure values: the `Pose` the vehicle had at the capture time and the frame's
`Detection`s (the observation feed parses them, `feed/wire.py`; the service poses them,
`service/observations.py`).
Given the vehicle pose and attitude at the capture time:
1. the footprint: the cells whose centres the image covers within the sensor cutoff, each at
   its slant range (`Coverage.frame`);
2. each detection's (u, v) ray is cast to the ground (`Camera.rays_body`, then
   `Camera.ground_points` on flat ground, `Coverage.cast` onto the mission's DEM); a ray above
   the horizon, beyond the cutoff, or landing outside the search area is not placed;
3. the cells holding a placed detection get a positive measurement, every other footprint
   cell a negative one, each with the sensor's TPR at the range from the camera to the cell's
   centre and the FPR of the mission's false-positive form (`SensorModel.tpr`, `.fpr`: the paper's
   1 - TPR, or the per-frame rate over the footprint's cell count), as the planner's reward uses
   them (`posterior`, folded in log-odds so that frames commute: `BeliefGrid.fold`). Several
   detections in one cell are one measurement.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from tigris_companion.belief.camera import body_to_enu
from tigris_companion.belief.coverage import Coverage
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.belief.sensor import SensorModel, entropy_bits, log_likelihood_ratio


@dataclass(frozen=True)
class Detection:
    """One detection: normalised image coordinates u, v in [-1, 1], detector score in [0, 1]."""

    u: float
    v: float
    score: float
    label: str

    def to_json(self) -> dict:
        return {"u": self.u, "v": self.v, "score": self.score, "label": self.label}


@dataclass(frozen=True)
class Pose:
    """Where the vehicle was at `time_unix_s` (vehicle clock): ENU position [m] and attitude [rad].

    yaw_rad is ENU (0 = east, counter-clockwise); pitch nose up +; roll right wing down +
    (the conventions of tigris_companion.belief.camera).
    """

    time_unix_s: float
    east_m: float
    north_m: float
    up_m: float
    yaw_rad: float
    pitch_rad: float
    roll_rad: float

    @property
    def frame_pose(self) -> tuple[float, float, float, float]:
        """(east_m, north_m, up_m, yaw_rad), the pose `Coverage.frame` takes."""
        return (self.east_m, self.north_m, self.up_m, self.yaw_rad)

    @property
    def position_enu_m(self) -> tuple[float, float, float]:
        return (self.east_m, self.north_m, self.up_m)

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, doc: dict) -> "Pose":
        return cls(**{k: float(doc[k]) for k in cls.__dataclass_fields__})


@dataclass(frozen=True)
class PlacedDetection:
    detection: Detection
    east_m: float  # where its ray meets the ground [m]
    north_m: float
    cell: int  # flat index of the belief cell holding it
    range_m: float  # slant range from the camera to that point [m]


@dataclass(frozen=True)
class UnplacedDetection:
    detection: Detection
    reason: str  # "low score", "camera not above the ground", "above the horizon", "beyond the sensor cutoff",
    # "outside the search area"


@dataclass(frozen=True)
class FrameUpdate:
    """What one frame did to the belief."""

    footprint_cells: int  # area cells the footprint covers within the cutoff
    cells_updated: int  # footprint cells plus detection cells
    positive_cells: tuple[int, ...]  # flat indices that got a positive measurement
    placed: tuple[PlacedDetection, ...]
    unplaced: tuple[UnplacedDetection, ...]
    entropy_before_bits: float  # whole grid
    entropy_after_bits: float

    @property
    def outside_area(self) -> bool:
        """True when the frame said nothing about any cell of the search area."""
        return self.cells_updated == 0

    @property
    def entropy_drop_bits(self) -> float:
        return self.entropy_before_bits - self.entropy_after_bits

    def to_json(self) -> dict:
        return {
            "footprint_cells": self.footprint_cells,
            "cells_updated": self.cells_updated,
            "positive_cells": list(self.positive_cells),
            "placed": [{"u": p.detection.u, "v": p.detection.v, "score": p.detection.score, "label": p.detection.label,
                        "east_m": round(p.east_m, 3), "north_m": round(p.north_m, 3), "cell": p.cell,
                        "range_m": round(p.range_m, 3)} for p in self.placed],
            "unplaced": [{"u": u.detection.u, "v": u.detection.v, "reason": u.reason} for u in self.unplaced],
            "entropy_before_bits": self.entropy_before_bits,
            "entropy_after_bits": self.entropy_after_bits,
        }


def place_detections(coverage: Coverage, belief: BeliefGrid, cutoff_m: float, pose: Pose,
                     detections: tuple[Detection, ...] | list[Detection], min_score: float = 0.0,
                     ) -> tuple[list[PlacedDetection], list[UnplacedDetection]]:
    """Cast each detection's ray to the ground and find its cell."""
    placed: list[PlacedDetection] = []
    unplaced: list[UnplacedDetection] = []
    keep = [d for d in detections if d.score >= min_score]
    unplaced += [UnplacedDetection(d, "low score") for d in detections if d.score < min_score]
    if pose.up_m <= 0:
        return placed, unplaced + [UnplacedDetection(d, "camera not above the ground") for d in keep]
    if not keep:
        return placed, unplaced
    camera = coverage.camera
    rotation = body_to_enu(pose.yaw_rad, pose.pitch_rad, pose.roll_rad)
    u = np.array([d.u for d in keep])
    v = np.array([d.v for d in keep])
    rays = camera.rays_body(u, v) @ rotation.T
    # Cut at the cutoff: a ray meeting the ground farther away is not placed anyway.
    if coverage.kernel_args.relief:
        ground, slant = coverage.cast(pose.east_m, pose.north_m, pose.up_m, rays, cutoff_m)
    else:
        ground = camera.ground_points(pose.position_enu_m, rotation, u, v, cutoff_m)
        with np.errstate(divide="ignore", invalid="ignore"):
            slant = np.where(rays[:, 2] < 0, pose.up_m / -rays[:, 2], np.inf) * np.linalg.norm(rays, axis=1)
    cells = belief.geometry.cell_index(np.where(np.isfinite(ground[:, 0]), ground[:, 0], 0.0),
                                       np.where(np.isfinite(ground[:, 1]), ground[:, 1], 0.0))
    for k, d in enumerate(keep):
        if not rays[k, 2] < 0 and not np.isfinite(slant[k]):  # over relief a ray upward can meet a hillside
            unplaced.append(UnplacedDetection(d, "above the horizon"))
        elif slant[k] > cutoff_m:
            unplaced.append(UnplacedDetection(d, "beyond the sensor cutoff"))
        elif cells[k] < 0 or not belief.inside[cells[k]]:
            unplaced.append(UnplacedDetection(d, "outside the search area"))
        else:
            placed.append(PlacedDetection(d, float(ground[k, 0]), float(ground[k, 1]), int(cells[k]), float(slant[k])))
    return placed, unplaced


def apply_frame(belief: BeliefGrid, coverage: Coverage, sensor: SensorModel, pose: Pose,
                detections: tuple[Detection, ...] | list[Detection], *, min_score: float = 0.0) -> FrameUpdate:
    """Update `belief` in place with one frame seen from `pose`; return what changed.

    Detections scoring below `min_score` count as no detection.
    """
    before = belief.entropy_bits()
    if pose.up_m <= 0:  # on the ground: the footprint model does not apply
        _, unplaced = place_detections(coverage, belief, sensor.cutoff_m, pose, detections, min_score)
        return FrameUpdate(0, 0, (), (), tuple(unplaced), before, before)
    seen = coverage.frame(pose.frame_pose, pitch_rad=pose.pitch_rad, roll_rad=pose.roll_rad)
    placed, unplaced = place_detections(coverage, belief, sensor.cutoff_m, pose, detections, min_score)
    positive = np.unique(np.array([p.cell for p in placed], dtype=np.int64))
    negative = ~np.isin(seen.cells, positive)
    cells = np.concatenate([seen.cells[negative], positive])
    pos_range = coverage.ranges_m(pose.frame_pose, positive)
    ranges = np.concatenate([seen.range_m[negative], pos_range])
    detected = np.concatenate([np.zeros(int(negative.sum()), dtype=bool), np.ones(len(positive), dtype=bool)])
    old = belief.prob[cells]
    belief.fold(cells, log_likelihood_ratio(sensor.tpr(ranges), detected, sensor.fpr(ranges, len(seen.cells))))
    new = belief.prob[cells]
    after = before - float(entropy_bits(old).sum()) + float(entropy_bits(new).sum())
    return FrameUpdate(len(seen.cells), len(cells), tuple(int(c) for c in positive), tuple(placed), tuple(unplaced),
                       before, after)
