"""Closed-form shortest Dubins paths (the six words of Shkel and Lumelsky), compiled with numba.

Follows OMPL's `DubinsStateSpace` conventions so the two agree: lengths are normalised by the
turn radius, the words are tried in the order LSL, RSR, RSL, LSR, RLR, LRL and a later word wins
only when strictly shorter, and a pose at fraction t of the path is found by walking t times the
normalised length through the three segments. `planning/dubins.py` computes the word once per
edge here and then every sample pose, instead of OMPL recomputing the path per pose.
"""

from __future__ import annotations

import math

import numpy as np

from tigris_companion.jit import njit

TWO_PI = 2.0 * math.pi
_EPS = 1e-6  # OMPL's DUBINS_EPS
_ZERO = -1e-7  # OMPL's DUBINS_ZERO: a slightly negative discriminant still counts as a tangent

# Turn of each segment per word: +1 left, -1 right, 0 straight.
WORDS = ("LSL", "RSR", "RSL", "LSR", "RLR", "LRL")
TURNS = np.array([[1, 0, 1], [-1, 0, -1], [-1, 0, 1], [1, 0, -1], [-1, 1, -1], [1, -1, 1]],
                 dtype=np.int64)


@njit
def _mod2pi(x: float) -> float:
    if x < 0.0 and x > _ZERO:
        return 0.0
    xm = x - TWO_PI * math.floor(x / TWO_PI)
    if TWO_PI - xm < 0.5 * _EPS:
        xm = 0.0
    return xm


@njit
def word_segments(d: float, alpha: float, beta: float) -> np.ndarray:
    """Normalised segment lengths (6, 3) of every word [radius units]; inf where a word does not exist.

    d: start-goal distance over the turn radius; alpha, beta: start and goal yaw relative to the
    start-goal bearing [rad].
    """
    out = np.full((6, 3), np.inf)
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    cab = ca * cb + sa * sb
    tmp = 2.0 + d * d - 2.0 * (cab - d * (sa - sb))  # LSL
    if tmp >= _ZERO:
        theta = math.atan2(cb - ca, d + sa - sb)
        out[0, 0], out[0, 1], out[0, 2] = _mod2pi(theta - alpha), math.sqrt(max(tmp, 0.0)), _mod2pi(beta - theta)
    tmp = 2.0 + d * d - 2.0 * (cab - d * (sb - sa))  # RSR
    if tmp >= _ZERO:
        theta = math.atan2(ca - cb, d - sa + sb)
        out[1, 0], out[1, 1], out[1, 2] = _mod2pi(alpha - theta), math.sqrt(max(tmp, 0.0)), _mod2pi(theta - beta)
    tmp = d * d - 2.0 + 2.0 * (cab - d * (sa + sb))  # RSL
    if tmp >= _ZERO:
        p = math.sqrt(max(tmp, 0.0))
        theta = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        out[2, 0], out[2, 1], out[2, 2] = _mod2pi(alpha - theta), p, _mod2pi(beta - theta)
    tmp = d * d - 2.0 + 2.0 * (cab + d * (sa + sb))  # LSR
    if tmp >= _ZERO:
        p = math.sqrt(max(tmp, 0.0))
        theta = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        out[3, 0], out[3, 1], out[3, 2] = _mod2pi(theta - alpha), p, _mod2pi(theta - beta)
    tmp = 0.125 * (6.0 - d * d + 2.0 * (cab + d * (sa - sb)))  # RLR
    if abs(tmp) < 1.0:
        p = TWO_PI - math.acos(tmp)
        theta = math.atan2(ca - cb, d - sa + sb)
        t = _mod2pi(alpha - theta + 0.5 * p)
        out[4, 0], out[4, 1], out[4, 2] = t, p, _mod2pi(alpha - beta - t + p)
    tmp = 0.125 * (6.0 - d * d + 2.0 * (cab - d * (sa - sb)))  # LRL
    if abs(tmp) < 1.0:
        p = TWO_PI - math.acos(tmp)
        theta = math.atan2(cb - ca, d + sa - sb)
        t = _mod2pi(theta - alpha + 0.5 * p)
        out[5, 0], out[5, 1], out[5, 2] = t, p, _mod2pi(beta - alpha - t + p)
    return out


@njit
def relative_geometry(ax: float, ay: float, ayaw: float, bx: float, by: float, byaw: float,
                      radius_m: float):
    """(d, alpha, beta) of `word_segments` for poses a, b [m, rad] and the turn radius [m]."""
    dx, dy = bx - ax, by - ay
    th = math.atan2(dy, dx)
    return math.sqrt(dx * dx + dy * dy) / radius_m, _mod2pi(ayaw - th), _mod2pi(byaw - th)


@njit
def shortest_word(ax: float, ay: float, ayaw: float, bx: float, by: float, byaw: float,
                  radius_m: float):
    """(word index into WORDS, normalised segment lengths (3,)) of the shortest path a -> b."""
    d, alpha, beta = relative_geometry(ax, ay, ayaw, bx, by, byaw, radius_m)
    seg = np.zeros(3)
    if d < _EPS and abs(alpha - beta) < _EPS:
        seg[1] = d
        return 0, seg
    words = word_segments(d, alpha, beta)
    best, best_len = 0, words[0].sum()
    for w in range(1, 6):
        length = words[w].sum()
        if length < best_len:
            best, best_len = w, length
    return best, words[best].copy()


@njit
def poses_along(ax: float, ay: float, ayaw: float, radius_m: float, word: int, seg: np.ndarray,
                fractions: np.ndarray) -> np.ndarray:
    """Poses (N, 3) east [m], north [m], yaw [rad, in [-pi, pi)] at `fractions` of the path's length."""
    turns = TURNS[word]
    total = seg[0] + seg[1] + seg[2]
    # Start of each segment in the unit-radius frame centred on a.
    sx, sy, syaw = np.zeros(3), np.zeros(3), np.zeros(3)
    x, y, phi = 0.0, 0.0, ayaw
    for i in range(3):
        sx[i], sy[i], syaw[i] = x, y, phi
        x, y, phi = _advance(x, y, phi, turns[i], seg[i])
    out = np.empty((fractions.shape[0], 3))
    for k in range(fractions.shape[0]):
        rest = fractions[k] * total
        x, y, phi = 0.0, 0.0, ayaw
        for i in range(3):
            if rest <= 0.0:
                break
            v = min(rest, seg[i])
            x, y, phi = _advance(sx[i], sy[i], syaw[i], turns[i], v)
            rest -= v
        out[k, 0] = ax + radius_m * x
        out[k, 1] = ay + radius_m * y
        out[k, 2] = phi - TWO_PI * math.floor((phi + math.pi) / TWO_PI)
    return out


@njit
def poses_between(ax: float, ay: float, a_up: float, ayaw: float, bx: float, by: float, b_up: float,
                  byaw: float, radius_m: float, fractions: np.ndarray) -> np.ndarray:
    """Poses (N, 4) east, north, up [m], yaw [rad] at `fractions` of the shortest path a -> b's
    length, up linear in the fraction: one compiled call per edge."""
    word, seg = shortest_word(ax, ay, ayaw, bx, by, byaw, radius_m)
    horizontal = poses_along(ax, ay, ayaw, radius_m, word, seg, fractions)
    out = np.empty((fractions.shape[0], 4))
    for k in range(fractions.shape[0]):
        out[k, 0], out[k, 1], out[k, 3] = horizontal[k, 0], horizontal[k, 1], horizontal[k, 2]
        out[k, 2] = a_up + fractions[k] * (b_up - a_up)
    return out


@njit
def _advance(x: float, y: float, phi: float, turn: int, v: float):
    """Pose after `v` [radius units] of a segment turning left (+1), right (-1) or straight (0)."""
    if turn == 1:
        return x + math.sin(phi + v) - math.sin(phi), y - math.cos(phi + v) + math.cos(phi), phi + v
    if turn == -1:
        return x - math.sin(phi - v) + math.sin(phi), y + math.cos(phi - v) - math.cos(phi), phi - v
    return x + v * math.cos(phi), y + v * math.sin(phi), phi


@njit
def _wrap_pi(yaw: float) -> float:
    """`math.remainder(yaw, 2 pi)`: the yaw in [-pi, pi]."""
    return yaw - TWO_PI * np.rint(yaw / TWO_PI)


@njit
def length_m(a: np.ndarray, b: np.ndarray, radius_m: float) -> float:
    """Horizontal length [m] of the shortest Dubins curve from pose a to pose b (as OMPL's `distance`)."""
    _, seg = shortest_word(a[0], a[1], a[3], b[0], b[1], b[3], radius_m)
    return radius_m * (seg[0] + seg[1] + seg[2])


@njit
def sample(a: np.ndarray, b: np.ndarray, spacing_m: float, length: float, radius_m: float) -> np.ndarray:
    """Poses (N, 4) along the curve a -> b of horizontal length `length` [m], both ends included, at
    most `spacing_m` apart; the end yaws are a's and b's, wrapped to [-pi, pi]."""
    n = max(1, int(math.ceil(length / spacing_m)))
    out = poses_between(a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3], radius_m, np.arange(n + 1) / n)
    out[n, 3] = _wrap_pi(b[3])
    out[0, 3] = _wrap_pi(a[3])
    return out


@njit
def steer(start: np.ndarray, goal: np.ndarray, max_m: float, spacing_m: float, radius_m: float,
          climb_slope: float, min_step_m: float):
    """Dense poses from `start` towards `goal`, cut after `max_m` [m]: (poses (N, 4), length [m]).

    The height moves in proportion to the distance flown towards the goal's, held to
    `climb_slope` (rise over horizontal run) so the low-altitude Dubins-airplane case holds.
    A step shorter than `min_step_m` gives no poses (N = 0).
    """
    full_m = length_m(start, goal, radius_m)
    travel_m = min(full_m, max_m)
    if travel_m < min_step_m:
        return np.empty((0, 4)), travel_m
    if travel_m >= full_m:
        end = goal.copy()
    else:
        end = poses_between(start[0], start[1], start[2], start[3], goal[0], goal[1], goal[2], goal[3], radius_m,
                            np.array([travel_m / full_m]))[0]
    goal_up = start[2] + (goal[2] - start[2]) * (travel_m / full_m)
    reach = climb_slope * travel_m
    end[2] = min(max(goal_up, start[2] - reach), start[2] + reach)
    return sample(start, end, spacing_m, travel_m, radius_m), travel_m
