"""The information reward of a look at a cell: the paper's equation (3), optimistic measurements.

A cell believed occupied (P(X) >= 0.5) is assumed to be detected, one believed empty is assumed
to be missed (the optimistic measurement assumption); the reward is the entropy drop that
measurement brings, weighted by R_p for assumed detections and R_n for assumed misses:
    R = R_p * (H(X) - H(X|Z))    if P(X) >= 0.5
    R = R_n * (H(X) - H(X|~Z))   otherwise.
Because TPR >= 0.5 the update moves P(X) away from 0.5, so every reward is >= 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tigris_companion.belief.sensor import PROB_FLOOR, SensorModel, entropy_bits, posterior
from tigris_companion.config import RewardConfig
from tigris_companion.jit import njit

CONFIDENCE_THRESHOLD = 0.5


@dataclass(frozen=True)
class RewardWeights:
    positive: float  # R_p
    negative: float  # R_n

    @classmethod
    def from_config(cls, cfg: RewardConfig) -> "RewardWeights":
        return cls(cfg.positive_weight, cfg.negative_weight)

    def to_json(self) -> dict:
        return {"positive": self.positive, "negative": self.negative}


def optimistic_look(p, tpr, weights: RewardWeights, fpr=None) -> tuple[np.ndarray, np.ndarray]:
    """(posterior, reward) of one optimistic measurement of cells with belief p at TPR tpr, FPR fpr (None: 1 - tpr)."""
    p = np.asarray(p, dtype=float)
    expect_target = p >= CONFIDENCE_THRESHOLD
    after = posterior(p, tpr, expect_target, fpr)
    gain = np.maximum(entropy_bits(p) - entropy_bits(after), 0.0)  # >= 0 up to rounding
    return after, np.where(expect_target, weights.positive, weights.negative) * gain


def look_args(sensor: SensorModel, weights: RewardWeights) -> tuple:
    """`look_kernel`'s sensor and weights: (a, b, c, cutoff, table ranges, table TPRs, R_p, R_n, false alarms per frame).

    A logistic sensor has empty tables; a table sensor has NaN a, b, c; the paper's FPR = 1 - TPR a NaN rate.
    """
    nan = float("nan")
    logistic = sensor.a is not None
    return (float(sensor.a) if logistic else nan, float(sensor.b_per_m) if logistic else nan,
            float(sensor.c_m) if logistic else nan, float(sensor.cutoff_m),
            np.array(sensor.table_range_m, dtype=float), np.array(sensor.table_tpr, dtype=float),
            float(weights.positive), float(weights.negative),
            nan if sensor.false_alarms_per_frame is None else float(sensor.false_alarms_per_frame))


@njit
def look_kernel(prior_p, range_m, args):
    """`optimistic_look` with `SensorModel.tpr` fused into one compiled loop: (posteriors, summed reward).

    `args` is `look_args(...)`. The same steps as sensor.tpr, sensor.posterior, sensor.entropy_bits
    and optimistic_look; tests/planning/test_compiled_look.py holds the two equal. With a per-frame
    false-alarm rate, the n cells of one look share FPR = rate / n (sensor.SensorModel.fpr).
    """
    a, b_per_m, c_m, cutoff_m, table_r, table_tpr, positive_weight, negative_weight, false_alarms = args
    table = table_r.shape[0] > 0
    n = prior_p.shape[0]
    paper = np.isnan(false_alarms)
    fp_frame = 0.0 if paper else min(false_alarms / max(n, 1), 0.5)
    after = np.empty(n)
    total = 0.0
    lo, hi = PROB_FLOOR, 1.0 - PROB_FLOOR
    for k in range(n):
        r = range_m[k]
        if r > cutoff_m:
            f = 0.5
        elif table:
            f = np.interp(r, table_r, table_tpr)
        else:
            f = 1.0 / (a + np.exp(b_per_m * (r - c_m)))
        expect_target = prior_p[k] >= CONFIDENCE_THRESHOLD
        p = min(max(prior_p[k], lo), hi)
        fp = 1.0 - f if paper else (fp_frame if r <= cutoff_m else f)
        like = f if expect_target else 1.0 - f
        like_not = fp if expect_target else 1.0 - fp
        q = min(max(like * p / (like * p + like_not * (1.0 - p)), lo), hi)
        after[k] = q
        h_p = -(p * np.log2(p) + (1.0 - p) * np.log2(1.0 - p))
        h_q = -(q * np.log2(q) + (1.0 - q) * np.log2(1.0 - q))
        total += (positive_weight if expect_target else negative_weight) * max(h_p - h_q, 0.0)
    return after, total
