"""What a look at a cell is worth to the tree: the paper's information reward, or the chance of a find.

`objective: entropy` (the default), the paper's equation (3), optimistic measurements. A cell believed occupied (P(X) >= 0.5) is assumed to be detected, one believed empty is assumed
to be missed (the optimistic measurement assumption); the reward is the entropy drop that
measurement brings, weighted by R_p for assumed detections and R_n for assumed misses:
    R = R_p * (H(X) - H(X|Z))    if P(X) >= 0.5
    R = R_n * (H(X) - H(X|~Z))   otherwise.
Because TPR >= 0.5 the update moves P(X) away from 0.5, so every reward is >= 0.

`objective: find_probability`, search theory's probability of success: the expected number of
targets the path confirms, sum over cells of P(target) x P(confirmed | target, the path's looks).
The service confirms a cell when its belief reaches `confirm_threshold`; from the belief p the
plan starts with, that takes k detections at range r, the least k with
    logit(p) + k ln(TPR(r) / FPR(r)) >= logit(confirm_threshold),
and a look (the pass of frames over the cell that the tree's one update at r_min stands for)
confirms when the detector fires on those k: P = TPR(r)^k. Looks are independent, so what the
tree keeps per cell along a path is the unfound mass v = P(target) x P(not yet confirmed | target),
v = p before any look; a look gains v P and leaves v (1 - P). A cell already at the threshold (the
service has it confirmed) gains nothing; one with a detection (k = 1) is worth its belief times TPR,
so a second, closer look at it outweighs a first look at a prior cell.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from tigris_companion.belief.sensor import PROB_FLOOR, SensorModel, entropy_bits, posterior
from tigris_companion.config import RewardConfig
from tigris_companion.jit import njit

CONFIDENCE_THRESHOLD = 0.5
OBJECTIVES = ("entropy", "find_probability")
DEFAULT_CONFIRM_THRESHOLD = 0.9  # the service's observations.confirm_threshold unless set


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


def confirm_chance(prior_p, tpr, fpr, confirm_threshold: float) -> np.ndarray:
    """P(one look confirms | target) for cells the plan starts at belief `prior_p` (module docstring)."""
    p = np.clip(np.asarray(prior_p, dtype=float), PROB_FLOOR, 1.0 - PROB_FLOOR)
    f = np.asarray(tpr, dtype=float)
    q = 1.0 - f if fpr is None else np.asarray(fpr, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        step = np.log(f / q)  # log-odds a detection adds
        need = np.log(confirm_threshold / (1.0 - confirm_threshold)) - np.log(p / (1.0 - p))
        k = np.maximum(np.ceil(need / step), 1.0)
        chance = f**k
    return np.where((need > 0) & (step > 0), chance, 0.0)


def find_look(values, prior_p, tpr, fpr, confirm_threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """(unfound mass after, gain) of one look at cells holding unfound mass `values` (module docstring)."""
    v = np.asarray(values, dtype=float)
    chance = confirm_chance(prior_p, tpr, fpr, confirm_threshold)
    return v * (1.0 - chance), v * chance


class LookArgs(NamedTuple):
    """The compiled look's objective, sensor and weights. A logistic sensor has empty tables; a table sensor NaN a, b, c."""

    a: float
    b_per_m: float
    c_m: float
    cutoff_m: float
    table_range_m: np.ndarray
    table_tpr: np.ndarray
    positive_weight: float  # R_p
    negative_weight: float  # R_n
    false_alarms_per_frame: float  # NaN: the paper's FPR = 1 - TPR
    find: bool  # objective find_probability (else entropy)
    confirm_logit: float  # logit(confirm_threshold)


def look_args(sensor: SensorModel, weights: RewardWeights, objective: str = "entropy",
              confirm_threshold: float = DEFAULT_CONFIRM_THRESHOLD) -> LookArgs:
    """The `LookArgs` of a sensor model, reward weights, an objective (OBJECTIVES) and the confirmation threshold."""
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown reward objective {objective!r}; choose one of {', '.join(OBJECTIVES)}")
    nan = float("nan")
    logistic = sensor.a is not None
    return LookArgs(a=float(sensor.a) if logistic else nan, b_per_m=float(sensor.b_per_m) if logistic else nan,
                    c_m=float(sensor.c_m) if logistic else nan, cutoff_m=float(sensor.cutoff_m),
                    table_range_m=np.array(sensor.table_range_m, dtype=float),
                    table_tpr=np.array(sensor.table_tpr, dtype=float),
                    positive_weight=float(weights.positive), negative_weight=float(weights.negative),
                    false_alarms_per_frame=nan if sensor.false_alarms_per_frame is None
                    else float(sensor.false_alarms_per_frame),
                    find=objective == "find_probability",
                    confirm_logit=float(np.log(confirm_threshold / (1.0 - confirm_threshold))))


@njit
def _look_sensor(args, n):
    """(a table sensor, the paper's FPR, the per-cell FPR of a look at n cells under a per-frame rate)."""
    paper = np.isnan(args.false_alarms_per_frame)
    return args.table_range_m.shape[0] > 0, paper, 0.0 if paper else min(args.false_alarms_per_frame / max(n, 1), 0.5)


@njit
def _tpr_fpr(r, table, args, fp_frame, paper):
    """(TPR, FPR) at range r: `SensorModel.tpr` and `.fpr` with the frame's per-cell false-alarm rate."""
    if r > args.cutoff_m:
        f = 0.5
    elif table:
        f = np.interp(r, args.table_range_m, args.table_tpr)
    else:
        f = 1.0 / (args.a + np.exp(args.b_per_m * (r - args.c_m)))
    fp = 1.0 - f if paper else (fp_frame if r <= args.cutoff_m else f)
    return f, fp


@njit
def look_kernel(prior_p, range_m, args):
    """`optimistic_look` with `SensorModel.tpr` fused into one compiled loop: (posteriors, summed reward).

    `args` is a `LookArgs`. The same steps as the reference, Problem.look (sensor.tpr,
    sensor.posterior, sensor.entropy_bits and optimistic_look); tests/planning/test_compiled_look.py
    holds the two equal. With a per-frame false-alarm rate, the n cells of one look share
    FPR = rate / n (sensor.SensorModel.fpr).
    """
    # TPR and FPR inline, from locals: through _tpr_fpr this loop (the planner's hottest) ran 20 % slower
    # (2.4 against 2.0 us a look of 60 cells, measured), inlined or not
    a, b_per_m, c_m, cutoff_m = args.a, args.b_per_m, args.c_m, args.cutoff_m
    table_r, table_tpr = args.table_range_m, args.table_tpr
    positive_weight, negative_weight = args.positive_weight, args.negative_weight
    n = prior_p.shape[0]
    table, paper, fp_frame = _look_sensor(args, n)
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
        fp = 1.0 - f if paper else (fp_frame if r <= cutoff_m else f)
        expect_target = prior_p[k] >= CONFIDENCE_THRESHOLD
        p = min(max(prior_p[k], lo), hi)
        like = f if expect_target else 1.0 - f
        like_not = fp if expect_target else 1.0 - fp
        q = min(max(like * p / (like * p + like_not * (1.0 - p)), lo), hi)
        after[k] = q
        h_p = -(p * np.log2(p) + (1.0 - p) * np.log2(1.0 - p))
        h_q = -(q * np.log2(q) + (1.0 - q) * np.log2(1.0 - q))
        total += (positive_weight if expect_target else negative_weight) * max(h_p - h_q, 0.0)
    return after, total


@njit
def find_kernel(values, prior_p, range_m, args):
    """`find_look` compiled: (unfound mass after, summed gain) of one look; `prior_p` the plan's starting beliefs.

    tests/planning/test_compiled_look.py holds it equal to the reference (Problem.look).
    """
    n = values.shape[0]
    table, paper, fp_frame = _look_sensor(args, n)
    after = np.empty(n)
    total = 0.0
    for k in range(n):
        f, fp = _tpr_fpr(range_m[k], table, args, fp_frame, paper)
        p = min(max(prior_p[k], PROB_FLOOR), 1.0 - PROB_FLOOR)
        need = args.confirm_logit - np.log(p / (1.0 - p))
        chance = 0.0
        if need > 0 and f > fp:
            chance = f ** max(np.ceil(need / np.log(f / fp)), 1.0)
        after[k] = values[k] * (1.0 - chance)
        total += values[k] * chance
    return after, total


@njit
def path_look(values, cells, prior, range_m, args):
    """One look at `cells` holding `values` along a path, by the objective: (values after, summed reward).

    Entropy: `values` are beliefs (`look_kernel`). Find probability: unfound masses, with the
    plan's starting beliefs `prior` (the whole grid) setting each cell's detections to confirm.
    """
    if args.find:
        p0 = np.empty(cells.shape[0])
        for k in range(cells.shape[0]):
            p0[k] = prior[cells[k]]
        return find_kernel(values, p0, range_m, args)
    return look_kernel(values, range_m, args)
