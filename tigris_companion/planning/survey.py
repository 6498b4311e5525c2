"""Survey over the most probable segment: QGroundControl's survey pattern where the prior points.

A search team draws the survey polygon around the segment the lost-person statistics favour and
flies QGroundControl's survey over it. The pattern is QGroundControl's
(`SurveyComplexItem::_rebuildTransectsPhase1WorkerSinglePolygon`, mavlink/qgroundcontrol):
parallel transects at the grid angle, one footprint side apart (`CameraCalc`'s
`adjustedFootprintSide`, the footprint side less the side overlap; the lawnmower's rule, the
footprint's mean width with no overlap, `lawnmower.sweep_spacing_m`), every other one reversed,
joined here by Dubins turns of the mission's turn radius, at the start pose's altitude.

The segment is a rectangle in a rotated frame (u along the sweeps, v across), searched over
`DIRECTIONS_DEG` x `PHASES` (where the strip grid starts across the area). For each, the prior
mass of the cells (by centre) is binned into strips one spacing wide (one sweep each) by
cell-size bins along, and 2-D prefix sums give the mass of every window of n strips by m bins
at once. A window's sweeps span its along extent less `view_extension_m` (the forward-looking
footprint sees that much past the sweeps' ends, half at each end, averaged over the
back-and-forth pairs); they must stay a turn radius inside the area. Its length is transit +
n sweeps + (n - 1) turns. The transit is bounded below by the distance from the start to the
nearest entry corner; for each transit allowance of `TRANSIT_FRACTIONS` (of the budget) and
each n, the sweeps are as long as the budget left allows and the heaviest window whose bound
fits is a candidate. Candidates are then checked in order of mass with the exact Dubins transit
to the best of the four entry corners, the first that fits and keeps the path inside the area
(with its margin) is taken and its sweeps lengthened, a bin at a time, while they still fit.

Only the problem's belief is read (the prior at take-off): never the hidden targets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tigris_companion.angles import wrap_pi
from tigris_companion.planning.lawnmower import fly_waypoints, lawnmower_path, sweep_spacing_m
from tigris_companion.planning.problem import Problem

DIRECTIONS_DEG = tuple(range(0, 180, 15))  # sweep directions tried (ENU, from east)
PHASES = (0.0, 0.5)  # where the strip grid starts across the area [spacings]
TRANSIT_FRACTIONS = (0.0, 0.03, 0.06, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5)  # transit allowances [budget]
MAX_CHECKED = 300  # candidates checked with exact transits before the fallback


@dataclass(frozen=True)
class Segment:
    """The chosen survey rectangle and its sweeps in flying order."""

    angle_rad: float  # sweep direction (ENU, from east)
    offsets_m: np.ndarray  # (n,) across-coordinate of each sweep, in flying order [m]
    along_m: tuple[float, float]  # where the sweeps start and end along the direction [m]
    first_forward: bool  # the first sweep flies towards +along
    mass: float  # prior mass (sum of P) of the cells whose centres lie in the rectangle
    length_m: float  # transit + sweeps + turns [m]
    corners_en_m: np.ndarray  # (4, 2) the rectangle (the sweeps' strips and their viewed extent)

    def waypoints(self, up_m: float) -> np.ndarray:
        """Sweep end poses (2n, 4) in flying order."""
        along = np.array([math.cos(self.angle_rad), math.sin(self.angle_rad)])
        across = np.array([-along[1], along[0]])
        a, b = self.along_m
        poses = []
        for k, offset in enumerate(self.offsets_m):
            forward = self.first_forward == (k % 2 == 0)
            yaw = wrap_pi(self.angle_rad if forward else self.angle_rad + math.pi)
            for s in ((a, b) if forward else (b, a)):
                e, n = s * along + offset * across
                poses.append([e, n, up_m, yaw])
        return np.asarray(poses)


@dataclass(frozen=True)
class _Frame:
    """One sweep direction and strip phase: binned prior mass and where sweeps may lie."""

    angle_rad: float
    v0_m: float  # across-coordinate of strip 0's low edge
    u0_m: float  # along-coordinate of bin 0's low edge
    mass_sum: np.ndarray  # (N + 1, M + 1) 2-D prefix sum of the prior mass per (strip, bin)
    forbidden_sum: np.ndarray  # (N + 1, M + 1) 2-D prefix count of bins the viewed extent may not reach

    @property
    def along(self) -> np.ndarray:
        return np.array([math.cos(self.angle_rad), math.sin(self.angle_rad)])

    @property
    def across(self) -> np.ndarray:
        return np.array([-math.sin(self.angle_rad), math.cos(self.angle_rad)])


def view_extension_m(problem: Problem) -> float:
    """How much farther along [m] a sweep's footprint reaches than the sweep: far edge less near edge."""
    corners = problem.camera.footprint_en_m(0.0, 0.0, float(problem.start[2]), 0.0, problem.sensor.cutoff_m)
    return float(corners[:, 0].max() - corners[:, 0].min())


def turn_length_m(problem: Problem, spacing_m: float) -> float:
    """Length [m] of the Dubins turn from one sweep's end onto the next (parallel, reversed, `spacing_m` over)."""
    up = float(problem.start[2])
    return problem.dubins.length_m((0.0, 0.0, up, 0.0), (0.0, spacing_m, up, math.pi))


def _window_sum(prefix: np.ndarray, n: int, m: int) -> np.ndarray:
    """Sum over every n x m window, indexed by its low corner (N - n + 1, M - m + 1)."""
    return prefix[n:, m:] - prefix[:-n, m:] - prefix[n:, :-m] + prefix[:-n, :-m]


def _prefix(values: np.ndarray) -> np.ndarray:
    out = np.zeros((values.shape[0] + 1, values.shape[1] + 1))
    out[1:, 1:] = values.cumsum(axis=0).cumsum(axis=1)
    return out


def _spans(polygon: np.ndarray, along: np.ndarray, across: np.ndarray, offsets_m: np.ndarray):
    """(lo, hi) along-coordinates [m] where each line {x . across = offset} crosses the polygon; NaN if it misses."""
    a, b = polygon @ across, np.roll(polygon, -1, axis=0) @ across
    ua, ub = polygon @ along, np.roll(polygon, -1, axis=0) @ along
    o = offsets_m[:, None]
    crosses = ((a - o) * (b - o) <= 0) & (a != b)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = ua + (o - a) / (b - a) * (ub - ua)
    hit = crosses.sum(axis=1) >= 2
    lo = np.where(hit, np.where(crosses, u, np.inf).min(axis=1), np.nan)
    hi = np.where(hit, np.where(crosses, u, -np.inf).max(axis=1), np.nan)
    return lo, hi


def _frame(problem: Problem, angle_rad: float, phase: float, spacing_m: float, bin_m: float, extension_m: float) -> _Frame:
    poly = problem.area_en_m
    radius = problem.mission.vehicle.min_turn_radius_m
    along = np.array([math.cos(angle_rad), math.sin(angle_rad)])
    across = np.array([-along[1], along[0]])
    pv, pu = poly @ across, poly @ along
    v0 = pv.min() - phase * spacing_m
    n_strips = int(math.ceil((pv.max() - v0) / spacing_m))
    u0 = pu.min() - extension_m / 2
    n_bins = int(math.ceil((pu.max() + extension_m / 2 - u0) / bin_m))
    belief = problem.belief
    inside = belief.inside
    cu = belief.centres_east_m[inside] * along[0] + belief.centres_north_m[inside] * along[1]
    cv = belief.centres_east_m[inside] * across[0] + belief.centres_north_m[inside] * across[1]
    strip = np.clip(np.floor((cv - v0) / spacing_m).astype(np.int64), 0, n_strips - 1)
    k = np.clip(np.floor((cu - u0) / bin_m).astype(np.int64), 0, n_bins - 1)
    mass = np.bincount(strip * n_bins + k, weights=belief.prob[inside], minlength=n_strips * n_bins)
    # A strip's sweep must stay a turn radius inside the polygon at its line and both strip edges (the turns).
    offsets = v0 + (np.arange(n_strips)[:, None] + np.array([1e-6, 0.5, 1 - 1e-6])) * spacing_m
    lo, hi = _spans(poly, along, across, offsets.ravel())
    lo = lo.reshape(n_strips, 3).max(axis=1) + radius - extension_m / 2
    hi = hi.reshape(n_strips, 3).min(axis=1) - radius + extension_m / 2
    edges = u0 + np.arange(n_bins + 1) * bin_m
    with np.errstate(invalid="ignore"):  # NaN spans (a line missing the polygon) forbid the whole strip
        allowed = (edges[None, :-1] >= lo[:, None]) & (edges[None, 1:] <= hi[:, None])
    forbidden = ~allowed
    return _Frame(angle_rad, v0, u0, _prefix(mass.reshape(n_strips, n_bins)), _prefix(forbidden.astype(float)))


def _candidates(problem: Problem, frames: list[_Frame], spacing_m: float, bin_m: float, extension_m: float,
                turn_m: float) -> list[tuple[float, int, int, int, int, int]]:
    """(mass, frame, n strips, m bins, first strip, first bin) of the heaviest window per (frame, n, allowance)."""
    budget = problem.budget_m
    out = []
    for f, fr in enumerate(frames):
        us, vs = problem.start[:2] @ fr.along, problem.start[:2] @ fr.across
        n_strips, n_bins = fr.mass_sum.shape[0] - 1, fr.mass_sum.shape[1] - 1
        lines_v = fr.v0_m + (np.arange(n_strips) + 0.5) * spacing_m  # sweep across-coordinates
        for n in range(1, n_strips + 1):
            dv = np.minimum(np.abs(lines_v[: n_strips - n + 1] - vs), np.abs(lines_v[n - 1:] - vs))
            by_m: dict[int, list[float]] = {}
            for frac in TRANSIT_FRACTIONS:
                allowance = frac * budget
                sweep_m = (budget - allowance - (n - 1) * turn_m) / n
                m = min(int(math.floor((sweep_m + extension_m) / bin_m)), n_bins)
                if m * bin_m - extension_m >= bin_m:  # sweeps of at least one bin
                    by_m.setdefault(m, []).append(allowance)
            for m, allowances in by_m.items():
                mass = _window_sum(fr.mass_sum, n, m)
                ok = _window_sum(fr.forbidden_sum, n, m) < 0.5
                start_u = fr.u0_m + np.arange(n_bins - m + 1) * bin_m + extension_m / 2
                end_u = start_u + m * bin_m - extension_m
                du = np.minimum(np.abs(start_u - us), np.abs(end_u - us))
                transit_lb = np.hypot(dv[:, None], du[None, :])
                for allowance in allowances:
                    score = np.where(ok & (transit_lb <= allowance), mass, -1.0)
                    j0, k0 = np.unravel_index(int(np.argmax(score)), score.shape)
                    if score[j0, k0] >= 0:
                        out.append((float(score[j0, k0]), f, n, m, int(j0), int(k0)))
    out.sort(key=lambda c: -c[0])
    return out


def _segment(problem: Problem, fr: _Frame, n: int, m: int, j0: int, k0: int, spacing_m: float, bin_m: float,
             extension_m: float, turn_m: float) -> Segment:
    """The window's sweeps entered from the corner nearest (by Dubins length) the start pose."""
    a = fr.u0_m + k0 * bin_m + extension_m / 2
    b = a + m * bin_m - extension_m
    offsets = fr.v0_m + (j0 + np.arange(n) + 0.5) * spacing_m
    up = float(problem.start[2])
    best = None
    for order in (offsets, offsets[::-1]):
        for forward in (True, False):
            s = a if forward else b
            e, north = s * fr.along + order[0] * fr.across
            yaw = wrap_pi(fr.angle_rad if forward else fr.angle_rad + math.pi)
            transit = problem.dubins.length_m(problem.start, (e, north, up, yaw))
            if best is None or transit < best[0]:
                best = (transit, order, forward)
    transit, order, forward = best
    lo_u, hi_u = fr.u0_m + k0 * bin_m, fr.u0_m + (k0 + m) * bin_m
    lo_v, hi_v = fr.v0_m + j0 * spacing_m, fr.v0_m + (j0 + n) * spacing_m
    corners = np.array([u * fr.along + v * fr.across for u, v in ((lo_u, lo_v), (hi_u, lo_v), (hi_u, hi_v), (lo_u, hi_v))])
    mass = float(_window_sum(fr.mass_sum[j0: j0 + n + 1, k0: k0 + m + 1], n, m)[0, 0])
    return Segment(fr.angle_rad, np.array(order), (a, b), forward, mass,
                   transit + n * (b - a) + (n - 1) * turn_m, corners)


def _fits(problem: Problem, seg: Segment) -> bool:
    return seg.length_m <= problem.budget_m + 1e-6


def _grown(problem: Problem, fr: _Frame, cand: tuple, seg: Segment, args: tuple) -> Segment:
    """Lengthen the sweeps a bin at a time (at the end with more mass) while they fit and stay allowed."""
    _, _, n, m, j0, k0 = cand
    n_bins = fr.mass_sum.shape[1] - 1
    while True:
        options = []
        for k in (k0, k0 - 1):
            if 0 <= k and k + m + 1 <= n_bins and _window_sum(fr.forbidden_sum[j0: j0 + n + 1, k: k + m + 2], n, m + 1)[0, 0] < 0.5:
                grown = _segment(problem, fr, n, m + 1, j0, k, *args)
                if _fits(problem, grown):
                    options.append((grown.mass, k, grown))
        if not options:
            return seg
        _, k0, seg = max(options, key=lambda o: o[0])
        m += 1


def survey_segment(problem: Problem) -> Segment | None:
    """The heaviest rectangle (prior mass) whose survey from the start fits the budget; None if none does."""
    spacing = sweep_spacing_m(problem)
    bin_m = problem.belief.geometry.cell_size_m
    extension = view_extension_m(problem)
    turn = turn_length_m(problem, spacing)
    args = (spacing, bin_m, extension, turn)
    frames = [_frame(problem, math.radians(d), ph, spacing, bin_m, extension) for d in DIRECTIONS_DEG for ph in PHASES]
    for cand in _candidates(problem, frames, spacing, bin_m, extension, turn)[:MAX_CHECKED]:
        fr = frames[cand[1]]
        seg = _segment(problem, fr, *cand[2:], *args)
        if not _fits(problem, seg):
            continue
        seg = _grown(problem, fr, cand, seg, args)
        if problem.within_area(fly_waypoints(problem, seg.waypoints(float(problem.start[2])))[0]):
            return seg
    return None


def survey_path(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """(dense poses, the sweep end poses reached) of the survey, cut at the budget.

    With no segment that fits (a budget shorter than the transit to any sweep), the whole-area
    lawnmower, cut at the budget, is flown instead.
    """
    seg = survey_segment(problem)
    if seg is None:
        return lawnmower_path(problem)
    return fly_waypoints(problem, seg.waypoints(float(problem.start[2])))
