"""Ground truth of the simulated world: targets drawn from the mission's prior, and the
simulated forward camera that sees them (pure numpy; randomness passed in).

Targets (``draw_targets``), with ``rng = np.random.default_rng(seed)``:
- ``count=None`` (default): one independent Bernoulli draw per grid cell inside the search
  area with that cell's prior probability - exactly the independent-cells world the belief
  grid assumes;
- ``count=N``: N cells drawn with replacement in proportion to their prior probability.
Each target sits at a uniformly random point of its cell, on the ground: the mission's DEM if it
has one (bilinear, as `terrain.ground.Terrain` samples it), else the plane up = 0.

Camera (``CameraSim.capture``): the mission's pinhole camera. The telemetry attitude the
service geolocates with is the airframe's; the camera's true attitude differs from it by a
Gaussian error per axis and frame (`attitude_error_deg` RMS, default 1 degree), so a placed
detection lands some metres off, as in the air. Seen from that true pose, a target whose ray
falls inside the image and whose slant range is within the sensor's cutoff is detected with
probability TPR(range). False detections follow the mission's sensor model:
- `per_frame` (a detector): a Poisson number per frame, `false_alarms_per_frame` on average, at
  uniformly random points of the footprint within the cutoff;
- `paper` (FPR = 1 - TPR per cell, what the iros2022 protocol assumes): every grid cell whose
  centre is in view within the cutoff and which holds no target yields one with probability
  1 - TPR(range to the cell centre), at a random point of the cell that is in view (the centre
  if none of a few tries is).
Image coordinates carry Gaussian noise (`uv_noise` RMS, normalised units) and are clipped to
the image. Every detection carries normalised image coordinates (u, v) in the convention of
``tigris_companion.belief.camera`` (u -1 left .. +1 right, v -1 top .. +1 bottom, (0, 0) on the
optical axis), a score in [0.5, 1) and a label. All randomness comes from the `rng` passed in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tigris_companion.belief.camera import body_to_enu
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.belief.sensing import Sensing
from tigris_companion.config import Mission

_FALSE_POSITION_TRIES = 8
ATTITUDE_ERROR_DEG = 1.0  # RMS per axis, camera attitude against the telemetry's
UV_NOISE = 0.005  # RMS of the image coordinates [normalised]: about 2 px of a 800 px image


@dataclass(frozen=True)
class Targets:
    """Ground-truth targets: positions [m] in the mission's local frame, and their cells."""

    east_m: np.ndarray
    north_m: np.ndarray
    cell: np.ndarray  # flat BeliefGrid index of each target

    def __len__(self) -> int:
        return int(self.east_m.size)


def draw_targets(grid: BeliefGrid, rng: np.random.Generator, count: int | None = None) -> Targets:
    """Targets from the prior (see the module docstring for the rule)."""
    inside = np.flatnonzero(grid.inside)
    p = grid.prob[inside]
    if count is None:
        cells = inside[rng.random(inside.size) < p]
    else:
        cells = rng.choice(inside, size=int(count), replace=True, p=p / p.sum())
    s = grid.geometry.cell_size_m
    east = grid.centres_east_m[cells] + (rng.random(cells.size) - 0.5) * s
    north = grid.centres_north_m[cells] + (rng.random(cells.size) - 0.5) * s
    return Targets(east, north, cells.astype(np.int64))


@dataclass(frozen=True)
class CameraPose:
    """Where the camera is: local east/north [m], height [m] above the ground under it, and body attitude.

    heading_rad is from north, clockwise (MAVLink); roll right wing down +, pitch nose up +.
    """

    east_m: float
    north_m: float
    up_m: float
    roll_rad: float
    pitch_rad: float
    heading_rad: float

    def rotation(self) -> np.ndarray:
        """Body (forward-left-up) -> ENU."""
        return body_to_enu(np.pi / 2 - self.heading_rad, self.pitch_rad, self.roll_rad)

    def perturbed(self, rng: np.random.Generator, error_rad: float) -> "CameraPose":
        """This pose with a Gaussian error of RMS `error_rad` [rad] on each attitude angle."""
        d_roll, d_pitch, d_heading = rng.normal(0.0, error_rad, 3) if error_rad > 0 else (0.0, 0.0, 0.0)
        return CameraPose(self.east_m, self.north_m, self.up_m, self.roll_rad + d_roll, self.pitch_rad + d_pitch,
                          self.heading_rad + d_heading)


@dataclass(frozen=True)
class SimulatedDetection:
    """What the simulated camera saw: the feed's detection fields and the truth behind it."""

    u: float
    v: float
    score: float
    label: str
    target: int  # index into Targets, or -1 for a false detection (truth only, never sent)
    range_m: float  # slant range to the detected ground point (truth only)


class CameraSim:
    """The simulated forward camera over a set of targets."""

    def __init__(self, mission: Mission, grid: BeliefGrid, targets: Targets, label: str = "person",
                 attitude_error_deg: float = ATTITUDE_ERROR_DEG, uv_noise: float = UV_NOISE):
        self.camera, self.sensor, _ = Sensing.of(mission, grid)
        self.grid = grid
        self.targets = targets
        self.label = label
        self.attitude_error_rad = float(np.radians(attitude_error_deg))
        self.uv_noise = float(uv_noise)
        self._target_cells = set(int(c) for c in targets.cell)
        inside = np.flatnonzero(grid.inside)
        self._cells = inside
        self._cell_e = grid.centres_east_m[inside]
        self._cell_n = grid.centres_north_m[inside]
        self.ground = mission.ground
        self._target_ground_m = self.ground_m(targets.east_m, targets.north_m)
        self._cell_ground_m = self.ground_m(self._cell_e, self._cell_n)

    def ground_m(self, east_m, north_m) -> np.ndarray:
        """The ground's height [m] at points above the DEM's lowest sample (`Terrain.heights_or_top_amsl_m`); 0 when flat."""
        if self.ground is None:
            return np.zeros(np.shape(east_m))
        return self.ground.heights_or_top_amsl_m(east_m, north_m) - self.ground.lowest_amsl_m

    def project(self, pose: CameraPose, east_m, north_m, ground_m=None):
        """Image coordinates (u, v), slant range [m] and an in-view mask of ground points (their heights
        `ground_m`, `ground_m(east_m, north_m)` if not given; the camera is `pose.up_m` above the ground under it)."""
        r = pose.rotation()
        if ground_m is None:
            ground_m = self.ground_m(east_m, north_m)
        camera_m = pose.up_m + float(self.ground_m(pose.east_m, pose.north_m))
        d = np.stack([np.asarray(east_m, float) - pose.east_m, np.asarray(north_m, float) - pose.north_m,
                      np.asarray(ground_m, float) - camera_m], axis=-1)
        body = d @ r  # ENU -> body: R^T d, row-wise
        th = self.camera.pitch_from_nadir_rad
        depth = body @ np.array([np.sin(th), 0.0, -np.cos(th)])
        safe = np.where((depth > 1e-6)[..., None], body, np.array([1.0, 0.0, -1.0]))
        u, v = self.camera.uv_of_ray_body(safe)
        rng_m = np.linalg.norm(d, axis=-1)
        ok = (depth > 1e-6) & (np.abs(u) <= 1.0) & (np.abs(v) <= 1.0) & (rng_m <= self.sensor.cutoff_m)
        return u, v, rng_m, ok

    def capture(self, telemetry_pose: CameraPose, rng: np.random.Generator) -> list[SimulatedDetection]:
        """One frame's detections (true and false), in no particular order, from the pose the telemetry reports."""
        return self.capture_and_view(telemetry_pose, rng)[0]

    def capture_and_view(self, telemetry_pose: CameraPose, rng: np.random.Generator
                         ) -> tuple[list[SimulatedDetection], list[tuple[int, float]]]:
        """`capture`'s detections, and the targets in the frame's footprint within the sensor cutoff,
        detected or not: (target index, slant range [m]) each (truth only, never sent)."""
        pose = telemetry_pose.perturbed(rng, self.attitude_error_rad)
        out: list[SimulatedDetection] = []
        in_view: list[tuple[int, float]] = []
        t = self.targets
        if len(t):
            u, v, r, ok = self.project(pose, t.east_m, t.north_m, self._target_ground_m)
            idx = np.flatnonzero(ok)
            in_view = [(int(k), float(r[k])) for k in idx]
            hit = rng.random(idx.size) < self.sensor.tpr(r[idx])
            out += [self._detection(rng, u[k], v[k], int(k), r[k]) for k in idx[hit]]
        if self.sensor.false_alarms_per_frame is None:
            out += self._paper_false(pose, rng)
        else:
            out += self._poisson_false(pose, rng, self.sensor.false_alarms_per_frame)
        return out, in_view

    def _detection(self, rng: np.random.Generator, u: float, v: float, target: int, range_m: float) -> SimulatedDetection:
        nu, nv = np.clip(np.array([u, v], dtype=float) + rng.normal(0.0, self.uv_noise, 2), -1.0, 1.0) \
            if self.uv_noise > 0 else (u, v)
        return SimulatedDetection(float(nu), float(nv), float(rng.uniform(0.5, 1.0)), self.label, target, float(range_m))

    def _poisson_false(self, pose: CameraPose, rng: np.random.Generator, rate: float) -> list[SimulatedDetection]:
        """A Poisson(`rate`) number of false detections at uniform points of the footprint within the cutoff."""
        count = int(rng.poisson(rate))
        if count == 0:
            return []
        # over relief a point can lie higher than the ground under the camera: the whole cutoff disc
        reach_m = self.sensor.cutoff_m if self.ground is not None else np.sqrt(max(self.sensor.cutoff_m**2 - pose.up_m**2, 0.0))
        lo = np.array([pose.east_m, pose.north_m]) - reach_m
        hi = lo + 2.0 * reach_m
        out: list[SimulatedDetection] = []
        tries = 0
        while len(out) < count and tries < 256 * count:  # rejection sampling over the cutoff circle's square
            tries += 1
            e, n = lo + rng.random(2) * (hi - lo)
            u, v, r, ok = self.project(pose, np.array([e]), np.array([n]))
            if ok[0]:
                out.append(self._detection(rng, u[0], v[0], -1, r[0]))
        return out

    def _paper_false(self, pose: CameraPose, rng: np.random.Generator) -> list[SimulatedDetection]:
        """The paper's per-cell coin: each empty cell in view yields one with probability 1 - TPR."""
        out: list[SimulatedDetection] = []
        cutoff2 = self.sensor.cutoff_m**2 - (pose.up_m**2 if self.ground is None else 0.0)
        near = np.flatnonzero((self._cell_e - pose.east_m) ** 2 + (self._cell_n - pose.north_m) ** 2 <= cutoff2)
        u, v, r, ok = self.project(pose, self._cell_e[near], self._cell_n[near], self._cell_ground_m[near])
        idx = [k for k in np.flatnonzero(ok) if int(self._cells[near[k]]) not in self._target_cells]
        if not idx:
            return out
        idx = np.asarray(idx)
        false = idx[rng.random(idx.size) < 1.0 - self.sensor.tpr(r[idx])]
        s = self.grid.geometry.cell_size_m
        for k in false:
            fu, fv, fr = float(u[k]), float(v[k]), float(r[k])
            for _ in range(_FALSE_POSITION_TRIES):
                e = self._cell_e[near[k]] + (rng.random() - 0.5) * s
                n = self._cell_n[near[k]] + (rng.random() - 0.5) * s
                pu, pv, pr, pok = self.project(pose, np.array([e]), np.array([n]))
                if pok[0]:
                    fu, fv, fr = float(pu[0]), float(pv[0]), float(pr[0])
                    break
            out.append(self._detection(rng, fu, fv, -1, fr))
        return out
