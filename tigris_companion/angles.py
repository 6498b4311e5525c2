"""Angle wrapping, one function per range [rad] (pure; floats or numpy arrays).

The compiled Dubins kernels (planning/dubins_closed_form.py) keep their own numba copies: numba
code cannot call these, and their ranges are held to OMPL's by tests/planning/test_dubins_closed_form.py.
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap_pi(angle_rad):
    """`angle_rad` wrapped to [-pi, pi) [rad] (OMPL's SO2 range; -pi, never +pi)."""
    return wrap_2pi(angle_rad + math.pi) - math.pi


def wrap_2pi(angle_rad):
    """`angle_rad` wrapped to [0, 2 pi) [rad] (a compass heading's range; ArduPilot's wrap_2PI)."""
    wrapped = angle_rad % TWO_PI  # a tiny negative angle rounds up to 2 pi itself
    if isinstance(wrapped, np.ndarray):
        return np.where(wrapped < TWO_PI, wrapped, 0.0)
    return wrapped if wrapped < TWO_PI else 0.0
