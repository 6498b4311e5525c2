"""The camera's detection model and the Bayes update it implies (pure numpy).

The paper's equation (1): the true-positive rate at range r is
    f(r) = 1 / (a + exp(b (r - c)))   for r <= beta,   0.5 beyond,
and the false-positive rate is 1 - f(r) (`false_positive: paper`). Beyond the cutoff beta a
frame says nothing. A table model interpolates TPR linearly in range instead.

The detector form (`false_positive: per_frame`): a frame brings a Poisson number of false
detections, `false_alarms_per_frame` on average, at uniform points of the footprint, so each of
the n cells the frame covers holds one with probability q = rate / n (at most 0.5), whatever
its range; beyond the cutoff FPR = TPR (the frame says nothing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tigris_companion.config import LogisticSensor, TableSensor

PROB_FLOOR = 1e-9  # beliefs are kept in [PROB_FLOOR, 1 - PROB_FLOOR] so entropy stays finite


@dataclass(frozen=True)
class SensorModel:
    """TPR(range) of the camera's detector, and its false positives (paper: FPR = 1 - TPR; per_frame)."""

    cutoff_m: float
    false_alarms_per_frame: float | None = None  # None: the paper's FPR = 1 - TPR
    a: float | None = None
    b_per_m: float | None = None
    c_m: float | None = None
    table_range_m: tuple[float, ...] = ()
    table_tpr: tuple[float, ...] = ()

    @classmethod
    def from_config(cls, cfg: LogisticSensor | TableSensor) -> "SensorModel":
        rate = cfg.false_alarms_per_frame if cfg.false_positive == "per_frame" else None
        if isinstance(cfg, LogisticSensor):
            return cls(cutoff_m=cfg.cutoff_m, false_alarms_per_frame=rate, a=cfg.a, b_per_m=cfg.b_per_m, c_m=cfg.c_m)
        return cls(cutoff_m=cfg.cutoff_m, false_alarms_per_frame=rate, table_range_m=tuple(cfg.range_m),
                   table_tpr=tuple(cfg.tpr))

    def tpr(self, range_m) -> np.ndarray:
        """True-positive rate at slant range `range_m` [m]; 0.5 beyond the cutoff."""
        r = np.asarray(range_m, dtype=float)
        if self.a is not None:
            f = 1.0 / (self.a + np.exp(self.b_per_m * (r - self.c_m)))
        else:
            f = np.interp(r, self.table_range_m, self.table_tpr)
        return np.where(r <= self.cutoff_m, f, 0.5)

    def fpr(self, range_m, cells_in_view: int) -> np.ndarray:
        """False-positive rate per cell at slant range `range_m` [m] in a frame covering `cells_in_view` cells."""
        f = self.tpr(range_m)
        if self.false_alarms_per_frame is None:
            return 1.0 - f
        q = min(self.false_alarms_per_frame / max(int(cells_in_view), 1), 0.5)
        return np.where(np.asarray(range_m, dtype=float) <= self.cutoff_m, q, f)

    def best_range_m(self, min_range_m: float) -> float:
        """The range in [min_range_m, cutoff] with the highest TPR (the paper's optimal range)."""
        r = np.linspace(min_range_m, max(min_range_m, self.cutoff_m), 512)
        return float(r[int(np.argmax(self.tpr(r)))])


def clip_prob(p):
    return np.clip(p, PROB_FLOOR, 1.0 - PROB_FLOOR)


def posterior(p, tpr, detected, fpr=None) -> np.ndarray:
    """Bayes update of P(target in cell) after one frame [-].

    detected: P(X|Z) = f p / (f p + q (1-p)); not detected: P(X|~Z) = (1-f) p / ((1-f) p + (1-q) (1-p)),
    with f the TPR at the cell's range and q the FPR (None: the paper's q = 1 - f).
    """
    p = clip_prob(np.asarray(p, dtype=float))  # a certain belief would make 0/0 against a perfect sensor
    f = np.asarray(tpr, dtype=float)
    q = 1.0 - f if fpr is None else np.asarray(fpr, dtype=float)
    like = np.where(detected, f, 1.0 - f)  # P(measurement | target)
    like_not = np.where(detected, q, 1.0 - q)  # P(measurement | no target)
    return clip_prob(like * p / (like * p + like_not * (1.0 - p)))


def log_likelihood_ratio(tpr, detected, fpr) -> np.ndarray:
    """log P(z | target) - log P(z | no target) of one frame's measurement z per cell: `posterior`'s update
    in log-odds (BeliefGrid.fold). Likelihoods are kept above 1e-300 so that a perfect sensor's 0 is finite."""
    f = np.asarray(tpr, dtype=float)
    q = np.asarray(fpr, dtype=float)
    like = np.maximum(np.where(detected, f, 1.0 - f), 1e-300)
    like_not = np.maximum(np.where(detected, q, 1.0 - q), 1e-300)
    return np.log(like) - np.log(like_not)


def entropy_bits(p) -> np.ndarray:
    """Shannon entropy of a Bernoulli belief [bit]."""
    p = clip_prob(np.asarray(p, dtype=float))
    return -(p * np.log2(p) + (1.0 - p) * np.log2(1.0 - p))
