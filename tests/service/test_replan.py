"""Replanning geometry and triggers (pure)."""

from __future__ import annotations

import numpy as np
import pytest

from tigris_companion.service.replan import PathProgress, ReplanPolicy, join_paths, lookahead_m


def _line(n=101, step=10.0):
    x = np.arange(n) * step
    return np.column_stack([x, np.zeros(n), np.full(n, 100.0), np.zeros(n)])


def test_progress_moves_forward_and_never_back():
    p = PathProgress(_line())
    assert p.update(203.0, 5.0) == 20
    assert p.update(100.0, 0.0) == 20  # behind: stays
    assert p.ahead(55.0) == 26 and p.remaining_m() == pytest.approx(800.0)


def test_progress_ignores_a_crossing_far_ahead():
    """A path that comes back over itself: progress follows the leg being flown."""
    out = _line(51)
    back = out[::-1].copy()
    back[:, 1] = 20.0
    back[:, 3] = np.pi
    p = PathProgress(np.vstack([out, back]))
    assert p.update(100.0, 15.0) == 10  # near both legs; the first leg is within the window


def test_lookahead_scales_with_vehicle_rate():
    assert lookahead_m(20.0, 5.0, 1.0, 1.0, margin_s=0.0) == pytest.approx(120.0)
    assert lookahead_m(20.0, 5.0, 1.0, 10.0, margin_s=0.0) == pytest.approx(1200.0)


def test_policy_reasons():
    policy = ReplanPolicy(period_s=60.0, on_detection=True, entropy_drop_bits=50.0)
    assert policy.due(since_last_s=10, detections_since=0, entropy_drop_bits=5) is None
    assert "likely target" in policy.due(since_last_s=10, detections_since=2, entropy_drop_bits=5)
    assert "entropy" in policy.due(since_last_s=10, detections_since=0, entropy_drop_bits=60)
    assert "since the last plan" in policy.due(since_last_s=61, detections_since=0, entropy_drop_bits=0)
    assert ReplanPolicy(0.0, False, 0.0).due(since_last_s=1e9, detections_since=9, entropy_drop_bits=1e9) is None
    windy = ReplanPolicy(0.0, False, 0.0, wind_change_m_s=3.0)
    assert windy.due(since_last_s=1, detections_since=0, entropy_drop_bits=0, wind_change_m_s=2.9) is None
    assert "wind changed by 3.5" in windy.due(since_last_s=1, detections_since=0, entropy_drop_bits=0,
                                              wind_change_m_s=3.5)


def test_join_paths_shares_the_junction_pose():
    a, b = _line(5), _line(5) + [40.0, 0, 0, 0]
    joined = join_paths(a, b)
    assert len(joined) == 9 and np.array_equal(joined[4], a[-1])


def test_progress_does_not_skip_a_loop_when_the_advance_is_bounded():
    """A path that loops: its end comes back within 20 m of a point 300 m back along it."""
    ang = np.linspace(0, 2 * np.pi, 63)
    loop = np.column_stack([100 + 50 * np.sin(ang), 50 * (1 - np.cos(ang)), np.full(63, 100.0), ang])
    line_in = _line(11)  # 0..100 m east
    line_out = _line(11) + [100.0, 0, 0, 0]
    path = np.vstack([line_in, loop[1:], line_out[1:]])
    unbounded = PathProgress(path)
    assert unbounded.s_m[unbounded.update(110.0, 0.0)] > 400  # jumped over the loop
    bounded = PathProgress(path)
    assert 100 < bounded.s_m[bounded.update(110.0, 0.0, max_advance_m=120.0)] < 125  # just into the loop
