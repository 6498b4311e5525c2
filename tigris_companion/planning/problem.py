"""One planning problem: the belief, the camera and sensor, the vehicle and its limits.

Every planner and the common evaluator read the same `Problem`, built from a mission file
(and, in flight, from the current belief, pose and remaining budget).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tigris_companion import geometry
from tigris_companion.belief.camera import Camera
from tigris_companion.belief.coverage import Coverage, Seen
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.belief.reward import (DEFAULT_CONFIRM_THRESHOLD, LookArgs, RewardWeights, find_look, look_args,
                                            optimistic_look)
from tigris_companion.belief.sensing import Sensing
from tigris_companion.belief.sensor import SensorModel
from tigris_companion.config import Mission
from tigris_companion.planning.dubins import DubinsCurves


@dataclass
class Problem:
    mission: Mission
    belief: BeliefGrid
    start: np.ndarray  # (east_m, north_m, up_m, yaw_rad)
    budget_m: float
    confirm_threshold: float = DEFAULT_CONFIRM_THRESHOLD  # the service's: what the find objective aims at
    wind_en_m_s: tuple[float, float] = (0.0, 0.0)  # the air mass's velocity east, north: plans are trochoids in it
    camera: Camera = field(init=False)
    sensor: SensorModel = field(init=False)
    weights: RewardWeights = field(init=False)
    coverage: Coverage = field(init=False)
    dubins: DubinsCurves = field(init=False)
    look_args: LookArgs = field(init=False)

    def __post_init__(self):
        m = self.mission
        self.start = np.asarray(self.start, dtype=float)
        self.camera, self.sensor, self.coverage = Sensing.of(m, self.belief)
        self.weights = RewardWeights.from_config(m.reward)
        self.objective = m.reward.objective
        self.look_args = look_args(self.sensor, self.weights, self.objective, self.confirm_threshold)
        self.dubins = DubinsCurves(m.vehicle.min_turn_radius_m, np.radians(m.vehicle.max_climb_angle_deg))
        self.area_en_m = m.area_en_m
        self.wind_en_m_s = (float(self.wind_en_m_s[0]), float(self.wind_en_m_s[1]))
        if not math.hypot(*self.wind_en_m_s) < m.vehicle.airspeed_m_s:  # NaN too (autopilot/wind.py filters both)
            raise ValueError(f"wind {self.wind_en_m_s} m/s: not finite, or at or above the airspeed "
                             f"{m.vehicle.airspeed_m_s:g} m/s (no headway)")
        if self.wind_en_m_s != (0.0, 0.0):
            self.coverage = self.coverage.in_wind(self.wind_ratio_en)

    @classmethod
    def from_mission(cls, mission: Mission, start=None, belief: BeliefGrid | None = None, budget_m: float | None = None,
                     confirm_threshold: float = DEFAULT_CONFIRM_THRESHOLD,
                     wind_en_m_s: tuple[float, float] = (0.0, 0.0)) -> "Problem":
        """The problem at take-off: prior belief, the mission's start pose, the full budget; calm unless `wind_en_m_s`."""
        if start is None:
            s = mission.vehicle.start
            start = (s.east_m, s.north_m, s.alt_agl_m, s.yaw_rad)
        return cls(
            mission=mission,
            belief=belief if belief is not None else BeliefGrid.from_mission(mission),
            start=start,
            budget_m=mission.vehicle.budget_m if budget_m is None else budget_m,
            confirm_threshold=confirm_threshold,
            wind_en_m_s=wind_en_m_s,
        )

    @property
    def wind_ratio_en(self) -> tuple[float, float]:
        """The wind over the airspeed, east and north (|r| < 1: `__post_init__` sees to it)."""
        return geometry.wind_ratio(self.wind_en_m_s, self.mission.vehicle.airspeed_m_s)

    @property
    def altitude_band_m(self) -> tuple[float, float]:
        band = self.mission.vehicle.altitude_agl_m
        return band.min_m, band.max_m

    @property
    def spacing_m(self) -> float:
        return self.mission.planner.sample_spacing_m

    def look(self, values: np.ndarray, seen: Seen) -> tuple[np.ndarray, float]:
        """Values after and summed reward of one look at `seen` cells holding `values` along a path (numpy).

        Entropy: `values` are beliefs, the look optimistic. Find probability: unfound masses, with the
        problem's belief as the plan's starting one (belief/reward.py).
        """
        tpr, fpr = self.sensor.tpr(seen.range_m), self.sensor.fpr(seen.range_m, len(values))
        if self.objective == "find_probability":
            after, reward = find_look(values, self.belief.prob[seen.cells], tpr, fpr, self.confirm_threshold)
        else:
            after, reward = optimistic_look(values, tpr, self.weights, fpr)
        return after, float(reward.sum())

    def view_rewards(self, cells: np.ndarray, range_m: float) -> np.ndarray:
        """What viewing each of `cells` once at `range_m` from the problem's belief is worth (the informed
        sampler's weights). Entropy: the paper's optimistic look with FPR = 1 - TPR (Algorithm 2). Find
        probability: P(target) x TPR, the chance of a detection there."""
        prob = self.belief.prob[cells]
        tpr = self.sensor.tpr(np.full(len(cells), range_m))
        if self.objective == "find_probability":
            return prob * tpr
        return optimistic_look(prob, tpr, self.weights)[1]

    def within_area(self, poses: np.ndarray) -> bool:
        """True when every pose lies inside the search area widened by `area.margin_m`."""
        out = geometry.distance_outside_m(self.area_en_m, poses[:, 0], poses[:, 1])
        return bool(np.all(out <= self.mission.area.margin_m))
