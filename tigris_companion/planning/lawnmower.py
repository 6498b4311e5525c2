"""Lawnmower coverage, the pattern operators fly today (QGroundControl's survey).

Parallel sweep lines across the search polygon, spaced by the footprint's mean width at the
band's middle altitude, flown back and forth and joined by Dubins turns, cut at the budget.
The sweep direction is the one that needs the fewest lines; the lines start at the end nearer
the start pose. Line ends are pulled in by one turn radius so that the turns stay near the area.
"""

from __future__ import annotations

import math

import numpy as np

from tigris_companion.angles import wrap_pi
from tigris_companion.planning.problem import Problem


def _line_span(polygon: np.ndarray, along: np.ndarray, across: np.ndarray, offset_m: float):
    """The (min, max) along-coordinate where the line {x . across = offset} crosses the polygon."""
    a = polygon @ across
    b = np.roll(polygon, -1, axis=0) @ across
    hits = []
    for k in np.flatnonzero((a - offset_m) * (b - offset_m) <= 0):
        if a[k] == b[k]:
            continue
        t = (offset_m - a[k]) / (b[k] - a[k])
        p = polygon[k] + t * (np.roll(polygon, -1, axis=0)[k] - polygon[k])
        hits.append(float(p @ along))
    return (min(hits), max(hits)) if len(hits) >= 2 else None


def sweep_spacing_m(problem: Problem) -> float:
    lo, hi = problem.altitude_band_m
    up = 0.5 * (lo + hi)
    corners = problem.camera.footprint_en_m(0.0, 0.0, up, 0.0, problem.sensor.cutoff_m)
    far_w = np.linalg.norm(corners[0] - corners[1])
    near_w = np.linalg.norm(corners[3] - corners[2])
    return float(0.5 * (far_w + near_w))


def lawnmower_waypoints(problem: Problem) -> np.ndarray:
    """Sweep-line end poses (M, 4) in flying order."""
    poly = problem.area_en_m
    spacing = sweep_spacing_m(problem)
    radius = problem.mission.vehicle.min_turn_radius_m
    up = float(problem.start[2])
    best = None
    for angle in np.radians(np.arange(0.0, 180.0, 5.0)):
        along = np.array([math.cos(angle), math.sin(angle)])
        across = np.array([-along[1], along[0]])
        proj = poly @ across
        n_lines = int(math.ceil((proj.max() - proj.min()) / spacing))
        if best is None or n_lines < best[0]:
            best = (n_lines, angle, along, across, proj.min())
    _, angle, along, across, low = best
    lines = []
    offset = low + spacing / 2
    while True:
        span = _line_span(poly, along, across, offset)
        if span is None:
            break
        a, b = span[0] + radius, span[1] - radius
        if b > a:
            lines.append((offset, a, b))
        offset += spacing
    start = problem.start[:2]
    if abs(start @ across - lines[-1][0]) < abs(start @ across - lines[0][0]):
        lines = lines[::-1]
    first_forward = abs(start @ along - lines[0][1]) <= abs(start @ along - lines[0][2])
    poses = []
    for k, (offset, a, b) in enumerate(lines):
        forward = first_forward == (k % 2 == 0)
        s0, s1 = (a, b) if forward else (b, a)
        yaw = angle if forward else angle + math.pi
        for s in (s0, s1):
            e, n = s * along + offset * across
            poses.append([e, n, up, wrap_pi(yaw)])
    return np.asarray(poses)


def lawnmower_path(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """(dense poses, the turn-point poses used) of the lawnmower cut at the budget."""
    return fly_waypoints(problem, lawnmower_waypoints(problem))


def fly_waypoints(problem: Problem, waypoints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(dense poses, the poses reached) of Dubins curves from the start through `waypoints`, cut at the budget."""
    dubins = problem.dubins
    spacing = problem.spacing_m
    nodes = [np.asarray(problem.start, dtype=float)]
    dense = [nodes[0][None, :]]
    remaining = problem.budget_m
    for target in waypoints:
        length = dubins.length_m(nodes[-1], target)
        if length <= 1e-6:
            continue
        if length > remaining:
            end = dubins.pose_at(nodes[-1], target, remaining, length)
            dense.append(dubins.sample(nodes[-1], end, spacing, remaining)[1:])
            nodes.append(end)
            break
        dense.append(dubins.sample(nodes[-1], target, spacing, length)[1:])
        nodes.append(target)
        remaining -= length
    return np.concatenate(dense), np.asarray(nodes)
