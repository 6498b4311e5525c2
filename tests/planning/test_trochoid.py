"""Trochoids (planning/trochoid.py) against closed forms, their own kinematics, the Dubins limit, and OMPL.

OMPL's `TrochoidStateSpace` was measured before trusting it, and it is not trusted: in still air
(wind ratio 0) its distance is longer than its own `DubinsStateSpace` on about half of random pose
pairs, by a fraction of a full turn (it finds LSL and RSR, seldom LSR and RSL). The planner uses the
closed form here; where OMPL does find a path of the same word, the two agree to 1e-6 m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from ompl import base as ob

from tigris_companion.planning import dubins_closed_form as dcf
from tigris_companion.planning import trochoid

R = 100.0


def _pairs(seed: int, n: int, spread_m: float = 800.0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        a = np.array([0.0, 0.0, 100.0, rng.uniform(-math.pi, math.pi)])
        b = np.array([*rng.uniform(-spread_m, spread_m, 2), 100.0, rng.uniform(-math.pi, math.pi)])
        yield a, b


def _ompl_length(space, a, b) -> float:
    sa, sb = space.allocState(), space.allocState()
    sa.setXY(a[0], a[1])
    sa.setYaw(a[3])
    sb.setXY(b[0], b[1])
    sb.setYaw(b[3])
    return space.distance(sa, sb)


def test_straight_with_the_wind_and_across_it():
    """Along a tailwind r the ground speed is 1 + r air units; across a wind the aircraft crabs at
    asin(r) and makes good sqrt(1 - r^2)."""
    a, b = np.array([0.0, 0.0, 100.0, 0.0]), np.array([1000.0, 0.0, 100.0, 0.0])
    assert trochoid.length_m(a, b, R, 0.3, 0.0) == pytest.approx(1000.0 / 1.3, abs=1e-3)
    crab = math.asin(0.5)  # a wind blowing south (r = (0, -0.5)) is met heading north of east
    a[3] = b[3] = crab
    assert trochoid.length_m(a, b, R, 0.0, -0.5) == pytest.approx(1000.0 / math.cos(crab), abs=1e-3)


@pytest.mark.parametrize("ratio", [0.2, 0.45, 0.6])
def test_paths_end_on_the_goal_and_fly_at_airspeed_in_the_wind(ratio):
    """Every path ends at the goal position and heading; between samples the ground moves by the air step
    along the heading plus the wind's drift, and the heading turns no faster than 1 / R."""
    rng = np.random.default_rng(7)
    for a, b in _pairs(3, 150):
        direction = rng.uniform(-math.pi, math.pi)
        re, rn = ratio * math.cos(direction), ratio * math.sin(direction)
        poses = trochoid.sample(a, b, 2.0, R, re, rn)
        length = trochoid.length_m(a, b, R, re, rn)
        np.testing.assert_allclose(poses[-1, :2], b[:2], atol=1e-3)
        assert math.remainder(poses[-1, 3] - b[3], 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
        ds = length / (len(poses) - 1)
        turn = np.remainder(np.diff(poses[:, 3]) + math.pi, 2 * math.pi) - math.pi
        assert np.abs(turn).max() <= ds / R + 1e-9
        mid = poses[:-1, 3] + 0.5 * turn  # the heading over a step, to second order
        chord = np.sinc(turn / (2 * math.pi))  # a turning step's chord over its arc
        drift = np.column_stack([np.cos(mid) * chord + re, np.sin(mid) * chord + rn]) * ds
        # (a step across a segment's end is off by up to a centimetre; no drift would be r ds >= 0.4 m off)
        np.testing.assert_allclose(np.diff(poses[:, :2], axis=0), drift, atol=0.02)


def test_a_vanishing_wind_gives_the_dubins_path():
    """With |r| = 1e-9 the root scan (not the calm shortcut) finds the Dubins length on 500 random pairs."""
    for a, b in _pairs(5, 500):
        assert trochoid.length_m(a, b, R, 1e-9, 0.0) == pytest.approx(dcf.length_m(a, b, R), abs=1e-4)
        assert trochoid.length_m(a, b, R, 0.0, 0.0) == dcf.length_m(a, b, R)


def test_steer_cuts_the_goals_path_and_limits_the_climb():
    a, goal = np.array([0.0, 0.0, 100.0, 0.0]), np.array([600.0, 500.0, 300.0, 1.0])
    full = trochoid.sample(a, goal, 0.05, R, 0.25, -0.2)
    cut, travel = trochoid.steer(a, goal, 300.0, 10.0, R, math.tan(math.radians(8)), 1.0, 0.25, -0.2)
    assert travel == 300.0
    gap = np.hypot(cut[:, None, 0] - full[None, :, 0], cut[:, None, 1] - full[None, :, 1]).min(axis=1)
    assert gap.max() < 0.05  # every pose of the cut lies on the goal's path
    assert cut[-1, 2] == pytest.approx(100.0 + 300.0 * math.tan(math.radians(8)))


def test_ompl_trochoid_space_is_no_shorter_and_agrees_where_it_finds_the_same_path():
    """OMPL in still air: longer than its own Dubins space on many pairs (so it is not what the planner uses).
    In wind: ours is never longer than OMPL's on 99 % of 600 pairs; where OMPL finds a path (its length one of
    ours to within 1e-6 m), it is ours."""
    dubins = ob.DubinsStateSpace(R, False)
    calm = ob.TrochoidStateSpace(R, 0.0, 0.0)
    longer = sum(_ompl_length(calm, a, b) > _ompl_length(dubins, a, b) + 1e-3 for a, b in _pairs(11, 200))
    assert longer > 40
    worse, same = 0, 0
    rng = np.random.default_rng(13)
    for ratio in (0.2, 0.45):
        for a, b in _pairs(17, 300):
            direction = rng.uniform(-math.pi, math.pi)
            ours = trochoid.length_m(a, b, R, ratio * math.cos(direction), ratio * math.sin(direction))
            theirs = _ompl_length(ob.TrochoidStateSpace(R, ratio, direction), a, b)
            worse += ours > theirs + 1e-3
            same += abs(ours - theirs) < 1e-6
    assert worse <= 6 and same >= 400
