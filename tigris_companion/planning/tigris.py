"""TIGRIS (Algorithm 1) and its RIG-tree baseline: one tree search, two samplers and reward rules.

Each iteration:
1. x_samp  <- Sample()            informed (TIGRIS, Algorithm 2) or uniform (RIG-tree)
2. x_near  <- Nearest(x_samp)     over the open nodes
3. x_feas  <- Steer(x_near, x_samp): the Dubins curve cut at the extend distance and at the
                                   remaining budget; a node reaching the budget is closed
4. `near_loop: paper` (Algorithm 1 as written): when x_feas differs from x_near, for every open
   x in Near(x_feas, near radius), x_near included, add Steer(x, x_feas) unless it leaves the
   area or Prune() finds a node within the prune radius with lower cost and higher reward.
   `near_loop: fast`: add Steer(x_near, x_samp) first, the same way; only when it was added,
   extend every other open node of Near(x_feas) towards it. The whole loop is skipped when the
   nearest node's extension leaves the area or is pruned (70-95 % of iterations at 3 s).
The best path ends at the node of highest cumulative reward (anytime).
TIGRIS scores nodes with edge rewards (the sliding footprint) plus node frames; RIG-tree with
node frames only. Stopped by a wall-clock limit, or by an iteration count (then fully
deterministic given the seed).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, NamedTuple, Sequence

import numpy as np

from tigris_companion.jit import njit
from tigris_companion.planning import trochoid
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.problem import Problem
from tigris_companion.planning.sampling import InformedSampler, UniformSampler
from tigris_companion.planning.tree import EdgeScore, Tree, score_edge_kernel

NEAR_LOOPS = ("paper", "fast")
MIN_STEP_M = 1.0  # an extension shorter than this adds nothing
ADDED, TOO_SHORT, OUTSIDE, DOMINATED = 0, 1, 2, 3  # what became of one extension


class SteerArgs(NamedTuple):
    """How an extension is steered: the Steer limits and the Dubins-airplane model."""

    extend_m: float
    budget_m: float
    spacing_m: float  # of the dense poses
    turn_radius_m: float
    climb_slope: float  # rise over horizontal run
    wind_ratio_e: float  # the wind over the airspeed, east and north: edges are trochoids (planning/trochoid.py)
    wind_ratio_n: float


class Extension(NamedTuple):
    """One extension from a node; only an ADDED status carries a usable edge and cells."""

    status: int  # ADDED, TOO_SHORT, OUTSIDE or DOMINATED
    edge: np.ndarray  # (N, 4) dense poses
    length_m: float
    closes: bool  # it reaches the budget
    reward: float  # cumulative
    cells: np.ndarray  # updated cells, sorted
    probs: np.ndarray  # their posteriors


class Extensions(NamedTuple):
    """The kept extensions of one near loop, packed: extension q has poses[edge_off[q]:edge_off[q + 1]]
    and cells[cell_off[q]:cell_off[q + 1]]."""

    count: int
    from_ids: np.ndarray
    length_m: np.ndarray
    closes: np.ndarray
    reward: np.ndarray  # cumulative
    edge_off: np.ndarray
    poses: np.ndarray
    cell_off: np.ndarray
    cells: np.ndarray
    probs: np.ndarray


@njit
def _nearest_open(pos, closed, n, point):
    """Index of the open node nearest `point` (3-D Euclidean), -1 when every node is closed."""
    best, best_d2 = -1, np.inf
    for k in range(n):
        if closed[k]:
            continue
        d2 = (pos[k, 0] - point[0]) ** 2 + (pos[k, 1] - point[1]) ** 2 + (pos[k, 2] - point[2]) ** 2
        if d2 < best_d2:
            best, best_d2 = k, d2
    return best


@njit
def _open_within(pos, closed, n, point, radius_m):
    """Indices (increasing) of the open nodes within `radius_m` of `point`."""
    out = np.empty(n, dtype=np.int64)
    m = 0
    r2 = radius_m**2
    for k in range(n):
        if closed[k]:
            continue
        d2 = (pos[k, 0] - point[0]) ** 2 + (pos[k, 1] - point[1]) ** 2 + (pos[k, 2] - point[2]) ** 2
        if d2 <= r2:
            out[m] = k
            m += 1
    return out[:m]


@njit
def _dominated(pos, cost_m, reward, n, point, radius_m, new_cost_m, new_reward):
    """True when a node within `radius_m` of `point` has cost <= new_cost_m and reward >= new_reward."""
    r2 = radius_m**2
    for k in range(n):
        if cost_m[k] <= new_cost_m and reward[k] >= new_reward:
            d2 = (pos[k, 0] - point[0]) ** 2 + (pos[k, 1] - point[1]) ** 2 + (pos[k, 2] - point[2]) ** 2
            if d2 <= r2:
                return True
    return False


@njit
def _within_margin(polygon, poses, margin_m):
    """True when every pose is inside `polygon` or within `margin_m` of it (as Problem.within_area)."""
    m = polygon.shape[0]
    for p in range(poses.shape[0]):
        e, n = poses[p, 0], poses[p, 1]
        inside = False
        for k in range(m):  # even-odd rule, as geometry.contains
            ae, an = polygon[k, 0], polygon[k, 1]
            be, bn = polygon[(k + 1) % m, 0], polygon[(k + 1) % m, 1]
            if (an > n) != (bn > n) and e < ae + (n - an) * (be - ae) / (bn - an):
                inside = not inside
        if inside:
            continue
        d2_min = np.inf
        for k in range(m):
            ae, an = polygon[k, 0], polygon[k, 1]
            de, dn = polygon[(k + 1) % m, 0] - ae, polygon[(k + 1) % m, 1] - an
            t = min(max(((e - ae) * de + (n - an) * dn) / (de * de + dn * dn), 0.0), 1.0)
            d2_min = min(d2_min, (e - ae - t * de) ** 2 + (n - an - t * dn) ** 2)
        if np.sqrt(d2_min) > margin_m:
            return False
    return True


@njit
def _extend_kernel(from_id, goal, pos, cost_m, reward, n, steer, area, margin_m, prune_m, edge_reward, cov, look, state):
    """Steer from node `from_id` towards `goal`, keep to the area, score and prune, in one compiled call.

    `steer` is a `SteerArgs`; returns an `Extension`.
    """
    remaining_m = steer.budget_m - cost_m[from_id]
    edge, length = trochoid.steer(pos[from_id], goal, min(steer.extend_m, remaining_m), steer.spacing_m,
                                  steer.turn_radius_m, steer.climb_slope, MIN_STEP_M, steer.wind_ratio_e,
                                  steer.wind_ratio_n)
    closes = length >= remaining_m - 1e-6
    no_cells, no_probs = np.empty(0, dtype=np.int64), np.empty(0)
    if edge.shape[0] == 0:
        return Extension(TOO_SHORT, edge, length, closes, 0.0, no_cells, no_probs)
    if not _within_margin(area, edge, margin_m):
        return Extension(OUTSIDE, edge, length, closes, 0.0, no_cells, no_probs)
    total, cells, probs = score_edge_kernel(from_id, reward[from_id], edge, edge_reward, cov, look, state)
    if _dominated(pos, cost_m, reward, n, edge[edge.shape[0] - 1], prune_m, cost_m[from_id] + length, total):
        return Extension(DOMINATED, edge, length, closes, total, no_cells, no_probs)
    return Extension(ADDED, edge, length, closes, total, cells, probs)


@njit
def _reserve(buf, need):
    """`buf`, or a copy with room for at least `need` rows along its first axis."""
    if need <= buf.shape[0]:
        return buf
    shape = (max(need, 2 * buf.shape[0]),) + buf.shape[1:]
    out = np.empty(shape, dtype=buf.dtype)
    out[: buf.shape[0]] = buf
    return out


@njit
def _extend_many(from_ids, goal, pos, cost_m, reward, n, steer, area, margin_m, prune_m, edge_reward, cov, look,
                 state):
    """`_extend_kernel` from each node of `from_ids` in turn towards one `goal`, in one compiled call.

    An extension kept earlier in the call counts for the prune of the later ones, as if it had
    been added to the tree already. Returns the kept extensions in order, as `Extensions`.
    """
    m_max = from_ids.shape[0]
    kept_from = np.empty(m_max, dtype=np.int64)
    kept_len, kept_reward, kept_cost = np.empty(m_max), np.empty(m_max), np.empty(m_max)
    kept_closes = np.empty(m_max, dtype=np.bool_)
    kept_end = np.empty((m_max, 4))
    edge_off = np.zeros(m_max + 1, dtype=np.int64)
    cell_off = np.zeros(m_max + 1, dtype=np.int64)
    poses = np.empty((64, 4))
    cells_out = np.empty(256, dtype=np.int64)
    probs_out = np.empty(256)
    m = 0
    for q in range(m_max):
        k = from_ids[q]
        status, edge, length, closes, total, cells, probs = _extend_kernel(
            k, goal, pos, cost_m, reward, n, steer, area, margin_m, prune_m, edge_reward, cov, look, state)
        if status != ADDED:
            continue
        end = edge[edge.shape[0] - 1]
        cost = cost_m[k] + length
        if _dominated(kept_end, kept_cost, kept_reward, m, end, prune_m, cost, total):
            continue
        kept_from[m], kept_len[m], kept_closes[m], kept_reward[m], kept_cost[m] = k, length, closes, total, cost
        kept_end[m] = end
        e0, c0 = edge_off[m], cell_off[m]
        poses = _reserve(poses, e0 + edge.shape[0])
        poses[e0 : e0 + edge.shape[0]] = edge
        cells_out = _reserve(cells_out, c0 + cells.shape[0])
        probs_out = _reserve(probs_out, c0 + cells.shape[0])
        cells_out[c0 : c0 + cells.shape[0]] = cells
        probs_out[c0 : c0 + cells.shape[0]] = probs
        edge_off[m + 1], cell_off[m + 1] = e0 + edge.shape[0], c0 + cells.shape[0]
        m += 1
    return Extensions(m, kept_from, kept_len, kept_closes, kept_reward, edge_off, poses, cell_off, cells_out, probs_out)


@dataclass
class SearchResult:
    tree: Tree
    best_node: int
    iterations: int
    elapsed_s: float
    anytime: list[tuple[float, int, float]] = field(default_factory=list)  # (elapsed_s, iteration, best reward)
    best_at: list[tuple[float, int]] = field(default_factory=list)  # (checkpoint, best node then)


class TreeSearch:
    """The TIGRIS / RIG-tree loop over one `Problem`."""

    def __init__(self, problem: Problem, informed: bool, edge_reward: bool, rng: np.random.Generator,
                 tree: Tree | None = None, near_loop: str | None = None):
        """`tree`: a tree to grow on (e.g. the last plan's, re-rooted at this start); default a new root.

        `near_loop`: "paper" or "fast" (module docstring); default the mission's `planner.near_loop`.
        """
        self.near_loop = problem.mission.planner.near_loop if near_loop is None else near_loop
        if self.near_loop not in NEAR_LOOPS:
            raise ValueError(f"unknown near loop {self.near_loop!r}; choose one of {', '.join(NEAR_LOOPS)}")
        self.problem = problem
        self.edge_reward = edge_reward
        self.rng = rng
        self.sampler = InformedSampler(problem, rng) if informed else UniformSampler(problem, rng)
        self.tree = Tree(problem) if tree is None else tree
        p = problem.mission.planner
        self.extend_m, self.near_m, self.prune_m = p.extend_distance_m, p.near_radius_m, p.prune_radius_m
        self._area = np.ascontiguousarray(problem.area_en_m, dtype=float)
        self._margin_m = float(problem.mission.area.margin_m)
        d = problem.dubins
        self._steer = SteerArgs(float(self.extend_m), float(problem.budget_m), float(problem.spacing_m),
                                d.turn_radius_m, d.max_climb_slope, *problem.wind_ratio_en)

    def run(self, limit: PlanningLimit, clock: Callable[[], float] = time.monotonic,
            progress: Callable[[float], None] | None = None, checkpoints: Sequence[float] = ()) -> SearchResult:
        """Grow the tree until `limit` is reached (its time or its iterations, whichever comes first).

        `checkpoints` (increasing, in iterations for an iteration count alone, else in seconds)
        ask for the best node as it stood at each; they go to `SearchResult.best_at`, so a caller
        can score them after the search, off the clock. A checkpoint is taken at the first loop
        turn at or past it; those past the end get the final best node.
        """
        t0 = clock()
        best = int(np.argmax(self.tree.reward[: self.tree.size]))  # a re-rooted tree may hold more than its root
        anytime = [(0.0, 0, float(self.tree.reward[best]))]
        pending = list(checkpoints)[::-1]
        best_at: list[tuple[float, int]] = []
        it = 0
        while True:
            elapsed = clock() - t0
            done = it if limit.counts_iterations else elapsed
            while pending and pending[-1] <= done:
                best_at.append((pending.pop(), best))
            if limit.reached(it, elapsed):
                break
            if progress is not None:
                progress(limit.fraction(it, elapsed))
            it += 1
            new_best = self._iterate(best)
            if new_best != best:
                best = new_best
                anytime.append((clock() - t0, it, float(self.tree.reward[best])))
        best_at.extend((c, best) for c in pending[::-1])
        return SearchResult(self.tree, best, it, clock() - t0, anytime, best_at)

    def _iterate(self, best: int) -> int:
        tree = self.tree
        sample = self.sampler.sample()
        near_id = self._nearest_open(sample)
        if near_id < 0:
            return best
        if self.near_loop == "paper":
            return self._near_loop_paper(best, near_id, sample)
        added = self._extend_from(np.array([near_id]), sample)
        if not added:
            return best
        feas = added[0]
        if tree.reward[feas] > tree.reward[best]:
            best = feas
        target = tree.pose[feas].copy()
        near = self._open_within(target, self.near_m)
        near = near[(near != feas) & (near != tree.parent[feas])]
        for new in self._extend_from(near, target):
            if tree.reward[new] > tree.reward[best]:
                best = new
        return best

    def _near_loop_paper(self, best: int, near_id: int, sample: np.ndarray) -> int:
        """Algorithm 1, lines 7-17: x_feas from the nearest node, then the Near loop towards it."""
        tree = self.tree
        st = self._steer
        max_m = min(st.extend_m, st.budget_m - tree.cost_m[near_id])
        edge, _ = trochoid.steer(tree.pose[near_id], sample, max_m, st.spacing_m, st.turn_radius_m, st.climb_slope,
                                 MIN_STEP_M, st.wind_ratio_e, st.wind_ratio_n)
        if edge.shape[0] == 0:  # x_feas = x_near: nothing to extend towards
            return best
        feasible = edge[-1].copy()
        for new in self._extend_from(self._open_within(feasible, self.near_m), feasible):
            if tree.reward[new] > tree.reward[best]:
                best = new
        return best

    def _nearest_open(self, sample: np.ndarray) -> int:
        t = self.tree
        return int(_nearest_open(t.pose, t.closed, t.size, sample))

    def _open_within(self, point: np.ndarray, radius_m: float) -> np.ndarray:
        t = self.tree
        return _open_within(t.pose, t.closed, t.size, point, float(radius_m))

    def _extend_from(self, from_ids: np.ndarray, goal: np.ndarray) -> list[int]:
        """Extend from each of `from_ids` in turn towards `goal`; the ids of the nodes added."""
        t = self.tree
        x = _extend_many(from_ids, goal, t.pose, t.cost_m, t.reward, t.size, self._steer, self._area, self._margin_m,
                         float(self.prune_m), self.edge_reward, self.problem.coverage.kernel_args,
                         self.problem.look_args, t.kernel_state)
        added = []
        for q in range(x.count):
            cut = slice(x.cell_off[q], x.cell_off[q + 1])
            score = EdgeScore(float(x.reward[q]), x.cells[cut], x.probs[cut])
            added.append(t.add_child(int(x.from_ids[q]), x.poses[x.edge_off[q] : x.edge_off[q + 1]],
                                     float(x.length_m[q]), score, bool(x.closes[q])))
        return added
