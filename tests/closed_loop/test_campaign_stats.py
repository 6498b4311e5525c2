"""The campaign's statistics against published values: Wilson intervals, the exact McNemar test, paired differences, curves."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scipy import stats

from tigris_companion.closed_loop.campaign_stats import found_by, mcnemar_exact, mean_curve, paired_difference, wilson_interval


@pytest.mark.parametrize("k, n, lo, hi", [(81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605),
                                          (0, 20, 0.0, 0.1611), (1, 29, 0.0061, 0.1718)])
def test_wilson_interval_matches_newcombe_table(k, n, lo, hi):
    """Newcombe (1998), "Two-sided confidence intervals for the single proportion: comparison of seven
    methods", Statistics in Medicine 17:857-872, Table I, method 3 (score interval without continuity
    correction), to the four decimals printed there."""
    got = wilson_interval(k, n)
    assert got == pytest.approx((lo, hi), abs=5e-5)


def test_wilson_interval_of_no_trials_is_undefined():
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def _pairs(both, only_a, only_b, neither):
    a = [True] * both + [True] * only_a + [False] * only_b + [False] * neither
    b = [True] * both + [False] * only_a + [True] * only_b + [False] * neither
    return np.array(a), np.array(b)


def test_mcnemar_exact_matches_fagerland_example():
    """Fagerland, Lydersen and Laake (2013), "The McNemar test for binary matched-pairs data: mid-p and
    asymptotic are better than exact conditional", BMC Med Res Methodol 13:91: the example with 1 and 7
    discordant pairs has exact conditional p = 0.070 (2 * 9 / 2^8 = 0.0703125)."""
    m = mcnemar_exact(*_pairs(8, 1, 7, 4))
    assert (m.both, m.only_a, m.only_b, m.neither) == (8, 1, 7, 4)
    assert m.p_two_sided == pytest.approx(0.0703125, abs=1e-12)
    assert m.p_a_better == pytest.approx(1 - 1 / 256, abs=1e-12)  # P(X >= 1), X ~ Bin(8, 1/2)


@pytest.mark.parametrize("only_a, only_b", [(12, 3), (3, 12), (5, 5), (20, 0)])
def test_mcnemar_exact_is_the_binomial_tail_on_discordant_pairs(only_a, only_b):
    """Against the definition: p = min(1, 2 P(X <= min(b, c))), X ~ Bin(b + c, 1/2), summed with math.comb."""
    n = only_a + only_b
    tail = sum(math.comb(n, i) for i in range(min(only_a, only_b) + 1)) / 2**n
    greater = sum(math.comb(n, i) for i in range(only_a, n + 1)) / 2**n
    m = mcnemar_exact(*_pairs(30, only_a, only_b, 10))
    assert m.p_two_sided == pytest.approx(min(1.0, 2 * tail), rel=1e-12)
    assert m.p_a_better == pytest.approx(greater, rel=1e-12)


def test_mcnemar_without_discordant_pairs_is_one_and_lengths_must_match():
    assert mcnemar_exact(*_pairs(3, 0, 0, 2)).p_two_sided == 1.0
    with pytest.raises(ValueError, match="differ in length"):
        mcnemar_exact(np.ones(3, bool), np.ones(4, bool))


def test_found_by_counts_trials_found_within_each_distance():
    first = np.array([500.0, np.nan, 1500.0, 1500.0])
    assert found_by(first, np.array([0.0, 499.0, 500.0, 1499.0, 1500.0, 1e9])).tolist() == [0, 0, 0.25, 0.25, 0.75, 0.75]


def test_mean_curve_holds_each_curve_at_its_last_value():
    curves = [(np.array([0.0, 100.0]), np.array([0.0, 0.2])), (np.array([0.0, 100.0, 200.0]), np.array([0.0, 0.1, 0.6]))]
    assert mean_curve(curves, np.array([0.0, 50.0, 100.0, 200.0, 300.0])) == pytest.approx([0.0, 0.075, 0.15, 0.4, 0.4])


def test_paired_difference_is_the_t_interval_of_the_differences_and_the_sign_test():
    # d = 1, 2, 3, 4: mean 2.5, SD 1.2910; t(0.975, 3) = 3.1824, so 2.5 +- 3.1824 * 1.2910 / 2 = [0.446, 4.554].
    d = paired_difference(np.array([1.0, 2.0, 3.0, 4.0]), np.zeros(4))
    assert (d.n, d.mean, d.a_higher, d.b_higher) == (4, 2.5, 4, 0)
    assert (d.low, d.high) == pytest.approx((0.4457, 4.5543), abs=1e-4)
    assert d.p_sign == pytest.approx(2 * 0.5**4)  # 4 of 4 untied pairs
    rng = np.random.default_rng(3)
    a, b = rng.normal(0.6, 0.1, 50), rng.normal(0.58, 0.1, 50)
    ref = stats.ttest_rel(a, b).confidence_interval(0.95)
    got = paired_difference(a, b)
    assert (got.low, got.high) == pytest.approx((ref.low, ref.high), rel=1e-9)


def test_paired_difference_leaves_ties_out_of_the_sign_test_and_needs_equal_lengths():
    d = paired_difference(np.array([1.0, 1.0, 1.0, 0.0]), np.zeros(4))
    assert (d.a_higher, d.b_higher) == (3, 0) and d.p_sign == pytest.approx(0.25)
    assert paired_difference(np.zeros(3), np.zeros(3)).p_sign == 1.0
    with pytest.raises(ValueError, match="differ in length"):
        paired_difference(np.zeros(2), np.zeros(3))
