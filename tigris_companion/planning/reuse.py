"""Keep the search tree between replans (as IA-TIGRIS does): re-root it at the new start.

A replan starts on the mission being flown, that is on the previous plan's best path. The
part of the old tree that is still reachable from there is the subtree hanging below the
best path's next node: the new root's first child is that node, through the rest of its
edge, and its descendants follow with their own edges. Every kept node is scored again from
the new root, because the belief has changed since (frames folded in, the path already flown);
nodes beyond the new budget, and their descendants, are dropped.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from tigris_companion.geometry import air_length_m
from tigris_companion.planning.problem import Problem
from tigris_companion.planning.tree import Tree

ON_PATH_M = 1e-3  # the new start must be one of the old best path's poses, to this tolerance


def locate_on_path(tree: Tree, best: int, start: np.ndarray) -> tuple[int, int] | None:
    """(node, index into its edge) of the best path's pose at `start`, or None if it is not on it."""
    for node in tree.path_nodes(best)[1:]:
        edge = tree.edges[node]
        d = np.hypot(edge[:, 0] - start[0], edge[:, 1] - start[1])
        j = int(np.argmin(d))
        if d[j] <= ON_PATH_M and j < len(edge) - 1:
            return node, j
    return None


def reroot(old: Tree, best: int, problem: Problem, edge_reward: bool) -> tuple[Tree, int]:
    """A tree rooted at `problem.start` holding the old tree's still-reachable part, rescored.

    Returns (tree, nodes kept); a tree with only its root when the start is not on the old
    best path (then nothing can be kept).
    """
    tree = Tree(problem)
    found = locate_on_path(old, best, np.asarray(problem.start, dtype=float))
    if found is None:
        return tree, 0
    first, j = found
    children: dict[int, list[int]] = {}
    for k in range(1, old.size):
        children.setdefault(int(old.parent[k]), []).append(k)
    edge0 = old.edges[first][j:].copy()
    edge0[0] = problem.start  # exactly the new root
    queue = deque([(first, 0, edge0)])
    kept = 0
    while queue:
        old_id, parent, edge = queue.popleft()
        length = float(air_length_m(edge, problem.wind_ratio_en)[-1])  # the tree's costs: air metres (calm: ground)
        cost = tree.cost_m[parent] + length
        if cost > problem.budget_m + 1e-6:
            continue
        new_id = tree.add_edge(parent, edge, length, edge_reward, closed=cost >= problem.budget_m - 1e-6)
        kept += 1
        queue.extend((c, new_id, old.edges[c]) for c in children.get(old_id, ()))
    return tree, kept
