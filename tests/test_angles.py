"""Angle wrapping (tigris_companion/angles.py): one function per range."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from tigris_companion.angles import wrap_2pi, wrap_pi

ANGLES = st.floats(-1e4, 1e4, allow_nan=False)


def test_range_ends():
    assert wrap_pi(math.pi) == -math.pi and wrap_pi(-math.pi) == -math.pi and wrap_pi(0.0) == 0.0
    assert wrap_2pi(2 * math.pi) == 0.0 and wrap_2pi(-math.pi / 2) == 1.5 * math.pi
    assert np.allclose(wrap_pi(np.array([3 * math.pi / 2, -3 * math.pi / 2])), [-math.pi / 2, math.pi / 2])


@given(ANGLES)
def test_each_stays_in_its_range_and_keeps_the_direction(a):
    for wrapped, lo, hi in ((wrap_pi(a), -math.pi, math.pi), (wrap_2pi(a), 0.0, 2 * math.pi)):
        assert lo <= wrapped < hi
        assert math.isclose(math.cos(wrapped), math.cos(a), abs_tol=1e-9)
        assert math.isclose(math.sin(wrapped), math.sin(a), abs_tol=1e-9)
