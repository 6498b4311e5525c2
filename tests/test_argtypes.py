"""argparse types shared by the commands (tigris_companion/argtypes.py)."""

from __future__ import annotations

import argparse

import pytest

from tigris_companion.argtypes import wind_en_m_s


def test_wind_is_two_finite_numbers():
    assert wind_en_m_s("3,-2") == (3.0, -2.0)
    for bad in ("3", "3,2,1", "a,b", "nan,0", "0,inf"):
        with pytest.raises(argparse.ArgumentTypeError, match=repr(bad).replace("(", r"\(")):
            wind_en_m_s(bad)
