"""The search tree: nodes with poses, costs, cumulative rewards, and path-dependent beliefs.

What a node keeps per cell is the objective's value (belief/reward.py): the belief for the
entropy reward, the unfound mass for the find probability; both start from the prior.

A node stores only the cells its own edge and frame updated (sorted indices and posteriors),
as a slice of two flat buffers. The belief a node's path has produced is read by applying its
ancestors' updates from the root down (the deepest update of a cell wins), and the prior holds
the rest. No node copies the grid: the dense scratch arrays are one per tree, not per node.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from tigris_companion.belief.coverage import edge_minus_frame_kernel, level_frame_kernel
from tigris_companion.belief.reward import path_look
from tigris_companion.jit import njit
from tigris_companion.planning.problem import Problem


class TreeState(NamedTuple):
    """The tree's arrays the compiled path belief reads (`Tree.kernel_state`)."""

    parent: np.ndarray  # (capacity,) parent node, -1 for the root
    start: np.ndarray  # node k updated cell_buf[start[k]:stop[k]] to prob_buf[start[k]:stop[k]]
    stop: np.ndarray
    cell_buf: np.ndarray  # int32 cell indices
    prob_buf: np.ndarray  # their values after the node (posteriors, or unfound masses)
    prior: np.ndarray  # (cells,) P(target) before any node (the plan's starting belief)
    value: np.ndarray  # (cells,) scratch: the path's posteriors, valid where mark == stamp[0]
    mark: np.ndarray  # (cells,) int64 scratch
    stamp: np.ndarray  # (1,) int64, bumped per call so `mark` never needs clearing


class EdgeScore(NamedTuple):
    """What flying an edge after a node brings: the cumulative reward, the updated cells (sorted), their posteriors."""

    reward: float
    cells: np.ndarray
    probs: np.ndarray


@njit
def _path_beliefs(node, cells_a, cells_b, state):
    """P(target) of two cell lists after the path root -> `node` (node -1: the prior); `state` a `TreeState`."""
    parent, start, stop, cell_buf, prob_buf = state.parent, state.start, state.stop, state.cell_buf, state.prob_buf
    prior, value, mark, stamp = state.prior, state.value, state.mark, state.stamp
    stamp[0] += 1
    st = stamp[0]
    depth = 0
    k = node
    while k >= 0:
        depth += 1
        k = parent[k]
    path = np.empty(depth, dtype=np.int64)
    k = node
    for d in range(depth - 1, -1, -1):
        path[d] = k
        k = parent[k]
    for d in range(depth):  # root first, so the deepest update of a cell is applied last
        k = path[d]
        for u in range(start[k], stop[k]):
            c = cell_buf[u]
            value[c] = prob_buf[u]
            mark[c] = st
    out_a = np.empty(cells_a.shape[0])
    for q in range(cells_a.shape[0]):
        c = cells_a[q]
        out_a[q] = value[c] if mark[c] == st else prior[c]
    out_b = np.empty(cells_b.shape[0])
    for q in range(cells_b.shape[0]):
        c = cells_b[q]
        out_b[q] = value[c] if mark[c] == st else prior[c]
    return out_a, out_b


@njit
def _union(cells_a, probs_a, cells_b, probs_b):
    """Sorted union of two sorted cell lists with their values; b's value wins a shared cell."""
    n = cells_a.shape[0] + cells_b.shape[0]
    cells = np.empty(n, dtype=np.int64)
    probs = np.empty(n)
    i = j = k = 0
    while i < cells_a.shape[0] or j < cells_b.shape[0]:
        if j >= cells_b.shape[0] or (i < cells_a.shape[0] and cells_a[i] < cells_b[j]):
            cells[k], probs[k] = cells_a[i], probs_a[i]
            i += 1
        else:
            if i < cells_a.shape[0] and cells_a[i] == cells_b[j]:
                i += 1
            cells[k], probs[k] = cells_b[j], probs_b[j]
            j += 1
        k += 1
    return cells[:k], probs[:k]


@njit
def score_edge_kernel(parent, parent_reward, edge, edge_reward, cov, look, state):
    """Tree.score_edge compiled: an `EdgeScore`.

    `cov` is `Coverage.kernel_args`, `look` `Problem.look_args`, `state` `Tree.kernel_state`.
    """
    cells_n, range_n = level_frame_kernel(edge[edge.shape[0] - 1], cov)
    if edge_reward:  # the edge leaves the end frame's cells to the frame: the two sets are disjoint
        cells_e, range_e = edge_minus_frame_kernel(edge, cells_n, cov)
    else:
        cells_e, range_e = np.empty(0, dtype=np.int64), np.empty(0)
    p_e, p_n = _path_beliefs(parent, cells_e, cells_n, state)
    after_e, r_e = path_look(p_e, cells_e, state.prior, range_e, look)
    after_n, r_n = path_look(p_n, cells_n, state.prior, range_n, look)
    cells, probs = _union(cells_e, after_e, cells_n, after_n)
    return EdgeScore(parent_reward + r_e + r_n, cells, probs)


class Tree:
    def __init__(self, problem: Problem, capacity: int = 4096):
        self.problem = problem
        self.pose = np.empty((capacity, 4))
        self.cost_m = np.empty(capacity)
        self.reward = np.empty(capacity)
        self.parent = np.empty(capacity, dtype=np.int64)
        self.closed = np.empty(capacity, dtype=bool)
        self._start = np.empty(capacity, dtype=np.int64)  # node k updated cell_buf[_start[k]:_stop[k]]
        self._stop = np.empty(capacity, dtype=np.int64)
        self._cell_buf = np.empty(64 * capacity, dtype=np.int32)
        self._prob_buf = np.empty(64 * capacity)
        self._used = 0
        self.edges: list[np.ndarray] = []  # dense poses of each node's incoming edge
        self.size = 0
        prior = problem.belief.prob
        if prior.size >= 2**31:
            raise ValueError(f"a grid of {prior.size} cells is too large for int32 cell indices")
        self._prior = np.ascontiguousarray(prior, dtype=float)
        self._value = np.empty(prior.size)
        self._mark = np.zeros(prior.size, dtype=np.int64)
        self._stamp = np.zeros(1, dtype=np.int64)
        self._refresh_state()
        root = np.asarray(problem.start, dtype=float)
        reward, cells, probs = self.score_edge(-1, root[None, :], edge_reward=False)
        self._append(root, 0.0, reward, -1, False, root[None, :], cells, probs)

    def _refresh_state(self) -> None:
        """`kernel_state`: the arrays `_path_beliefs` reads, rebuilt whenever a buffer grows."""
        self.kernel_state = TreeState(self.parent, self._start, self._stop, self._cell_buf, self._prob_buf, self._prior,
                                      self._value, self._mark, self._stamp)

    def _append(self, pose, cost_m, reward, parent, closed, edge, cells, probs) -> int:
        if self.size == len(self.cost_m):
            grow = len(self.cost_m)
            self.pose = np.concatenate([self.pose, np.empty((grow, 4))])
            self.cost_m = np.concatenate([self.cost_m, np.empty(grow)])
            self.reward = np.concatenate([self.reward, np.empty(grow)])
            self.parent = np.concatenate([self.parent, np.empty(grow, dtype=np.int64)])
            self.closed = np.concatenate([self.closed, np.empty(grow, dtype=bool)])
            self._start = np.concatenate([self._start, np.empty(grow, dtype=np.int64)])
            self._stop = np.concatenate([self._stop, np.empty(grow, dtype=np.int64)])
            self._refresh_state()
        n = len(cells)
        if self._used + n > len(self._cell_buf):
            grow = max(len(self._cell_buf), n)
            self._cell_buf = np.concatenate([self._cell_buf, np.empty(grow, dtype=np.int32)])
            self._prob_buf = np.concatenate([self._prob_buf, np.empty(grow)])
            self._refresh_state()
        k = self.size
        self.pose[k], self.cost_m[k], self.reward[k] = pose, cost_m, reward
        self.parent[k], self.closed[k] = parent, closed
        self._start[k], self._stop[k] = self._used, self._used + n
        self._cell_buf[self._used : self._used + n] = cells
        self._prob_buf[self._used : self._used + n] = probs
        self._used += n
        self.edges.append(edge.copy())  # a view would keep its whole batch (pruned extensions too) alive
        self.size += 1
        return k

    def updates(self, node: int) -> tuple[np.ndarray, np.ndarray]:
        """The cells (sorted) that `node`'s own edge and frame updated, and their posteriors."""
        a, b = self._start[node], self._stop[node]
        return self._cell_buf[a:b].astype(np.int64), self._prob_buf[a:b].copy()

    def belief(self, node: int, cells: np.ndarray) -> np.ndarray:
        """P(target) of `cells` after the path from the root to `node`."""
        cells = np.ascontiguousarray(cells, dtype=np.int64)
        probs, _ = _path_beliefs(node, cells, cells[:0], self.kernel_state)
        return probs

    def score_edge(self, parent: int, edge: np.ndarray, edge_reward: bool) -> EdgeScore:
        """What flying `edge` (dense poses) after `parent` (-1: from the prior) brings; the tree is unchanged.

        The edge's swept cells get one update each at r_min (when `edge_reward`), except those the
        end pose's frame sees: the frame updates those, at their Euclidean ranges. Each cell is
        updated once.
        """
        problem = self.problem
        parent_reward = float(self.reward[parent]) if parent >= 0 else 0.0
        reward, cells, probs = score_edge_kernel(parent, parent_reward, np.ascontiguousarray(edge, dtype=float),
                                                 edge_reward, problem.coverage.kernel_args, problem.look_args,
                                                 self.kernel_state)
        return EdgeScore(float(reward), cells, probs)

    def add_child(self, parent: int, edge: np.ndarray, length_m: float, score: EdgeScore, closed: bool) -> int:
        """Add the node at the end of `edge` below `parent`, with the edge's `score`; its id."""
        return self._append(edge[-1], self.cost_m[parent] + length_m, score.reward, parent, closed, edge, score.cells,
                            score.probs)

    def add_edge(self, parent: int, edge: np.ndarray, length_m: float, edge_reward: bool, closed: bool = False) -> int:
        """Score `edge` after `parent` and add its end node (`score_edge`, then `add_child`); its id."""
        return self.add_child(parent, edge, length_m, self.score_edge(parent, edge, edge_reward), closed)

    def path_nodes(self, node: int) -> list[int]:
        """Node ids from the root to `node`."""
        out = []
        while node >= 0:
            out.append(node)
            node = int(self.parent[node])
        return out[::-1]

    def dense_path(self, node: int) -> np.ndarray:
        """Dense poses from the root to `node`, joining the stored edges."""
        ids = self.path_nodes(node)
        parts = [self.edges[ids[0]]] + [self.edges[k][1:] for k in ids[1:]]
        return np.concatenate(parts)
