"""Which cells a camera sees, and from how far: one frame, or a footprint sliding along an edge.

A frame (a tree node, an edge end) sees the cells whose centres fall inside the image's
ground trapezoid and within the sensor cutoff; each at its Euclidean (slant) range.

An edge sees the cells swept by the footprint sliding along it, each ONCE at its minimum
range r_min (the paper's "Estimating Edge Rewards", equations (4) and (5)). For a straight
piece flown level at height h with heading psi, put a cell in the piece's frame: x metres
ahead of the start's nadir point, c metres to the side. The footprint at along-track
position s covers along-distances a = x - s in [near(|c|), far(|c|)], where near(|c|) is the
near edge n0 for |c| <= L (the near edge's half-width) and n0 + (|c| - L) / tan(alpha) on the
slanted sides. The range sqrt(a^2 + c^2 + h^2) is smallest at the a closest to zero that the
piece can reach, a* = clip(0, max(near, x - len), min(far, x)), which gives the four cases:

1. near edge:  |c| <= L        -> a* = n0
2. side edge:  |c| >  L        -> a* = n0 + (|c| - L) / tan(alpha)
3. nadir:      near(|c|) <= 0  -> a* = 0 (a camera that looks under the aircraft)
4. edge end:   x - len > near  -> a* = x - len, the cell is still ahead when the piece ends.

The edge leaves to its end node exactly the cells the end pose's frame sees (at their Euclidean
ranges from that pose), so every cell the sliding footprint or the end frame covers is updated
once. On a straight the two agree: the end frame sees the case-4 cells at that same range. At
the end of an arc they do not: the last chord flies the chord's heading while the end frame
looks along the end pose's yaw, so a rule "leave case 4 to the node" would skip some cells the
chord saw and update twice some the frame sees.

A Dubins edge is a chain of such pieces: its straight is one piece and its arcs are cut into
chords at most `arc_chord_m` long; a cell's r_min is the minimum over the pieces. A chord flies
one heading, so a chord turning d_psi misplaces the footprint's far edge, D metres ahead, by up
to D * d_psi / 2 sideways: the chords are kept short in angle, not only in sagitta. An edge that
starts in a turn also sweeps its start pose's own footprint (a zero-length piece at the start's
yaw): a straight's footprint covers it otherwise, and the end frame covers the end pose's.

Over a mission's terrain (docs/terrain.md, "Footprints on the ground") every cell is seen from its
centre's point on the DEM (belief/relief.py): a level camera h metres above that point sees it
through the unit trapezoid scaled by h, so the rules above hold per cell with h its own depth below
the piece. A piece flies one height above the datum (the mean of its ends), and the dense poses are
split so that no step climbs or sinks more than RELIEF_STEP_M. A level frame is a piece of no
length; a pitched or rolled one tests cells against the image pyramid's four sides.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from tigris_companion.belief.camera import CORNERS_UV, Camera, body_to_enu
from tigris_companion.belief.grid import GridGeometry
from tigris_companion.belief.relief import above_datum, cast_rays, ground_under_m, relief_args
from tigris_companion.jit import njit

if TYPE_CHECKING:
    from tigris_companion.terrain.ground import Terrain

STRAIGHT_TOL_RAD = 1e-6  # consecutive poses whose yaw differs less than this are on a straight
RELIEF_STEP_M = 1.0  # over relief a piece ends where the camera has climbed or sunk this much
UNSEEN = 1e300  # the sweep's "no range yet": finite, because the sweep is compiled assuming no infinities


@dataclass(frozen=True)
class Trapezoid:
    """The level camera's ground footprint at height h in its own frame: a ahead, c to the left."""

    near_m: float  # n0, along-distance of the near (bottom) edge
    far_m: float  # along-distance of the far (top) edge
    near_half_width_m: float  # L
    far_half_width_m: float  # W

    @classmethod
    def of(cls, camera: Camera, up_m: float) -> "Trapezoid":
        corners = camera.ground_points((0.0, 0.0, up_m), body_to_enu(0.0), np.array([1.0, 1.0]), np.array([-1.0, 1.0]), np.inf)
        (far, far_w), (near, near_w) = corners[0], corners[1]
        return cls(float(near), float(far), abs(float(near_w)), abs(float(far_w)))


@dataclass(frozen=True)
class Seen:
    """Cells (flat indices, sorted, unique) and the slant range [m] each was seen at."""

    cells: np.ndarray
    range_m: np.ndarray

    @staticmethod
    def empty() -> "Seen":
        return Seen(np.empty(0, dtype=np.int64), np.empty(0))


class CoverageArgs(NamedTuple):
    """What the compiled kernels know of one `Coverage`: its camera, sensor cutoff, grid and scratch arrays."""

    corner_rays: np.ndarray  # (4, 3) the image corners' rays (CORNERS_UV), body frame
    unit_trapezoid: np.ndarray  # (4,) n0, far, L, W of the level footprint at 1 m height
    arc_chord_m: float
    cutoff_m: float
    south_west_e_m: float  # the grid's south-west corner
    south_west_n_m: float
    cell_m: float
    rows: int
    cols: int
    inside: np.ndarray  # (rows * cols,) bool, cells of the search area
    best: np.ndarray  # (rows * cols,) scratch for the sweep, holding UNSEEN between calls
    touched: np.ndarray  # (rows * cols,) int64 scratch for the sweep
    relief: bool  # False: flat ground, and the fields below are zeros nobody reads
    cell_ground_m: np.ndarray  # (rows * cols,) the ground at each cell centre above the datum [m]
    ground_lo_m: float  # the lowest and highest of cell_ground_m over the area's cells
    ground_hi_m: float
    dem_m: np.ndarray  # (R, C) the DEM samples above the datum (NaN where unknown), `Terrain.heights_amsl_m`'s grid
    dem_south_west_e_m: float
    dem_south_west_n_m: float
    dem_step_m: float
    dem_top_m: float  # the highest sample: the ground assumed where the DEM is unknown
    wind_ratio_e: float = 0.0  # the wind over the airspeed, east and north (0: calm); in wind yaws are headings
    wind_ratio_n: float = 0.0


@njit
def _box(lo_e, lo_n, hi_e, hi_n, cov):
    """Row and column ranges (i0, i1, j0, j1) of the cells whose centres may lie in a box."""
    s = cov.cell_m
    j0 = max(int(np.floor((lo_e - cov.south_west_e_m) / s - 0.5)), 0)
    j1 = min(int(np.ceil((hi_e - cov.south_west_e_m) / s - 0.5)), cov.cols - 1)
    i0 = max(int(np.floor((lo_n - cov.south_west_n_m) / s - 0.5)), 0)
    i1 = min(int(np.ceil((hi_n - cov.south_west_n_m) / s - 0.5)), cov.rows - 1)
    return i0, i1, j0, j1


@njit
def _level_corners(rays, east0, north0, up, yaw, max_ground_m):
    """Camera.ground_points (the reference) for a level body (pitch = roll = 0): the rays' ground points (4, 2).

    tests/planning/test_coverage.py::test_level_corners_equal_camera_ground_points holds the two equal.
    """
    cy, sy = np.cos(yaw), np.sin(yaw)
    out = np.empty((rays.shape[0], 2))
    for k in range(rays.shape[0]):
        de = rays[k, 0] * cy - rays[k, 1] * sy
        dn = rays[k, 0] * sy + rays[k, 1] * cy
        dz = rays[k, 2]
        horiz = np.sqrt(de * de + dn * dn)
        t = up / -dz if dz < 0 else np.inf
        reach = min(t * horiz, max_ground_m)
        scale = reach / horiz if horiz > 0 else 0.0
        out[k, 0] = east0 + de * scale
        out[k, 1] = north0 + dn * scale
    return out


@njit
def _frame_kernel(corners, east0, north0, up, reach, cov):
    """Inside cells whose centres lie in the convex `corners` and within the cutoff: (cells, ranges)."""
    cutoff_m, sw_e, sw_n, s, cols, inside = (cov.cutoff_m, cov.south_west_e_m, cov.south_west_n_m, cov.cell_m,
                                             cov.cols, cov.inside)
    lo_e = max(min(corners[0, 0], corners[1, 0], corners[2, 0], corners[3, 0]), east0 - reach)
    lo_n = max(min(corners[0, 1], corners[1, 1], corners[2, 1], corners[3, 1]), north0 - reach)
    hi_e = min(max(corners[0, 0], corners[1, 0], corners[2, 0], corners[3, 0]), east0 + reach)
    hi_n = min(max(corners[0, 1], corners[1, 1], corners[2, 1], corners[3, 1]), north0 + reach)
    i0, i1, j0, j1 = _box(lo_e, lo_n, hi_e, hi_n, cov)
    n_max = max(i1 - i0 + 1, 0) * max(j1 - j0 + 1, 0)
    cells = np.empty(n_max, dtype=np.int64)
    ranges = np.empty(n_max)
    n = 0
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            idx = i * cols + j
            if not inside[idx]:
                continue
            east = sw_e + (j + 0.5) * s
            north = sw_n + (i + 0.5) * s
            rng = np.sqrt((east - east0) ** 2 + (north - north0) ** 2 + up**2)
            if rng > cutoff_m:
                continue
            pos = True
            neg = True
            for k in range(4):
                ae, an = corners[k, 0], corners[k, 1]
                be, bn = corners[(k + 1) % 4, 0], corners[(k + 1) % 4, 1]
                cross = (be - ae) * (north - an) - (bn - an) * (east - ae)
                pos = pos and cross >= 0
                neg = neg and cross <= 0
            if pos or neg:
                cells[n] = idx
                ranges[n] = rng
                n += 1
    return cells[:n], ranges[:n]


@njit
def _piece_breaks(poses, arc_chord_m, height_step_m=0.0):
    """Indices where an edge's dense poses are cut into pieces: straights, and arc chords; with
    `height_step_m` > 0 also where the height has changed by more than that since the piece began."""
    n = poses.shape[0]
    breaks = np.empty(n, dtype=np.int64)
    breaks[0] = 0
    nb = 1
    turning = np.empty(n - 1, dtype=np.bool_)
    step = np.empty(n - 1)
    for k in range(n - 1):
        d = poses[k + 1, 3] - poses[k, 3]
        turning[k] = abs(np.arctan2(np.sin(d), np.cos(d))) > STRAIGHT_TOL_RAD
        step[k] = np.hypot(poses[k + 1, 0] - poses[k, 0], poses[k + 1, 1] - poses[k, 1])
    chord_m = 0.0
    height0 = poses[0, 2]
    for k in range(1, n - 1):
        chord_m += step[k - 1]
        # A piece ends where a straight meets an arc, along an arc every arc_chord_m, and over relief
        # where the camera has climbed or sunk height_step_m.
        if (turning[k - 1] != turning[k] or (turning[k] and chord_m + step[k] > arc_chord_m)
                or (height_step_m > 0 and abs(poses[k + 1, 2] - height0) > height_step_m)):
            breaks[nb] = k
            nb += 1
            chord_m = 0.0
            height0 = poses[k, 2]
    breaks[nb] = n - 1
    return breaks[: nb + 1]


@njit
def _row_span(planes, dn, lo_e, hi_e):
    """The east offsets [lo, hi] (within [lo_e, hi_e]) of a grid row where a piece's half-planes all hold.

    Offsets are from the piece's start (e0, n0); the row lies `dn` metres north of it. A point
    (e0 + de, n0 + dn) satisfies plane k when k_e de + k_n dn <= gamma, stored as
    planes[k] = (1 / k_e, k_n, gamma), or (0, k_n, gamma) when k_e = 0 (then the row is all in
    or all out). Empty when lo > hi.
    """
    lo, hi = lo_e, hi_e
    for k in range(planes.shape[0]):
        inv, k_n, gamma = planes[k, 0], planes[k, 1], planes[k, 2]
        rest = gamma - k_n * dn
        if inv == 0.0:
            if rest < 0:
                return 1.0, 0.0
        elif inv > 0:
            hi = min(hi, rest * inv)
        else:
            lo = max(lo, rest * inv)
    return lo, hi


# Only the flags that keep IEEE results for finite numbers: contraction and reassociation would make
# the results depend on how a caller inlines the kernel, so code compiled in one process and loaded
# from the cache in another gave different last bits. Every value in the sweep is finite.
SWEEP_FASTMATH = {"nnan", "ninf", "nsz"}
# The sweep's pieces below are inlined into `_sweep_kernel` by numba (inline="always"): called, they
# made Coverage.edge about 15 % slower (docs/planning.md, "Compiled kernels and their references").
# (alpha, beta) of the sweep's six half-planes alpha x + beta c <= gamma (see _fill_half_planes)
_PLANE_AB = np.array([[0.0, 1.0], [0.0, -1.0], [-1.0, 0.0], [1.0, 0.0], [-1.0, 1.0], [-1.0, -1.0]])


class Piece(NamedTuple):
    """One straight piece of an edge flown level, in the terms of the module docstring.

    Over relief a cell h metres below the camera sees the trapezoid of height h (the unit one scaled),
    and h runs over the camera's heights above the area's highest and lowest cell; the bounds below
    hold for all of them. On flat ground h is `up_m`.
    """

    e0: float  # east and north of the start's nadir point [m]
    n0: float
    de: float  # the end's offset from the start [m]
    dn: float
    cy: float  # cos and sin of the heading flown
    sy: float
    length_m: float
    up_m: float  # the mean height above the ground (over relief: above the datum)
    reach_m: float  # the ground distance a cell within the cutoff can lie from a nadir point
    near_m: float  # the trapezoid's near edge at height up_m (the module docstring's n0)
    far_m: float
    near_half_width_m: float  # L
    far_half_width_m: float  # W
    slope: float  # of the slanted sides, (far - n0) / (W - L); 0 for a rectangle
    near_lo_m: float  # the least near edge over the heights
    side_gamma_m: float  # the slanted sides' bound: the greatest slope L - n0 over the heights
    ahead_lo_m: float  # the along-distances [max(near_lo, -reach), min(far, reach)] a cell within the cutoff can have
    ahead_hi_m: float
    half_width_m: float  # min(W, reach): the largest |c| within the cutoff
    crab_cos: float  # the heading's angle from the course flown (the crab angle chi): cos and sin; 1, 0 in calm air
    crab_sin: float


@njit(inline="always")
def _bound(unit_m, lo_m, hi_m):
    """The greatest of unit_m h over h in [lo_m, hi_m] (h >= 0)."""
    return unit_m * hi_m if unit_m >= 0 else unit_m * lo_m


@njit(fastmath=SWEEP_FASTMATH, inline="always")
def _piece(start, end, cov):
    """The `Piece` flown from pose `start` to pose `end` (heights above the datum) with `cov`'s camera."""
    e0, n0 = start[0], start[1]
    de, dn = end[0] - e0, end[1] - n0
    length = np.hypot(de, dn)
    up = 0.5 * (start[2] + end[2])
    yaw = start[3] if length < 1e-9 else np.arctan2(dn, de)
    unit = cov.unit_trapezoid
    near_m, far_m, near_w, far_w = up * unit[0], up * unit[1], up * unit[2], up * unit[3]
    # a rectangle (a nadir camera, or a very short image) has parallel sides: no slanted edge
    slope = (far_m - near_m) / (far_w - near_w) if far_w - near_w > 1e-9 * far_w else 0.0
    if cov.relief:  # the bounds over every cell's depth lo..hi below the camera
        lo, hi = max(up - cov.ground_hi_m, 0.0), max(up - cov.ground_lo_m, 0.0)
        slope = (unit[1] - unit[0]) / (unit[3] - unit[2]) if unit[3] - unit[2] > 1e-9 * unit[3] else 0.0
        near_lo, side = -_bound(-unit[0], lo, hi), _bound(slope * unit[2] - unit[0], lo, hi)
        far_hi, half_w = _bound(unit[1], lo, hi), unit[3] * hi
    else:
        lo = up
        near_lo, side, far_hi, half_w = near_m, slope * near_w - near_m, far_m, far_w
    reach = np.sqrt(max(cov.cutoff_m**2 - lo**2, 0.0))
    # In wind the poses' yaws are headings: the piece flies the mean of its ends' (heading changes linearly
    # with air distance along a turn), at the crab angle chi to its course.
    chi = 0.0
    if length >= 1e-9 and (cov.wind_ratio_e != 0.0 or cov.wind_ratio_n != 0.0):
        turn = end[3] - start[3]
        chi = start[3] + 0.5 * np.arctan2(np.sin(turn), np.cos(turn)) - yaw
        chi = np.arctan2(np.sin(chi), np.cos(chi))
    return Piece(e0, n0, de, dn, np.cos(yaw), np.sin(yaw), length, up, reach, near_m, far_m, near_w, far_w,
                 slope, near_lo, side, max(near_lo, -reach), min(far_hi, reach), min(half_w, reach),
                 np.cos(chi), np.sin(chi))


@njit(fastmath=SWEEP_FASTMATH, inline="always")
def _swept_box(pc, cov):
    """(i0, i1, j0, j1, lo_e, hi_e): the cells and east bounds a piece's footprint can see within the cutoff.

    A cell seen within the cutoff lies at a in [ahead_lo, ahead_hi] ahead of some nadir point of
    the piece and |c| <= half_width aside: the box of that swept rectangle (plus a metre for
    rounding), within `reach_m` of the piece.
    """
    e0, n0, reach = pc.e0, pc.n0, pc.reach_m
    lo_e, hi_e = min(e0, e0 + pc.de) - reach, max(e0, e0 + pc.de) + reach
    lo_n, hi_n = min(n0, n0 + pc.dn) - reach, max(n0, n0 + pc.dn) + reach
    r_lo_e = r_lo_n = UNSEEN
    r_hi_e = r_hi_n = -UNSEEN
    w = pc.half_width_m
    hy = pc.cy * pc.crab_cos - pc.sy * pc.crab_sin  # the heading's cos and sin
    hs = pc.sy * pc.crab_cos + pc.cy * pc.crab_sin
    for a in (pc.ahead_lo_m, pc.ahead_hi_m):
        for c in (-w, w):
            for t in (0.0, pc.length_m):
                pe = e0 + t * pc.cy + a * hy - c * hs
                pn = n0 + t * pc.sy + a * hs + c * hy
                r_lo_e, r_hi_e = min(r_lo_e, pe), max(r_hi_e, pe)
                r_lo_n, r_hi_n = min(r_lo_n, pn), max(r_hi_n, pn)
    lo_e, hi_e = max(lo_e, r_lo_e - 1.0), min(hi_e, r_hi_e + 1.0)
    lo_n, hi_n = max(lo_n, r_lo_n - 1.0), min(hi_n, r_hi_n + 1.0)
    i0, i1, j0, j1 = _box(lo_e, lo_n, hi_e, hi_n, cov)
    return i0, i1, j0, j1, lo_e, hi_e


@njit(fastmath=SWEEP_FASTMATH, inline="always")
def _fill_half_planes(planes, pc):
    """Fill `planes` (6, 3) with a piece's half-planes in `_row_span`'s form.

    Necessary conditions on a cell the sweep keeps, as half-planes in (x, c): |c| <= half_width,
    x >= near(|c|) (three planes), x <= length + ahead_hi. With x = de cy + dn sy and
    c = -de sy + dn cy, alpha x + beta c <= gamma reads
    (alpha cy - beta sy) de + (alpha sy + beta cy) dn <= gamma.
    """
    cy, sy = pc.cy, pc.sy
    for k in range(6):
        if pc.crab_sin != 0.0:  # the planes are the course's: a crabbed piece visits its whole box
            planes[k, 0], planes[k, 1], planes[k, 2] = 0.0, 0.0, 1.0
            continue
        alpha, beta, gamma = _PLANE_AB[k, 0], _PLANE_AB[k, 1], 0.0
        if k == 0 or k == 1:
            gamma = pc.half_width_m
        elif k == 2:
            gamma = -pc.near_lo_m
        elif k == 3:
            gamma = pc.length_m + pc.ahead_hi_m
        else:
            beta = beta * pc.slope
            gamma = pc.side_gamma_m
        k_e = alpha * cy - beta * sy
        planes[k, 0] = 1.0 / k_e if abs(k_e) > 1e-12 else 0.0
        planes[k, 1] = alpha * sy + beta * cy
        planes[k, 2] = gamma


@njit(fastmath=SWEEP_FASTMATH, inline="always")
def _r2_seen(x, c_abs, length, near_m, far_m, near_half_width_m, far_half_width_m, slope, h):
    """The squared r_min of a cell x ahead of a piece of `length` and c_abs aside, seen `h` below by the
    trapezoid (near_m, far_m, L, W, slope) at that depth (module docstring); UNSEEN when it never is."""
    if c_abs > far_half_width_m:
        return UNSEEN
    near = near_m + max(c_abs - near_half_width_m, 0.0) * slope
    low = max(near, x - length)
    high = min(far_m, x)
    if low > high:
        return UNSEEN
    a_best = min(max(0.0, low), high)
    return a_best**2 + c_abs**2 + h**2  # squared range: one sqrt per kept cell, at the end


@njit(fastmath=SWEEP_FASTMATH, inline="always")
def _at_least(lo, hi, a, b):
    """[lo, hi] cut to the q where a q >= b (empty, lo > hi, when no q is)."""
    if a > 0.0:
        return max(lo, b / a), hi
    if a < 0.0:
        return lo, min(hi, b / a)
    return (lo, hi) if b <= 0.0 else (1.0, 0.0)


@njit(fastmath=SWEEP_FASTMATH, inline="always")
def _r2_seen_crabbed(x, c, length, near_m, far_m, near_half_width_m, far_half_width_m, slope, h, crab_cos, crab_sin):
    """`_r2_seen` for a piece whose heading is the crab angle chi off its course; `c` is signed (left positive).

    At along-track position s the cell lies q = x - s ahead of the nadir point along the course, which in
    the camera's frame is u = q cos(chi) + c sin(chi) ahead and v = c cos(chi) - q sin(chi) to the left.
    Each edge of the trapezoid bounds q on one side, so the positions that see the cell are one interval,
    and the range is least at the q in it nearest zero. With chi = 0 this is `_r2_seen`.
    """
    lo, hi = x - length, x  # s in [0, length]
    lo, hi = _at_least(lo, hi, -crab_cos, c * crab_sin - far_m)  # u <= far
    lo, hi = _at_least(lo, hi, crab_cos, near_m - c * crab_sin)  # u >= near
    if slope > 0.0:  # the slanted sides: u >= near + slope (+-v - L), which with u <= far give |v| <= W
        for side in (1.0, -1.0):
            lo, hi = _at_least(lo, hi, crab_cos + side * slope * crab_sin,
                               near_m - slope * near_half_width_m - c * crab_sin + side * slope * c * crab_cos)
    else:  # a rectangle, as `_r2_seen` reads it: |v| <= W
        lo, hi = _at_least(lo, hi, crab_sin, c * crab_cos - far_half_width_m)
        lo, hi = _at_least(lo, hi, -crab_sin, -c * crab_cos - far_half_width_m)
    if lo > hi:
        return UNSEEN
    q = min(max(0.0, lo), hi)
    return q**2 + c**2 + h**2


@njit(fastmath=SWEEP_FASTMATH, inline="always")
def _sweep_piece(pc, i0, i1, j0, j1, lo_e, hi_e, planes, cov, n_touched):
    """Lower `cov.best` (squared r_min) of every cell the piece sees in the box; returns the new `n_touched`.

    Each row visits only the east interval the half-planes leave (widened by a metre for rounding).
    """
    e0, n0, cy, sy, length, up = pc.e0, pc.n0, pc.cy, pc.sy, pc.length_m, pc.up_m
    sw_e, sw_n, s, cols, inside, best, touched = (cov.south_west_e_m, cov.south_west_n_m, cov.cell_m, cov.cols,
                                                  cov.inside, cov.best, cov.touched)
    cutoff2 = cov.cutoff_m**2
    relief, unit, crabbed = cov.relief, cov.unit_trapezoid, pc.crab_sin != 0.0
    for i in range(i0, i1 + 1):
        span_lo, span_hi = _row_span(planes, sw_n + (i + 0.5) * s - n0, lo_e - e0, hi_e - e0)
        span_lo, span_hi = span_lo + e0, span_hi + e0
        if span_lo > span_hi:
            continue
        ja = max(j0, int(np.floor((span_lo - 1.0 - sw_e) / s - 0.5)))
        jb = min(j1, int(np.ceil((span_hi + 1.0 - sw_e) / s - 0.5)))
        for j in range(ja, jb + 1):
            idx = i * cols + j
            if not inside[idx]:
                continue
            east = sw_e + (j + 0.5) * s
            north = sw_n + (i + 0.5) * s
            x = (east - e0) * cy + (north - n0) * sy  # ahead of the start's nadir point
            c = -(east - e0) * sy + (north - n0) * cy
            c_abs = abs(c)
            if relief:  # the trapezoid at the cell's own depth below the camera
                h = up - cov.cell_ground_m[idx]
                if h <= 0:
                    continue
                if crabbed:
                    r2 = _r2_seen_crabbed(x, c, length, h * unit[0], h * unit[1], h * unit[2], h * unit[3], pc.slope,
                                          h, pc.crab_cos, pc.crab_sin)
                else:
                    r2 = _r2_seen(x, c_abs, length, h * unit[0], h * unit[1], h * unit[2], h * unit[3], pc.slope, h)
            elif crabbed:
                r2 = _r2_seen_crabbed(x, c, length, pc.near_m, pc.far_m, pc.near_half_width_m, pc.far_half_width_m,
                                      pc.slope, up, pc.crab_cos, pc.crab_sin)
            else:
                r2 = _r2_seen(x, c_abs, length, pc.near_m, pc.far_m, pc.near_half_width_m, pc.far_half_width_m,
                              pc.slope, up)
            if r2 > cutoff2:
                continue
            if r2 < best[idx]:
                if best[idx] == UNSEEN:
                    touched[n_touched] = idx
                    n_touched += 1
                best[idx] = r2
    return n_touched


@njit(fastmath=SWEEP_FASTMATH)
def _sweep_kernel(starts, ends, cov):
    """r_min of every cell swept by level footprints sliding along straight pieces.

    Piece p flies from starts[p] to ends[p] (heights above the datum, `above_datum`) at its mean
    height, the trapezoid the unit-height one scaled by the depth of each cell below it (the
    footprint of a level camera grows linearly with height). Returns (cells sorted, r_min over the
    pieces). `cov.best` holds UNSEEN between calls (squared ranges while it runs) and is restored;
    `cov.touched` lists the cells it lowered.
    The numpy reference is tests/planning/test_coverage.py::_sweep_reference (the rule on every cell).
    """
    n_touched = 0
    planes = np.empty((6, 3))
    for p in range(starts.shape[0]):
        pc = _piece(starts[p], ends[p], cov)
        if pc.reach_m <= 0 or pc.ahead_lo_m > pc.ahead_hi_m:
            continue
        i0, i1, j0, j1, lo_e, hi_e = _swept_box(pc, cov)
        _fill_half_planes(planes, pc)
        n_touched = _sweep_piece(pc, i0, i1, j0, j1, lo_e, hi_e, planes, cov, n_touched)
    best = cov.best
    cells = np.sort(cov.touched[:n_touched])
    ranges = np.empty(n_touched)
    for k in range(n_touched):
        idx = cells[k]
        ranges[k] = np.sqrt(best[idx])
        best[idx] = UNSEEN
    return cells, ranges


@njit
def sweep_pieces(starts, ends, cov):
    """`_sweep_kernel` over straight pieces starts[p] -> ends[p] (heights above the ground under them), with
    `cov` = `Coverage.kernel_args`."""
    return _sweep_kernel(above_datum(starts, cov), above_datum(ends, cov), cov)


@njit
def _without(cells, ranges, drop):
    """The sorted `cells` (with their `ranges`) that are not in the sorted `drop`."""
    keep = np.ones(cells.shape[0], dtype=np.bool_)
    j = 0
    for i in range(cells.shape[0]):
        while j < drop.shape[0] and drop[j] < cells[i]:
            j += 1
        keep[i] = not (j < drop.shape[0] and drop[j] == cells[i])
    return cells[keep], ranges[keep]


@njit
def _refine_arcs(poses, arc_chord_m):
    """`poses` with every turning step longer than `arc_chord_m` split into equal sub-steps on an arc.

    A step turning d_psi is replaced by the circular arc through its two positions that turns
    d_psi, symmetric about the step's chord (for a step on a Dubins arc: that arc), cut into
    equal sub-steps at equal heading increments (height linear). So the pieces can turn less
    than the path's own pose spacing allows, and the last sub-step still ends on the next pose.
    """
    n = poses.shape[0]
    counts = np.ones(n - 1, dtype=np.int64)
    for k in range(n - 1):
        d = poses[k + 1, 3] - poses[k, 3]
        d = np.arctan2(np.sin(d), np.cos(d))
        step = np.hypot(poses[k + 1, 0] - poses[k, 0], poses[k + 1, 1] - poses[k, 1])
        if abs(d) > STRAIGHT_TOL_RAD and step > arc_chord_m:
            counts[k] = int(np.ceil(step / arc_chord_m))
    out = np.empty((int(counts.sum()) + 1, 4))
    m = 0
    for k in range(n - 1):
        out[m] = poses[k]
        m += 1
        q = counts[k]
        if q == 1:
            continue
        de, dn = poses[k + 1, 0] - poses[k, 0], poses[k + 1, 1] - poses[k, 1]
        d = poses[k + 1, 3] - poses[k, 3]
        d = np.arctan2(np.sin(d), np.cos(d))
        radius = np.hypot(de, dn) / (2.0 * np.sin(0.5 * abs(d)))
        heading0 = np.arctan2(dn, de) - 0.5 * d  # the arc's tangent at its start
        c0, s0 = np.cos(heading0), np.sin(heading0)
        for i in range(1, q):
            theta = d * i / q
            ahead = radius * np.sin(abs(theta))
            left = np.sign(d) * radius * (1.0 - np.cos(theta))
            out[m, 0] = poses[k, 0] + ahead * c0 - left * s0
            out[m, 1] = poses[k, 1] + ahead * s0 + left * c0
            out[m, 2] = poses[k, 2] + (poses[k + 1, 2] - poses[k, 2]) * i / q
            out[m, 3] = poses[k, 3] + theta
            m += 1
    out[m] = poses[n - 1]
    return out


@njit
def _refine_climbs(poses, cov):
    """`poses` (heights above the datum) with every step whose height changes more than RELIEF_STEP_M split
    into equal sub-steps (position and yaw linear), each at its own height above the ground under it."""
    n = poses.shape[0]
    counts = np.ones(n - 1, dtype=np.int64)
    for k in range(n - 1):
        counts[k] = max(int(np.ceil(abs(poses[k + 1, 2] - poses[k, 2]) / RELIEF_STEP_M)), 1)
    out = np.empty((int(counts.sum()) + 1, 4))
    m = 0
    for k in range(n - 1):
        out[m] = poses[k]
        m += 1
        g0 = poses[k, 2] - ground_under_m(poses[k, 0], poses[k, 1], cov)
        g1 = poses[k + 1, 2] - ground_under_m(poses[k + 1, 0], poses[k + 1, 1], cov)
        turn = poses[k + 1, 3] - poses[k, 3]
        turn = np.arctan2(np.sin(turn), np.cos(turn))  # the short way round, also across +-pi
        for i in range(1, counts[k]):
            f = i / counts[k]
            for q in (0, 1):
                out[m, q] = poses[k, q] + f * (poses[k + 1, q] - poses[k, q])
            out[m, 3] = poses[k, 3] + f * turn
            out[m, 2] = g0 + f * (g1 - g0) + ground_under_m(out[m, 0], out[m, 1], cov)
            m += 1
    out[m] = poses[n - 1]
    return out


@njit
def edge_minus_frame_kernel(poses, frame_cells, cov):
    """(cells sorted, r_min) swept along dense poses, without the sorted `frame_cells` of the end frame.

    `cov` is `Coverage.kernel_args`.
    """
    if poses.shape[0] < 2:
        return np.empty(0, dtype=np.int64), np.empty(0)
    poses = _refine_arcs(poses, cov.arc_chord_m)
    if cov.relief:
        poses = _refine_climbs(above_datum(poses, cov), cov)
    breaks = _piece_breaks(poses, cov.arc_chord_m, RELIEF_STEP_M if cov.relief else 0.0)
    n = breaks.shape[0] - 1
    # An edge that starts in a turn also gets its start pose's own footprint (a zero-length piece at
    # the true yaw): the first chord flies a heading half a chord's turn ahead of it.
    d = poses[1, 3] - poses[0, 3]
    first = 1 if abs(np.arctan2(np.sin(d), np.cos(d))) > STRAIGHT_TOL_RAD else 0
    starts = np.empty((n + first, 4))
    ends = np.empty((n + first, 4))
    if first:
        starts[0] = poses[0]
        ends[0] = poses[0]
    for p in range(n):
        starts[p + first] = poses[breaks[p]]
        ends[p + first] = poses[breaks[p + 1]]
    cells, ranges = _sweep_kernel(starts, ends, cov)
    return _without(cells, ranges, frame_cells)


@njit
def edge_kernel(poses, cov):
    """Coverage.edge compiled: (cells sorted, r_min) swept along dense poses, the end pose's frame excluded."""
    frame_cells, _ = level_frame_kernel(poses[poses.shape[0] - 1], cov)
    return edge_minus_frame_kernel(poses, frame_cells, cov)


@njit
def level_frame_kernel(pose, cov):
    """Coverage.frame compiled for a level body: (cells sorted, slant ranges) one frame at `pose` sees."""
    if cov.relief:  # a piece of no length: the trapezoid at each cell's depth, at the pose's own yaw
        at = above_datum(pose.reshape(1, 4), cov)
        return _sweep_kernel(at, at, cov)
    east0, north0, up, yaw = pose[0], pose[1], pose[2], pose[3]
    cutoff_m = cov.cutoff_m
    reach = np.sqrt(max(cutoff_m**2 - up**2, 0.0))
    if reach <= 0:
        return np.empty(0, dtype=np.int64), np.empty(0)
    corners = _level_corners(cov.corner_rays, east0, north0, up, yaw, 4 * reach)
    return _frame_kernel(corners, east0, north0, up, reach, cov)


@njit
def _pyramid_kernel(normals, east0, north0, height, i0, i1, j0, j1, cov):
    """Area cells in rows i0..i1, columns j0..j1 whose centres, on the ground, lie within the cutoff and
    inside the image's pyramid (apex at the camera, `height` above the datum; `normals` (4, 3) the inward
    normals of its sides, ENU): (cells sorted, slant ranges)."""
    sw_e, sw_n, s, cols, inside, ground = (cov.south_west_e_m, cov.south_west_n_m, cov.cell_m, cov.cols, cov.inside,
                                           cov.cell_ground_m)
    n_max = max(i1 - i0 + 1, 0) * max(j1 - j0 + 1, 0)
    cells = np.empty(n_max, dtype=np.int64)
    ranges = np.empty(n_max)
    n = 0
    cutoff2 = cov.cutoff_m**2
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            idx = i * cols + j
            if not inside[idx]:
                continue
            de = sw_e + (j + 0.5) * s - east0
            dn = sw_n + (i + 0.5) * s - north0
            dz = ground[idx] - height
            r2 = de * de + dn * dn + dz * dz
            if r2 > cutoff2:
                continue
            ok = True
            for k in range(4):
                ok = ok and normals[k, 0] * de + normals[k, 1] * dn + normals[k, 2] * dz >= 0
            if ok:
                cells[n] = idx
                ranges[n] = np.sqrt(r2)
                n += 1
    return cells[:n], ranges[:n]


class Coverage:
    """Cell sightings of one camera over one grid, for frames and edges.

    The per-cell loops are compiled with numba (measured against numpy in docs/performance.md,
    section "Planner"); `kernel_args` hands the same loops to other compiled code (the planner's
    fused extension). The scratch arrays make a `Coverage` unsafe to share between threads.
    """

    def __init__(self, camera: Camera, grid: GridGeometry, inside: np.ndarray, cutoff_m: float, arc_chord_m: float,
                 ground: Terrain | None = None):
        self.camera = camera
        self.ground = ground
        self._centres_en_m = grid.centres_en_m()
        self.grid = grid
        self.inside = np.ascontiguousarray(inside, dtype=bool)
        self.cutoff_m = float(cutoff_m)
        self.arc_chord_m = float(arc_chord_m)
        unit = Trapezoid.of(camera, 1.0)
        if not np.isfinite(unit.far_m):
            raise ValueError("the camera's far image edge is at or above the horizon; mission validation rejects this")
        u, v = np.array(CORNERS_UV).T
        self.kernel_args = CoverageArgs(
            corner_rays=np.ascontiguousarray(camera.rays_body(u, v)),
            unit_trapezoid=np.array([unit.near_m, unit.far_m, unit.near_half_width_m, unit.far_half_width_m]),
            arc_chord_m=self.arc_chord_m, cutoff_m=self.cutoff_m,
            south_west_e_m=float(grid.south_west_en_m[0]), south_west_n_m=float(grid.south_west_en_m[1]),
            cell_m=float(grid.cell_size_m), rows=int(grid.shape[0]), cols=int(grid.shape[1]), inside=self.inside,
            best=np.full(grid.size, UNSEEN), touched=np.empty(grid.size, dtype=np.int64),
            **relief_args(ground, grid, self.inside),
        )

    def in_wind(self, wind_ratio_en) -> "Coverage":
        """This coverage for an aircraft that crabs into the wind `wind_ratio_en` (the wind over the airspeed, east
        and north): its edges sweep the footprint turned by the crab angle off the course (poses' yaws are headings)."""
        out = copy.copy(self)
        out.kernel_args = self.kernel_args._replace(wind_ratio_e=float(wind_ratio_en[0]),
                                                    wind_ratio_n=float(wind_ratio_en[1]))
        return out

    def frame(self, pose, pitch_rad: float = 0.0, roll_rad: float = 0.0) -> Seen:
        """Cells one frame sees from pose (east_m, north_m, up_m, yaw_rad), at their slant ranges."""
        pose = np.asarray(pose, dtype=float)[:4]
        if pitch_rad == 0.0 and roll_rad == 0.0:
            return Seen(*level_frame_kernel(np.ascontiguousarray(pose), self.kernel_args))
        east0, north0, up, yaw = (float(v) for v in pose)
        reach = np.sqrt(max(self.cutoff_m**2 - up**2, 0.0))
        if reach <= 0:
            return Seen.empty()
        u, v = np.array(CORNERS_UV).T
        rot = body_to_enu(yaw, pitch_rad, roll_rad)
        if self.kernel_args.relief:
            return self._pyramid_frame(east0, north0, up, rot)
        corners = np.ascontiguousarray(self.camera.ground_points((east0, north0, up), rot, u, v, 4 * reach))
        return Seen(*_frame_kernel(corners, east0, north0, up, float(reach), self.kernel_args))

    def _pyramid_frame(self, east0: float, north0: float, up: float, rotation: np.ndarray) -> Seen:
        """`frame` over relief: the cells whose centres on the DEM lie inside the image's pyramid.

        The box searched holds the pyramid between the planes through the highest and the lowest
        area cell (its cross-sections there, cut at the cutoff's reach); the cutoff's whole disc when
        a corner's ray points up (a rolled or pitched-up camera can see a hillside above it)."""
        cov = self.kernel_args
        height = self.camera_height_m(east0, north0, up)
        lo, hi = max(height - cov.ground_hi_m, 0.0), max(height - cov.ground_lo_m, 0.0)
        reach = np.sqrt(max(self.cutoff_m**2 - lo**2, 0.0))
        if reach <= 0:
            return Seen.empty()
        rays = cov.corner_rays @ rotation.T
        normals = np.cross(rays, np.roll(rays, -1, axis=0))
        normals *= np.sign(normals @ rays.mean(axis=0))[:, None]  # inward: the optical axis is inside
        box_lo, box_hi = np.array([east0 - reach, north0 - reach]), np.array([east0 + reach, north0 + reach])
        if np.all(rays[:, 2] < 0):
            section = np.concatenate([(east0, north0) + rays[:, :2] * (h / -rays[:, 2])[:, None] for h in (lo, hi)])
            box_lo, box_hi = np.maximum(box_lo, section.min(axis=0)), np.minimum(box_hi, section.max(axis=0))
        i0, i1, j0, j1 = _box(box_lo[0], box_lo[1], box_hi[0], box_hi[1], cov)
        return Seen(*_pyramid_kernel(np.ascontiguousarray(normals), east0, north0, height, i0, i1, j0, j1, cov))

    def footprint_en_m(self, pose) -> np.ndarray:
        """The level image's four ground corners (4, 2) from `pose` (east_m, north_m, up_m, yaw_rad), cut at
        the cutoff: on flat ground `Camera.footprint_en_m`, over relief the corner rays cast onto the DEM
        (a ray that meets no ground within the cutoff ends at the cutoff's horizontal reach)."""
        east0, north0, up, yaw = (float(v) for v in np.asarray(pose, dtype=float)[:4])
        if not self.kernel_args.relief:
            return self.camera.footprint_en_m(east0, north0, up, yaw, self.cutoff_m)
        rays = self.kernel_args.corner_rays @ body_to_enu(yaw).T
        points, dist = self.cast(east0, north0, up, rays, self.cutoff_m)
        horizontal = rays[:, :2] / np.linalg.norm(rays[:, :2], axis=1)[:, None]
        return np.where(np.isfinite(dist)[:, None], points, (east0, north0) + horizontal * self.cutoff_m)

    def camera_height_m(self, east_m: float, north_m: float, up_m: float) -> float:
        """Over relief, the height [m] above the datum of a camera `up_m` above the ground under it."""
        return up_m + ground_under_m(east_m, north_m, self.kernel_args)

    def cast(self, east_m: float, north_m: float, up_m: float, rays_enu: np.ndarray,
             max_range_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Over relief, where rays (k, 3, ENU, any length) from a camera `up_m` above the ground under it first
        meet the DEM within `max_range_m`: ((k, 2) east/north, NaN where they do not; distances, inf there)."""
        unit = np.ascontiguousarray(rays_enu / np.linalg.norm(rays_enu, axis=1)[:, None])
        points, dist = cast_rays(east_m, north_m, self.camera_height_m(east_m, north_m, up_m), unit, max_range_m,
                                 self.kernel_args)
        return points[:, :2], dist

    def ranges_m(self, pose, cells: np.ndarray) -> np.ndarray:
        """The slant ranges [m] from `pose` (east_m, north_m, up_m, yaw_rad) to the centres of `cells` on the ground."""
        cov = self.kernel_args
        east0, north0, up = (float(v) for v in np.asarray(pose, dtype=float)[:3])
        depth = self.camera_height_m(east0, north0, up) - cov.cell_ground_m[cells] if cov.relief else up
        east, north = self._centres_en_m
        return np.sqrt((east[cells] - east0) ** 2 + (north[cells] - north0) ** 2 + depth**2)

    def straight(self, start, end) -> Seen:
        """r_min of every cell swept by the level footprint from `start` to `end` (one heading)."""
        starts = np.asarray(start, dtype=float)[None, :4].copy()
        ends = np.asarray(end, dtype=float)[None, :4].copy()
        return Seen(*sweep_pieces(starts, ends, self.kernel_args))

    def edge(self, poses: np.ndarray) -> Seen:
        """Cells swept along an edge given as dense poses (N, 4), each at r_min, end frame excluded.

        Runs of poses with one heading form straight pieces; elsewhere consecutive poses form
        chords. The cells the last pose's (level) frame sees are left to that frame.
        """
        poses = np.ascontiguousarray(poses, dtype=float)
        if len(poses) < 2:
            return Seen.empty()
        return Seen(*edge_kernel(poses, self.kernel_args))
