"""Evaluators written from the paper's definitions alone (numpy, no compiled code), for the tests to check against.

The brute force re-implements the piece evaluator's model (paper, "Estimating Edge Rewards"): the
path is cut into pieces of `eval_piece_m`; the start pose's frame is scored first; along each
piece the camera takes a frame every metre (the footprint projected from the four image corners
at the pose's own yaw and height), each cell keeps its minimum range over the piece, and gets one
update at that range unless the piece's end frame sees it; the end frame then updates its cells
at their ranges from the end pose. Updates are the optimistic measurement of equation (3).

`brute_force_frames` re-implements the frame evaluator: a frame every airspeed / frame-rate
metres of arc length, each one update of the cells it sees at their own ranges.
"""

from __future__ import annotations

import weakref

import numpy as np

from tigris_companion.belief.camera import body_to_enu, in_convex
from tigris_companion.belief.coverage import Coverage
from tigris_companion.belief.reward import optimistic_look
from tigris_companion.geometry import arc_length_m
from tigris_companion.planning.evaluate import pieces
from tigris_companion.planning.problem import Problem


def resample(poses: np.ndarray, step_m: float = 1.0) -> np.ndarray:
    """Poses at every `step_m` of arc length (and the last pose), interpolated linearly (yaw unwrapped)."""
    s = arc_length_m(poses)
    at = np.append(np.arange(0.0, s[-1], step_m), s[-1])
    yaw = np.unwrap(poses[:, 3])
    return np.column_stack([np.interp(at, s, poses[:, k]) for k in range(3)] + [np.interp(at, s, yaw)])


_CELL_HEIGHTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # a Coverage's, while it lives


def _cell_heights_amsl_m(coverage: Coverage) -> np.ndarray:
    """The ground at every cell centre, one point at a time."""
    if coverage not in _CELL_HEIGHTS:
        east, north = coverage.grid.centres_en_m()
        _CELL_HEIGHTS[coverage] = np.array([coverage.ground.height_or_top_amsl_m(e, n) for e, n in zip(east, north)])
    return _CELL_HEIGHTS[coverage]


def relief_frame(coverage: Coverage, pose, pitch_rad: float = 0.0, roll_rad: float = 0.0) -> dict[int, float]:
    """{cell: slant range} of one frame over the DEM, a ray per cell: the cells whose centres, on the ground
    (`Terrain.height_or_top_amsl_m`, from the Python Terrain), project into the image within the cutoff
    (`Camera.uv_of_ray_body`, the inverse of the camera's rays)."""
    ground, camera, cutoff = coverage.ground, coverage.camera, coverage.cutoff_m
    east0, north0, up, yaw = (float(v) for v in pose[:4])
    east, north = coverage.grid.centres_en_m()
    near = np.flatnonzero(((east - east0) ** 2 + (north - north0) ** 2 <= cutoff**2) & coverage.inside.ravel())
    cam_amsl = up + ground.height_or_top_amsl_m(east0, north0)
    heights = _cell_heights_amsl_m(coverage)[near]
    d = np.column_stack([east[near] - east0, north[near] - north0, heights - cam_amsl])
    body = d @ body_to_enu(yaw, pitch_rad, roll_rad)  # R^T d, row-wise
    th = camera.pitch_from_nadir_rad
    depth = body @ np.array([np.sin(th), 0.0, -np.cos(th)])
    with np.errstate(divide="ignore", invalid="ignore"):
        u, v = camera.uv_of_ray_body(body)
    rng = np.linalg.norm(d, axis=1)
    ok = (depth > 0) & (np.abs(u) <= 1.0) & (np.abs(v) <= 1.0) & (rng <= cutoff)
    return dict(zip(near[ok].tolist(), rng[ok].tolist()))


def frame(problem: Problem, pose: np.ndarray) -> dict[int, float]:
    """{cell: slant range} of one level frame: cell centres inside the corner polygon and the cutoff (over a
    DEM: `relief_frame`)."""
    if problem.coverage.ground is not None:
        return relief_frame(problem.coverage, pose)
    g = problem.belief.geometry
    cutoff = problem.sensor.cutoff_m
    # The image's corners on the ground, not cut at the cutoff (which would shave the disc's edge).
    corners = problem.camera.footprint_en_m(pose[0], pose[1], pose[2], pose[3], cutoff_m=1e6)
    (lo_e, lo_n), (hi_e, hi_n) = corners.min(axis=0), corners.max(axis=0)
    sw_e, sw_n = g.south_west_en_m
    cols = np.arange(max(int((lo_e - sw_e) // g.cell_size_m) - 1, 0), min(int((hi_e - sw_e) // g.cell_size_m) + 2, g.shape[1]))
    rows = np.arange(max(int((lo_n - sw_n) // g.cell_size_m) - 1, 0), min(int((hi_n - sw_n) // g.cell_size_m) + 2, g.shape[0]))
    jj, ii = np.meshgrid(cols, rows)
    east, north = sw_e + (jj.ravel() + 0.5) * g.cell_size_m, sw_n + (ii.ravel() + 0.5) * g.cell_size_m
    idx = ii.ravel() * g.shape[1] + jj.ravel()
    rng = np.sqrt((east - pose[0]) ** 2 + (north - pose[1]) ** 2 + pose[2] ** 2)
    ok = in_convex(corners, east, north) & (rng <= cutoff) & problem.belief.inside.ravel()[idx]
    return dict(zip(idx[ok].tolist(), rng[ok].tolist()))


def look(problem: Problem, belief: np.ndarray, seen: dict[int, float]) -> float:
    if not seen:
        return 0.0
    cells = np.fromiter(seen, dtype=np.int64)
    ranges = np.array([seen[c] for c in cells.tolist()])
    after, reward = optimistic_look(belief[cells], problem.sensor.tpr(ranges), problem.weights)
    belief[cells] = after
    return float(reward.sum())


def brute_force_reward(problem: Problem, poses: np.ndarray, piece_m: float, step_m: float = 1.0) -> float:
    """The piece model, evaluated from frames every metre (module docstring).

    The path is cut where the evaluator cuts it (`pieces`: the cut is part of the model's
    definition, and the reward depends on it), then each piece is resampled every metre.
    Sampled frames see a cell up to `step_m` after the continuous footprint's near edge left it, so
    ranges come out a little long and the reward low: by about 0.1 % at 1 m on iros2022 plans
    (the error halves with the step; docs/planning.md).
    """
    belief = problem.belief.prob.ravel().astype(float).copy()
    total = look(problem, belief, frame(problem, poses[0]))
    for piece in pieces(poses, piece_m):
        fine = resample(piece, step_m)
        end_frame = frame(problem, fine[-1])
        swept: dict[int, float] = {}
        for pose in fine:
            for c, r in frame(problem, pose).items():
                if r < swept.get(c, np.inf):
                    swept[c] = r
        total += look(problem, belief, {c: r for c, r in swept.items() if c not in end_frame})
        total += look(problem, belief, end_frame)
    return total


def brute_force_frames(problem: Problem, poses: np.ndarray, frame_rate_hz: float) -> float:
    """The frame evaluator's model: a frame every airspeed / frame_rate metres of arc length, from the start."""
    spacing_m = problem.mission.vehicle.airspeed_m_s / frame_rate_hz
    s = arc_length_m(poses)
    at = np.arange(0.0, s[-1] + 1e-9, spacing_m)
    yaw = np.unwrap(poses[:, 3])
    shots = np.column_stack([np.interp(at, s, poses[:, k]) for k in range(3)] + [np.interp(at, s, yaw)])
    belief = problem.belief.prob.ravel().astype(float).copy()
    return sum(look(problem, belief, frame(problem, pose)) for pose in shots)
