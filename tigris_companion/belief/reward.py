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
from typing import NamedTuple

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


class LookArgs(NamedTuple):
    """`look_kernel`'s sensor and weights. A logistic sensor has empty tables; a table sensor NaN a, b, c."""

    a: float
    b_per_m: float
    c_m: float
    cutoff_m: float
    table_range_m: np.ndarray
    table_tpr: np.ndarray
    positive_weight: float  # R_p
    negative_weight: float  # R_n
    false_alarms_per_frame: float  # NaN: the paper's FPR = 1 - TPR


def look_args(sensor: SensorModel, weights: RewardWeights) -> LookArgs:
    """The `LookArgs` of a sensor model and reward weights."""
    nan = float("nan")
    logistic = sensor.a is not None
    return LookArgs(a=float(sensor.a) if logistic else nan, b_per_m=float(sensor.b_per_m) if logistic else nan,
                    c_m=float(sensor.c_m) if logistic else nan, cutoff_m=float(sensor.cutoff_m),
                    table_range_m=np.array(sensor.table_range_m, dtype=float),
                    table_tpr=np.array(sensor.table_tpr, dtype=float),
                    positive_weight=float(weights.positive), negative_weight=float(weights.negative),
                    false_alarms_per_frame=nan if sensor.false_alarms_per_frame is None
                    else float(sensor.false_alarms_per_frame))


@njit
def look_kernel(prior_p, range_m, args):
    """`optimistic_look` with `SensorModel.tpr` fused into one compiled loop: (posteriors, summed reward).

    `args` is a `LookArgs`. The same steps as the reference, Problem.look (sensor.tpr,
    sensor.posterior, sensor.entropy_bits and optimistic_look); tests/planning/test_compiled_look.py
    holds the two equal. With a per-frame false-alarm rate, the n cells of one look share
    FPR = rate / n (sensor.SensorModel.fpr).
    """
    a, b_per_m, c_m, cutoff_m = args.a, args.b_per_m, args.c_m, args.cutoff_m
    table_r, table_tpr, false_alarms = args.table_range_m, args.table_tpr, args.false_alarms_per_frame
    positive_weight, negative_weight = args.positive_weight, args.negative_weight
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
