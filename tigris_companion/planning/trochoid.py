"""Trochoids: shortest paths at one airspeed and turn radius in a steady wind, compiled with numba.

In the air mass the aircraft flies a Dubins curve (turn radius R, the air-relative one). The wind
carries it r s metres, where s is the air distance flown [m] and r = wind / airspeed (|r| < 1). A
path from ground pose a to ground pose b is therefore the air Dubins curve from a to the *virtual
goal* b - r T, where T is the path's air length: the goal drifts upwind while the aircraft flies
(McGee and Hedrick 2005; Techy and Woolsey 2009). T solves g(T) = L_w(a, b - r T) - T = 0 for one
of the six Dubins words w; the path is the least T over the words.

`solve` scans T upwards from |ab| / (1 + |r|) (below it every g is positive) in steps of R / 8 and
bisects the first step in which some word's g changes sign; where a word's g dips between three
samples, a golden-section search finds whether the dip touches zero. A sign change at a jump of a
word's length (a segment wrapping through 2 pi, a word appearing) is no root and the scan goes on.
A root the scan still steps over is missed and a longer path taken: tests/planning/test_trochoid.py
measures how often that happens against OMPL's `TrochoidStateSpace`.

Lengths are air metres (flight time x airspeed); poses are (east, north, up, yaw) with the yaw the
*heading* (the air-relative direction the nose and camera point), not the ground course: in a
crosswind the two differ by the crab angle. With r = 0 every function is `dubins_closed_form`'s.
"""

from __future__ import annotations

import math

import numpy as np

from tigris_companion.jit import njit
from tigris_companion.planning import dubins_closed_form as dcf

SCAN_STEP_RADII = 0.125  # the scan's step in T [turn radii]
ROOT_TOL_M = 1e-3  # |g| at a bisected root; a jump in a word's length leaves about 2 pi R
BISECTIONS = 60


@njit
def _word_gaps(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, t_m, out):
    """Fill `out` (6,) with g_w(T) = R L_w(a, b - r T) - T per word [m]; inf where a word does not exist."""
    vx, vy = bx - re * t_m, by - rn * t_m
    d, alpha, beta = dcf.relative_geometry(ax, ay, ayaw, vx, vy, byaw, radius_m)
    if d < dcf._EPS and abs(alpha - beta) < dcf._EPS:
        for w in range(6):
            out[w] = (radius_m * d if w == 0 else np.inf) - t_m
        return
    seg = dcf.word_segments(d, alpha, beta)
    for w in range(6):
        out[w] = radius_m * (seg[w, 0] + seg[w, 1] + seg[w, 2]) - t_m


@njit
def _gap(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, t_m, word, buf):
    _word_gaps(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, t_m, buf)
    return buf[word]


@njit
def _root_after(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, word, lo, hi, buf):
    """The T in (lo, hi] where `word`'s gap, positive at lo and not at hi, reaches zero (bisected); inf
    when the change of sign is a jump in the word's length, not a root."""
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        if _gap(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, mid, word, buf) > 0.0:
            lo = mid
        else:
            hi = mid
    return hi if abs(_gap(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, hi, word, buf)) < ROOT_TOL_M else np.inf


@njit
def _dip(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, word, lo, hi, buf):
    """The T of `word`'s least gap in [lo, hi] (golden section) and the gap there."""
    g = 0.5 * (math.sqrt(5.0) - 1.0)
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    fc = _gap(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, c, word, buf)
    fd = _gap(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, d, word, buf)
    for _ in range(BISECTIONS):
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = _gap(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, c, word, buf)
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = _gap(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, d, word, buf)
    return (c, fc) if fc < fd else (d, fd)


@njit
def solve(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn):
    """(T [air m], word, segments (3,) of that word's air Dubins curve to the virtual goal) of the shortest
    trochoid a -> b. T is inf (word -1) when the scan finds no root up to its bound (not seen in the tests)."""
    wr = math.hypot(re, rn)
    chord = math.hypot(bx - ax, by - ay)
    step = SCAN_STEP_RADII * radius_m
    t_max = (chord + 8.0 * math.pi * radius_m) / max(1.0 - wr, 1e-3) + 4.0 * step
    t0 = chord / (1.0 + wr)
    before, prev, cur, buf = np.full(6, np.inf), np.empty(6), np.empty(6), np.empty(6)
    _word_gaps(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, t0, prev)
    for w in range(6):
        if prev[w] == 0.0:  # a root at the scan's start: the wind straight along a straight path
            return _answer(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, t0, w)
    k = 0
    while t0 + k * step < t_max:
        t_prev, t = t0 + k * step, t0 + (k + 1) * step
        _word_gaps(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, t, cur)
        best, best_word = np.inf, -1
        for w in range(6):
            root = np.inf
            if prev[w] > 0.0 and cur[w] <= 0.0:
                root = _root_after(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, w, t_prev, t, buf)
            elif 0.0 < prev[w] < min(before[w], cur[w]) and k > 0:  # a dip between samples may touch zero
                t_min, g_min = _dip(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, w, t_prev - step, t, buf)
                if g_min <= 0.0:
                    root = _root_after(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, w, t_prev - step, t_min, buf)
            if root < best:
                best, best_word = root, w
        if best_word >= 0:
            return _answer(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, best, best_word)
        before[:] = prev
        prev[:] = cur
        k += 1
    return np.inf, -1, np.zeros(3)


@njit
def _answer(ax, ay, ayaw, bx, by, byaw, radius_m, re, rn, t_m, word):
    """(air length [m], word, segments) of `word`'s curve to the virtual goal at T = t_m."""
    d, alpha, beta = dcf.relative_geometry(ax, ay, ayaw, bx - re * t_m, by - rn * t_m, byaw, radius_m)
    seg = np.zeros(3)
    if d < dcf._EPS and abs(alpha - beta) < dcf._EPS:
        seg[1] = d
        return radius_m * d, 0, seg
    seg[:] = dcf.word_segments(d, alpha, beta)[word]
    return radius_m * (seg[0] + seg[1] + seg[2]), word, seg


@njit
def length_m(a, b, radius_m, re, rn):
    """Air length [m] of the shortest trochoid from pose a to pose b (the Dubins length when r = 0)."""
    if re == 0.0 and rn == 0.0:
        return dcf.length_m(a, b, radius_m)
    return solve(a[0], a[1], a[3], b[0], b[1], b[3], radius_m, re, rn)[0]


@njit
def _sample_solved(a, b_up, b_yaw, spacing_m, upto_m, radius_m, re, rn, word, seg):
    """Poses (N, 4) of a solved trochoid from its start up to air distance `upto_m`, at most `spacing_m` apart:
    the air curve's poses carried by the wind, the yaw the heading, the height linear from a's to `b_up`."""
    total = radius_m * (seg[0] + seg[1] + seg[2])
    n = max(1, int(math.ceil(upto_m / spacing_m)))
    last = upto_m / total if total > 0 else 1.0
    fractions = np.arange(n + 1) * (last / n)
    air = dcf.poses_along(a[0], a[1], a[3], radius_m, word, seg, fractions)
    out = np.empty((n + 1, 4))
    for k in range(n + 1):
        s = fractions[k] * total
        out[k, 0], out[k, 1], out[k, 3] = air[k, 0] + re * s, air[k, 1] + rn * s, air[k, 2]
        out[k, 2] = a[2] + (b_up - a[2]) * k / n
    out[0, 3] = dcf._wrap_pi(a[3])
    if last >= 1.0:
        out[n, 3] = dcf._wrap_pi(b_yaw)
    return out


@njit
def sample(a, b, spacing_m, radius_m, re, rn):
    """Poses (N, 4) along the shortest trochoid a -> b, both ends included, at most `spacing_m` [air m] apart."""
    if re == 0.0 and rn == 0.0:
        return dcf.sample(a, b, spacing_m, dcf.length_m(a, b, radius_m), radius_m)
    t_m, word, seg = solve(a[0], a[1], a[3], b[0], b[1], b[3], radius_m, re, rn)
    if word < 0:
        return np.empty((0, 4))
    return _sample_solved(a, b[2], b[3], spacing_m, t_m, radius_m, re, rn, word, seg)


@njit
def steer(start, goal, max_m, spacing_m, radius_m, climb_slope, min_step_m, re, rn):
    """`dubins_closed_form.steer` in the wind r = (re, rn): dense poses from `start` towards `goal`, cut after
    `max_m` air metres, and the air length flown. The prefix of the shortest trochoid to the goal is
    itself the shortest to where it ends, so the poses are the goal's path, cut."""
    if re == 0.0 and rn == 0.0:
        return dcf.steer(start, goal, max_m, spacing_m, radius_m, climb_slope, min_step_m)
    full_m, word, seg = solve(start[0], start[1], start[3], goal[0], goal[1], goal[3], radius_m, re, rn)
    travel_m = min(full_m, max_m)
    if word < 0 or travel_m < min_step_m:
        return np.empty((0, 4)), travel_m
    goal_up = start[2] + (goal[2] - start[2]) * (travel_m / full_m)
    reach = climb_slope * travel_m
    end_up = min(max(goal_up, start[2] - reach), start[2] + reach)
    return _sample_solved(start, end_up, goal[3], spacing_m, travel_m, radius_m, re, rn, word, seg), travel_m
