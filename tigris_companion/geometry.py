"""Planar polygon geometry in local metres (pure numpy)."""

from __future__ import annotations

import numpy as np


def signed_area_m2(polygon_en_m: np.ndarray) -> float:
    """Shoelace area [m^2] of a polygon given as (N, 2) vertices; positive when counter-clockwise."""
    x, y = polygon_en_m[:, 0], polygon_en_m[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


COLLINEAR_REL = 1e-9  # vertices spread across a line less than this times along it lie on that line


def degeneracy(polygon: np.ndarray) -> str | None:
    """Why (N, 2) vertices make no polygon, or None: a vertex given twice, or every vertex on one line.

    Exact repeats only, in any unit (metres or degrees); a nearly flat but real shape is the
    caller's business (e.g. smaller than one grid cell).
    """
    poly = np.asarray(polygon, dtype=float)
    first: dict[tuple[float, float], int] = {}
    for k, vertex in enumerate(map(tuple, poly.tolist())):
        if vertex in first:
            i = first[vertex]
            if i == 0 and k == len(poly) - 1:
                return (f"the last vertex repeats the first ({vertex[0]:g}, {vertex[1]:g}): the polygon closes "
                        "by itself, leave the repeat out")
            return f"vertex {k} repeats vertex {i} ({vertex[0]:g}, {vertex[1]:g}): every vertex must be a distinct point"
        first[vertex] = k
    # Spread across the best-fitting line against spread along it (not the signed area: a bow tie's
    # two lobes cancel, and self_intersection names that one).
    along, across = np.linalg.svd(poly - poly.mean(axis=0), compute_uv=False)
    if across <= COLLINEAR_REL * along:
        return "every vertex lies on one line: the polygon has no area"
    return None


def _orient(ax, ay, bx, by, cx, cy):
    """Twice the signed area of triangle abc (vectorised): > 0 when c is left of a->b."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def _between(ax, ay, bx, by, cx, cy):
    """c lies in the bounding box of a-b (vectorised)."""
    return (np.minimum(ax, bx) <= cx) & (cx <= np.maximum(ax, bx)) & (np.minimum(ay, by) <= cy) & (cy <= np.maximum(ay, by))


def _segments_cross(p1x, p1y, p2x, p2y, q1x, q1y, q2x, q2y) -> np.ndarray:
    """Closed segments p1-p2 against q1-q2 (broadcast arrays): True where they meet (touching counts)."""
    d1 = _orient(q1x, q1y, q2x, q2y, p1x, p1y)
    d2 = _orient(q1x, q1y, q2x, q2y, p2x, p2y)
    d3 = _orient(p1x, p1y, p2x, p2y, q1x, q1y)
    d4 = _orient(p1x, p1y, p2x, p2y, q2x, q2y)
    proper = (d1 * d2 < 0) & (d3 * d4 < 0)
    touch = (
        ((d1 == 0) & _between(q1x, q1y, q2x, q2y, p1x, p1y))
        | ((d2 == 0) & _between(q1x, q1y, q2x, q2y, p2x, p2y))
        | ((d3 == 0) & _between(p1x, p1y, p2x, p2y, q1x, q1y))
        | ((d4 == 0) & _between(p1x, p1y, p2x, p2y, q2x, q2y))
    )
    return proper | touch


def _x_overlapping_pairs(ax, bx) -> tuple[np.ndarray, np.ndarray]:
    """Every pair (i, j), i != j listed once, of edges whose east extents overlap (sort and sweep)."""
    lo, hi = np.minimum(ax, bx), np.maximum(ax, bx)
    order = np.argsort(lo, kind="stable")
    lo_sorted = lo[order]
    # edge order[p] overlaps every later-sorted edge whose low end is at or before its high end
    stop = np.searchsorted(lo_sorted, hi[order], side="right")
    count = np.maximum(stop - np.arange(len(order)) - 1, 0)
    first = np.repeat(np.arange(len(order)), count)
    offset = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    i, j = order[first], order[first + 1 + offset]
    return np.minimum(i, j), np.maximum(i, j)


def self_intersection(polygon_en_m: np.ndarray) -> tuple[int, int] | None:
    """The first pair of non-adjacent edges (i, j), i < j, that intersect, or None for a simple polygon.

    Edge i joins vertex i to vertex i+1 (the last edge closes the ring). A sort-and-sweep on the
    edges' east extents picks the candidate pairs, which are then tested exactly: about
    O(n log n) for an ordinary outline, O(n^2) for a comb of long overlapping edges (callers
    bound n: config.MAX_POLYGON_VERTICES; figures in tests/bench_hostile_inputs.py).
    """
    poly = np.asarray(polygon_en_m, dtype=float)
    n = len(poly)
    ax, ay = poly[:, 0], poly[:, 1]
    bx, by = np.roll(ax, -1), np.roll(ay, -1)
    i, j = _x_overlapping_pairs(ax, bx)
    keep = (j >= i + 2) & ~((i == 0) & (j == n - 1))  # adjacent edges share a vertex
    keep &= (np.minimum(ay[i], by[i]) <= np.maximum(ay[j], by[j])) & (np.minimum(ay[j], by[j]) <= np.maximum(ay[i], by[i]))
    i, j = i[keep], j[keep]
    hit = _segments_cross(ax[i], ay[i], bx[i], by[i], ax[j], ay[j], bx[j], by[j])
    if not hit.any():
        return None
    i, j = i[hit], j[hit]
    k = np.lexsort((j, i))[0]
    return int(i[k]), int(j[k])


def contains(polygon_en_m: np.ndarray, east_m, north_m) -> np.ndarray:
    """Even-odd point-in-polygon test, vectorised over points; returns a bool array.

    The points are sorted by north once, and each edge only visits the points in its own
    north band: O(P log P + P k) for P points and k edges crossing a typical east-west line.
    """
    east = np.asarray(east_m, dtype=float)
    north = np.asarray(north_m, dtype=float)
    shape = np.broadcast(east, north).shape
    east_flat = np.broadcast_to(east, shape).ravel()
    north_flat = np.broadcast_to(north, shape).ravel()
    order = np.argsort(north_flat, kind="stable")
    ys, xs = north_flat[order], east_flat[order]
    inside_sorted = np.zeros(ys.shape, dtype=bool)
    poly = np.asarray(polygon_en_m, dtype=float)
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    lo_y, hi_y = np.minimum(y0, y1), np.maximum(y0, y1)
    # an edge crosses the east-west line through a point when lo_y <= north < hi_y
    starts = np.searchsorted(ys, lo_y, side="left")
    stops = np.searchsorted(ys, hi_y, side="left")
    for ax, ay, bx, by, i0, i1 in zip(x0, y0, x1, y1, starts, stops):
        if i1 <= i0:
            continue
        x_at = ax + (ys[i0:i1] - ay) * (bx - ax) / (by - ay)
        inside_sorted[i0:i1] ^= xs[i0:i1] < x_at
    inside = np.empty_like(inside_sorted)
    inside[order] = inside_sorted
    return inside.reshape(shape)


_ELEMENTS_PER_CHUNK = 1 << 20


def distance_to_boundary_m(polygon_en_m: np.ndarray, east_m, north_m) -> np.ndarray:
    """Distance [m] from each point to the nearest edge of the polygon, inside or out.

    Points are taken in chunks so that memory stays bounded (about 50 MB) whatever their number.
    """
    east = np.atleast_1d(np.asarray(east_m, dtype=float))
    north = np.atleast_1d(np.asarray(north_m, dtype=float))
    points = np.stack([east, north], axis=-1)
    a = polygon_en_m[None, :, :]
    ab = np.roll(polygon_en_m, -1, axis=0)[None, :, :] - a
    ab2 = np.maximum(np.sum(ab * ab, axis=-1), 1e-12)
    out = np.empty(len(points))
    step = max(1, _ELEMENTS_PER_CHUNK // len(polygon_en_m))
    for first in range(0, len(points), step):
        p = points[first:first + step, None, :]
        t = np.clip(np.sum((p - a) * ab, axis=-1) / ab2, 0.0, 1.0)
        out[first:first + step] = np.min(np.linalg.norm(p - (a + t[..., None] * ab), axis=-1), axis=-1)
    return out


def segments_beyond_margin_m(polygon_en_m: np.ndarray, starts_en_m: np.ndarray, ends_en_m: np.ndarray, *,
                             margin_m: float, resolution_m: float = 1.0, rel_tol: float = 0.01,
                             max_evaluations: int = 50_000) -> np.ndarray:
    """For each segment start-end: 0 if every point of it lies within ``margin_m`` of the polygon,
    else how far outside its farthest point lies [m] (> margin_m).

    Each segment is cut where it crosses an edge (inside pieces are exact). Outside pieces are
    bisected, branch and bound: the distance to the polygon changes by at most 1 m per metre,
    so a piece of length L whose ends lie d0 and d1 outside gets no farther than (d0 + d1 + L) / 2.
    A segment passes only when every piece is proven within the margin; a figure reported is
    reached by a real point and is within ``rel_tol`` (+ ``resolution_m``) of the farthest. A
    piece shorter than ``resolution_m``, or any left open after ``max_evaluations`` distance
    evaluations (bounded time whatever the input), counts as beyond the margin by its bound:
    the check may refuse a leg that lies less than ``resolution_m / 2`` beyond, never pass one
    that lies beyond.
    """
    poly = np.asarray(polygon_en_m, dtype=float)
    starts = np.atleast_2d(np.asarray(starts_en_m, dtype=float))
    ends = np.atleast_2d(np.asarray(ends_en_m, dtype=float))
    e = np.roll(poly, -1, axis=0) - poly
    pieces: list[tuple[int, float, float]] = []  # (segment, t0, t1)
    for k, (a, b) in enumerate(zip(starts, ends)):
        d = b - a
        denom = d[0] * e[:, 1] - d[1] * e[:, 0]
        rel = poly - a
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (rel[:, 0] * e[:, 1] - rel[:, 1] * e[:, 0]) / denom
            u = (rel[:, 0] * d[1] - rel[:, 1] * d[0]) / denom
        cut = (denom != 0) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
        ts = np.unique(np.concatenate([[0.0, 1.0], t[cut]]))
        pieces += [(k, t0, t1) for t0, t1 in zip(ts[:-1], ts[1:])]
    seg = np.array([p[0] for p in pieces], dtype=int)
    ta = np.array([p[1] for p in pieces])
    tb = np.array([p[2] for p in pieces])
    direction = ends - starts
    length = np.linalg.norm(direction, axis=1)

    def distance_at(which: np.ndarray, t: np.ndarray) -> np.ndarray:
        points = starts[which] + t[:, None] * direction[which]
        return distance_to_boundary_m(poly, points[:, 0], points[:, 1])

    mid = starts[seg] + ((ta + tb) / 2)[:, None] * direction[seg]
    outside = ~contains(poly, mid[:, 0], mid[:, 1])
    seg, ta, tb = seg[outside], ta[outside], tb[outside]
    best = np.zeros(len(starts))  # the farthest distance a real point reaches, per segment
    unproven = np.zeros(len(starts))  # bounds of pieces that could not be shown within the margin
    if seg.size == 0:
        return best
    da, db = distance_at(seg, ta), distance_at(seg, tb)
    np.maximum.at(best, seg, np.maximum(da, db))
    budget = max_evaluations - 2 * seg.size
    while seg.size:
        span = (tb - ta) * length[seg]
        bound = (da + db + span) / 2
        limit = np.where(best[seg] > margin_m, best[seg] * (1 + rel_tol) + resolution_m, margin_m)
        open_ = bound > limit
        stuck = open_ & ((span <= resolution_m) | (budget < open_.sum()))
        np.maximum.at(unproven, seg[stuck], bound[stuck])
        split = open_ & ~stuck
        seg, ta, tb, da, db = seg[split], ta[split], tb[split], da[split], db[split]
        if not seg.size:
            break
        tm = (ta + tb) / 2
        dm = distance_at(seg, tm)
        budget -= seg.size
        np.maximum.at(best, seg, dm)
        seg, ta, tb = np.concatenate([seg, seg]), np.concatenate([ta, tm]), np.concatenate([tm, tb])
        da, db = np.concatenate([da, dm]), np.concatenate([dm, db])
    return np.where(best > margin_m, best, np.where(unproven > margin_m, unproven, 0.0))


def distance_outside_m(polygon_en_m: np.ndarray, east_m, north_m) -> np.ndarray:
    """Distance [m] from each point to the polygon, 0 for points inside."""
    east = np.atleast_1d(np.asarray(east_m, dtype=float))
    north = np.atleast_1d(np.asarray(north_m, dtype=float))
    return np.where(contains(polygon_en_m, east, north), 0.0, distance_to_boundary_m(polygon_en_m, east, north))


def signed_depth_m(polygon_en_m: np.ndarray, east_m, north_m) -> np.ndarray:
    """Distance [m] to the boundary, positive inside the polygon and negative outside."""
    east = np.atleast_1d(np.asarray(east_m, dtype=float))
    north = np.atleast_1d(np.asarray(north_m, dtype=float))
    d = distance_to_boundary_m(polygon_en_m, east, north)
    return np.where(contains(polygon_en_m, east, north), d, -d)


def arc_length_m(poses: np.ndarray) -> np.ndarray:
    """Cumulative horizontal distance [m] along dense poses (N,), starting at 0."""
    step = np.hypot(np.diff(poses[:, 0]), np.diff(poses[:, 1]))
    return np.concatenate([[0.0], np.cumsum(step)])


def wind_ratio(wind_en_m_s: tuple[float, float], airspeed_m_s: float) -> tuple[float, float]:
    """The wind over the airspeed, east and north: the r of trochoids and air metres."""
    return wind_en_m_s[0] / airspeed_m_s, wind_en_m_s[1] / airspeed_m_s


def air_length_m(poses: np.ndarray, wind_ratio_en: tuple[float, float]) -> np.ndarray:
    """Cumulative air metres [m] flown along dense poses (N,) in the wind r (over the airspeed, |r| < 1),
    starting at 0: per step the s with |d - r s| = s, d the ground chord (the air carried the aircraft r s
    while it flew s). In calm air `arc_length_m`."""
    re, rn = wind_ratio_en
    if re == 0.0 and rn == 0.0 or len(poses) < 2:
        return arc_length_m(poses)
    d = np.diff(np.asarray(poses, dtype=float)[:, :2], axis=0)
    along = d[:, 0] * re + d[:, 1] * rn
    k = 1.0 - re * re - rn * rn
    return np.concatenate([[0.0], np.cumsum((np.sqrt(along**2 + k * (d**2).sum(axis=1)) - along) / k)])
