"""argparse types shared by the commands: numbers that must be positive, or not negative; a wind vector."""

from __future__ import annotations

import argparse
import math


def _number(kind, text: str):
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text}")
    return value


def positive(kind):
    """`type=positive(float)`: a finite number > 0."""

    def parse(text: str):
        value = _number(kind, text)
        if not value > 0:
            raise argparse.ArgumentTypeError(f"must be positive, got {text}")
        return value

    return parse


def non_negative(kind):
    """`type=non_negative(int)`: a finite number >= 0."""

    def parse(text: str):
        value = _number(kind, text)
        if value < 0:
            raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
        return value

    return parse


def probability(text: str) -> float:
    """A number in [0, 1)."""
    value = _number(float, text)
    if not 0.0 <= value < 1.0:
        raise argparse.ArgumentTypeError(f"must be at least 0 and below 1, got {text}")
    return value


def wind_en_m_s(text: str) -> tuple[float, float]:
    """`type=wind_en_m_s`: "EAST,NORTH", the air's velocity [m/s], both finite."""
    try:
        east, north = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected EAST,NORTH in m/s, got {text!r}") from None
    if not (math.isfinite(east) and math.isfinite(north)):
        raise argparse.ArgumentTypeError(f"wind must be finite, got {text!r}")
    return east, north


def comma_list(choices: tuple[str, ...], what: str = "planner"):
    """`type=comma_list(PLANNERS)`: a comma-separated list of distinct names from `choices`."""

    def parse(text: str) -> tuple[str, ...]:
        names = tuple(p.strip() for p in text.split(",") if p.strip())
        bad = [p for p in names if p not in choices]
        if bad or not names:
            raise argparse.ArgumentTypeError(f"unknown {what}(s) {', '.join(bad) or '(none)'}; choose from {', '.join(choices)}")
        if len(set(names)) != len(names):
            raise argparse.ArgumentTypeError(f"a {what} is listed twice: {text}")
        return names

    return parse
