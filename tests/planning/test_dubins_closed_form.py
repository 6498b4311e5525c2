"""Closed-form Dubins paths against OMPL's `DubinsStateSpace` on thousands of random pose pairs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ompl import base as ob

from tigris_companion.planning import dubins_closed_form as cf
from tigris_companion.planning.dubins import DubinsCurves

R = 100.0
PAIRS = 3000


def _pairs(seed: int):
    """Random pose pairs (east, north, yaw): far apart, near (within 1.5 R) and nearly coincident."""
    rng = np.random.default_rng(seed)
    for k in range(PAIRS):
        a = np.array([*rng.uniform(-800, 800, 2), rng.uniform(-4, 4)])
        scale = (800.0, 1.5 * R, 1e-3)[k % 3]
        b = np.array([*(a[:2] + rng.uniform(-scale, scale, 2)), rng.uniform(-4, 4)])
        yield a, b


def _ompl(a, b):
    space = ob.DubinsStateSpace(R, False)
    sa, sb = space.allocState(), space.allocState()
    sa.setXY(a[0], a[1])
    sa.setYaw(a[2])
    sb.setXY(b[0], b[1])
    sb.setYaw(b[2])
    return space, sa, sb


def _gap_to_second_word(a, b) -> float:
    lengths = np.sort(cf.word_segments(*cf.relative_geometry(*a, *b, R)).sum(axis=1))
    return lengths[1] - lengths[0]


@pytest.mark.parametrize("seed", [0, 1])
def test_length_equals_ompl(seed):
    space = ob.DubinsStateSpace(R, False)
    sa, sb = space.allocState(), space.allocState()
    for a, b in _pairs(seed):
        sa.setXY(a[0], a[1])
        sa.setYaw(a[2])
        sb.setXY(b[0], b[1])
        sb.setYaw(b[2])
        _, seg = cf.shortest_word(*a, *b, R)
        assert seg.sum() * R == pytest.approx(space.distance(sa, sb), rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("seed", [2, 3])
def test_poses_equal_ompl_interpolate(seed):
    """Where the two shortest words differ by more than 1e-9 (no tie OMPL might break otherwise)."""
    space = ob.DubinsStateSpace(R, False)
    sa, sb, sc = space.allocState(), space.allocState(), space.allocState()
    fractions = np.linspace(0.0, 1.0, 23)
    compared = 0
    for a, b in _pairs(seed):
        if _gap_to_second_word(a, b) <= 1e-9:
            continue
        sa.setXY(a[0], a[1])
        sa.setYaw(a[2])
        sb.setXY(b[0], b[1])
        sb.setYaw(b[2])
        poses = cf.poses_between(a[0], a[1], 50.0, a[2], b[0], b[1], 80.0, b[2], R, fractions)
        np.testing.assert_allclose(poses[:, 2], 50.0 + 30.0 * fractions)
        poses = poses[:, [0, 1, 3]]
        for pose, t in zip(poses, fractions):
            space.interpolate(sa, sb, float(t), sc)
            assert abs(pose[0] - sc.getX()) <= 1e-6 and abs(pose[1] - sc.getY()) <= 1e-6
            assert abs(math.remainder(pose[2] - sc.getYaw(), 2 * math.pi)) <= 1e-6
        compared += 1
    assert compared > 0.9 * PAIRS


def test_every_word_occurs():
    """The random pairs exercise all six words, so the comparisons above cover each formula."""
    seen = {cf.WORDS[cf.shortest_word(*a, *b, R)[0]] for seed in (2, 3) for a, b in _pairs(seed)}
    assert seen == set(cf.WORDS)


def test_sampled_path_is_continuous_and_turns_no_tighter_than_radius():
    d = DubinsCurves(R)
    rng = np.random.default_rng(4)
    for _ in range(300):
        a = np.array([*rng.uniform(-300, 300, 2), 100.0, rng.uniform(-4, 4)])
        b = np.array([*rng.uniform(-300, 300, 2), 120.0, rng.uniform(-4, 4)])
        length = d.length_m(a, b)
        poses = d.sample(a, b, 1.0, length)
        steps = np.hypot(np.diff(poses[:, 0]), np.diff(poses[:, 1]))
        assert steps.max() <= 1.0 + 1e-9
        assert steps.sum() == pytest.approx(length, rel=1e-3)
        turn = np.abs(np.remainder(np.diff(poses[:, 3]) + math.pi, 2 * math.pi) - math.pi)
        step_along = length / (len(poses) - 1)
        assert turn.max() <= step_along / R + 1e-9
        np.testing.assert_allclose(poses[-1, :2], b[:2], atol=1e-6)


def test_pose_at_matches_ompl_interpolate():
    d = DubinsCurves(R)
    a, b = np.array([0.0, 0.0, 100.0, 0.3]), np.array([400.0, -300.0, 130.0, -2.0])
    space, sa, sb = _ompl(a[[0, 1, 3]], b[[0, 1, 3]])
    sc = space.allocState()
    length = d.length_m(a, b)
    for distance in (0.0, 0.3 * length, 0.77 * length, length, 2 * length):
        space.interpolate(sa, sb, min(distance / length, 1.0), sc)
        np.testing.assert_allclose(d.pose_at(a, b, distance, length),
                                   [sc.getX(), sc.getY(), 100 + 30 * min(distance / length, 1.0), sc.getYaw()],
                                   atol=1e-6)


def test_steer_cuts_at_the_distance_and_holds_the_climb():
    """`steer`: the compiled extension step the planner uses, against OMPL's length and its own limits."""
    space = ob.DubinsStateSpace(R, False)
    sa, sb = space.allocState(), space.allocState()
    slope = math.tan(math.radians(8.0))
    rng = np.random.default_rng(5)
    for a, b in _pairs(4):
        a4 = np.array([a[0], a[1], rng.uniform(100, 150), a[2]])
        b4 = np.array([b[0], b[1], rng.uniform(50, 200), b[2]])
        max_m = rng.uniform(0.5, 600.0)
        poses, length = cf.steer(a4, b4, max_m, 10.0, R, slope, 1.0)
        sa.setXY(a[0], a[1])
        sa.setYaw(a[2])
        sb.setXY(b[0], b[1])
        sb.setYaw(b[2])
        full = space.distance(sa, sb)
        assert length == pytest.approx(min(full, max_m), rel=1e-6, abs=1e-9)
        if length < 1.0:
            assert poses.shape == (0, 4)
            continue
        np.testing.assert_allclose(poses[0], [a4[0], a4[1], a4[2], math.remainder(a4[3], 2 * math.pi)], atol=1e-9)
        steps = np.hypot(np.diff(poses[:, 0]), np.diff(poses[:, 1]))
        assert steps.max() <= 10.0 + 1e-6
        assert steps.sum() == pytest.approx(length, rel=1e-3, abs=1e-6)  # chords of the curve
        assert abs(poses[-1, 2] - a4[2]) <= slope * length + 1e-9  # the climb limit
        if length >= full - 1e-9:
            np.testing.assert_allclose(poses[-1, :2], b4[:2], atol=1e-6)
