"""The two evaluators every planner's path is scored by: pieces (the paper's model) and frames (the camera's).

`evaluate_path` (pieces): the path's dense poses are re-cut into pieces of `eval_piece_m` along
the curve (default: the extend distance). The start pose's frame is scored first, then each
piece in turn with the edge-reward rule (sliding footprint at r_min, then the piece's end
frame), each from the belief the earlier pieces left. So planners are compared on the same
reward, whatever their own edges; but the figure depends on where the path is cut (a cell seen
by two pieces counts twice, at r_min).

`evaluate_frames` (frames): the path scored the way the camera sees it. Frames are taken at the
camera's frame rate along the dense path (default 2 per second of flight at the mission's
airspeed, from the start pose on); each frame is one optimistic Bayes update (equation (3)) of
every cell it sees, at that cell's own slant range, from the belief the earlier frames left (with
the find objective, each frame a look of belief/reward.py). A property of the path alone: it does not depend on how the path is cut into edges.
"""

from __future__ import annotations

import numpy as np

from tigris_companion.belief.coverage import level_frame_kernel
from tigris_companion.belief.reward import path_look
from tigris_companion.geometry import arc_length_m
from tigris_companion.planning.problem import Problem
from tigris_companion.planning.tree import Tree

FRAME_RATE_HZ = 2.0  # the frame evaluator's default camera frame rate [1/s]
EVALUATORS = ("pieces", "frames")


def pieces(poses: np.ndarray, piece_m: float) -> list[np.ndarray]:
    """Split dense poses at every `piece_m` of arc length (pieces share their end poses)."""
    s = arc_length_m(poses)
    cuts = [0]
    next_cut = piece_m
    for k in range(1, len(poses)):
        if s[k] >= next_cut - 1e-9 or k == len(poses) - 1:
            cuts.append(k)
            next_cut = s[k] + piece_m
    return [poses[a : b + 1] for a, b in zip(cuts[:-1], cuts[1:]) if b > a]


def evaluate_path(problem: Problem, poses: np.ndarray, piece_m: float | None = None) -> float:
    """The common reward of a path given as dense poses (N, 4) starting at the problem's start."""
    piece_m = problem.mission.eval_piece_m if piece_m is None else piece_m
    tree = Tree(problem)
    node = 0
    for piece in pieces(np.asarray(poses, dtype=float), piece_m):
        node = tree.add_edge(node, piece, 0.0, edge_reward=True)
    return float(tree.reward[node])


def frame_poses(poses: np.ndarray, spacing_m: float) -> np.ndarray:
    """Poses every `spacing_m` of arc length along dense poses (N, 4), from the first; linear between poses."""
    s = arc_length_m(poses)
    at = np.arange(0.0, s[-1] + 1e-9, spacing_m)
    yaw = np.unwrap(poses[:, 3])
    return np.column_stack([np.interp(at, s, poses[:, k]) for k in range(3)] + [np.interp(at, s, yaw)])


def evaluate_frames(problem: Problem, poses: np.ndarray, frame_rate_hz: float = FRAME_RATE_HZ) -> float:
    """The frame evaluator's reward (module docstring) of dense poses (N, 4) starting at the problem's start."""
    spacing_m = problem.mission.vehicle.airspeed_m_s / frame_rate_hz
    prior = np.ascontiguousarray(problem.belief.prob, dtype=float).ravel()
    values = prior.copy()  # beliefs, or unfound masses (belief/reward.py)
    cov, look = problem.coverage.kernel_args, problem.look_args
    total = 0.0
    for pose in frame_poses(np.asarray(poses, dtype=float), spacing_m):
        cells, ranges = level_frame_kernel(pose, cov)
        after, reward = path_look(values[cells], cells, prior, ranges, look)
        values[cells] = after
        total += reward
    return float(total)


def evaluate(problem: Problem, poses: np.ndarray, evaluator: str) -> float:
    """The reward of dense poses under `evaluator` ("pieces" or "frames")."""
    if evaluator == "pieces":
        return evaluate_path(problem, poses)
    if evaluator == "frames":
        return evaluate_frames(problem, poses)
    raise ValueError(f"unknown evaluator {evaluator!r}; choose one of {', '.join(EVALUATORS)}")
