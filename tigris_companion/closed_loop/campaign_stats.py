"""The campaign's statistics: a proportion's Wilson interval, the exact McNemar test, paired differences, P(found) by distance (pure)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (no continuity correction); NaNs when n = 0."""
    if n == 0:
        return math.nan, math.nan
    ci = stats.binomtest(int(successes), int(n)).proportion_ci(confidence, method="wilson")
    return float(ci.low), float(ci.high)


@dataclass(frozen=True)
class McNemar:
    """Paired outcomes of planners A and B on the same trials, and the exact test on the discordant pairs."""

    both: int
    only_a: int  # A found, B did not
    only_b: int
    neither: int
    p_two_sided: float  # exact binomial test of only_a ~ Binomial(only_a + only_b, 1/2)
    p_a_better: float  # one-sided: A finds more often than B


def mcnemar_exact(found_a: np.ndarray, found_b: np.ndarray) -> McNemar:
    """McNemar's test on paired booleans, exact (conditional on the discordant count); p = 1 without discordance."""
    a, b = np.asarray(found_a, dtype=bool), np.asarray(found_b, dtype=bool)
    if a.shape != b.shape:
        raise ValueError(f"paired outcomes differ in length: {a.shape} and {b.shape}")
    only_a, only_b = int(np.sum(a & ~b)), int(np.sum(~a & b))
    discordant = only_a + only_b
    if discordant == 0:
        p2 = p1 = 1.0
    else:
        p2 = float(stats.binomtest(only_a, discordant, 0.5, alternative="two-sided").pvalue)
        p1 = float(stats.binomtest(only_a, discordant, 0.5, alternative="greater").pvalue)
    return McNemar(int(np.sum(a & b)), only_a, only_b, int(np.sum(~a & ~b)), p2, p1)


def found_by(first_found_m: np.ndarray, at_m: np.ndarray) -> np.ndarray:
    """Fraction of trials found within each distance `at_m` [m]; a trial never found holds NaN."""
    first = np.asarray(first_found_m, dtype=float)
    if first.size == 0:
        return np.full(np.shape(at_m), math.nan)
    hit = np.where(np.isnan(first), np.inf, first)
    return np.mean(hit[None, :] <= np.asarray(at_m, dtype=float)[:, None], axis=1)


def mean_curve(curves: list[tuple[np.ndarray, np.ndarray]], at_m: np.ndarray) -> np.ndarray:
    """Mean over trials of non-decreasing curves (x [m], y), each held at its last value past its end."""
    if not curves:
        return np.full(np.shape(at_m), math.nan)
    return np.mean([np.interp(at_m, x, y, left=0.0, right=y[-1]) for x, y in curves], axis=0)


@dataclass(frozen=True)
class PairedDifference:
    """A - B on the same trials: the mean with its t interval, how often each was higher, the sign test."""

    n: int
    mean: float
    low: float  # the mean's confidence interval (Student's t on the paired differences)
    high: float
    a_higher: int
    b_higher: int  # ties count in neither
    p_sign: float  # exact two-sided sign test on the untied pairs


def paired_difference(a: np.ndarray, b: np.ndarray, confidence: float = 0.95) -> PairedDifference:
    """The paired difference of a continuous figure (prior mass seen, entropy reduction) of planners A and B."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"paired figures differ in length: {a.shape} and {b.shape}")
    d = a - b
    n = d.size
    mean = float(d.mean()) if n else math.nan
    if n > 1:
        half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * d.std(ddof=1) / math.sqrt(n))
    else:
        half = math.nan
    up, down = int(np.sum(d > 0)), int(np.sum(d < 0))
    p = float(stats.binomtest(up, up + down, 0.5).pvalue) if up + down else 1.0
    return PairedDifference(n, mean, mean - half, mean + half, up, down, p)
