"""The bench report: table.md laid out as the TIGRIS paper's Table I, and anytime.png like its Figure 4.

Only complete scenarios (every planner of the bench has a row for the seed) are compared, so
every mean is over the same scenarios. The p-value the paper's table calls for is a one-sided
Welch t-test of "TIGRIS's mean reward is greater than the baseline's"; as every planner runs on
the same scenarios, a paired one-sided t-test and the count of scenarios won are given too.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy import stats

from tigris_companion.bench import iros2022

NAMES = {"tigris": "TIGRIS", "rig-tree": "RIG-tree", "lawnmower": "Lawnmower", "survey": "Survey"}
PAPER = {  # the paper's Table I at 5 s, for reference (mean, SD)
    "tigris": {"1-3": (314, 132), "4-6": (423, 99), "7-9": (469, 86), "10-12": (502, 78), "all": (427.53, 126.82)},
    "rig-tree": {"1-3": (235, 121), "4-6": (351, 108), "7-9": (411, 98), "10-12": (452, 91), "all": (362.38, 136.26)},
}


def complete_rows(rows: list[dict], planners: list[str]) -> list[dict]:
    by_seed = defaultdict(dict)
    for r in rows:
        by_seed[r["seed"]][r["planner"]] = r
    seeds = sorted(s for s, got in by_seed.items() if all(p in got for p in planners))
    return [by_seed[s][p] for s in seeds for p in planners]


EVALUATOR_COLUMNS = (("reward_pieces", "piece evaluator (the paper's model: sliding footprint at r_min per piece, "
                                        "plus the piece's end frame)"),
                     ("reward_frames", "frame evaluator (frames at 2 per second of flight, one update each)"))


def _columns(groups) -> list[str]:
    return [f"{lo}-{hi}" for lo, hi in groups] + ["all"]


def _rewards(rows: list[dict], planner: str, column: str, key: str) -> np.ndarray:
    return np.array([r[key] for r in rows if r["planner"] == planner and (column == "all" or r["group"] == column)])


def _mean_sd(x: np.ndarray) -> str:
    if len(x) == 0:
        return "-"
    if len(x) == 1:
        return f"{x[0]:.2f}"
    return f"{np.mean(x):.2f} ± {np.std(x, ddof=1):.2f}"


def _p_value(a: np.ndarray, b: np.ndarray) -> float:
    if len(a) < 2 or len(b) < 2:
        return math.nan
    return float(stats.ttest_ind(a, b, equal_var=False, alternative="greater").pvalue)


def _paired_p_value(a: np.ndarray, b: np.ndarray) -> float:
    if len(a) < 2 or len(a) != len(b) or np.all(a == b):
        return math.nan
    return float(stats.ttest_rel(a, b, alternative="greater").pvalue)


def _fmt_p(p: float) -> str:
    return "-" if math.isnan(p) else (f"{p:.2e}" if p < 1e-3 else f"{p:.4f}")


def table_md(rows: list[dict], planners: list[str], title: str, anytime: list[dict] | None = None,
             groups=iros2022.GROUPS, evaluator: str = "pieces") -> str:
    """Table I under each evaluator, the speed table, and the anytime fractions (under `evaluator`)."""
    rows = complete_rows(rows, planners)
    cols = _columns(groups)
    n_by = {c: len(_rewards(rows, planners[0], c, "seed")) for c in cols} if planners else {}
    out = [f"# {title}", "",
           f"{n_by.get('all', 0)} scenarios, every planner on each; reward mean ± SD under each evaluator "
           "(planning/evaluate.py).", ""]
    for key, label in EVALUATOR_COLUMNS:
        out += _reward_table(rows, planners, cols, n_by, key, label)
    return _rest(out, rows, planners, anytime, evaluator)


def _reward_table(rows, planners, cols, n_by, key, label) -> list[str]:
    out = [f"## Reward under the {label}", "",
           "| planner | " + " | ".join(f"n = {c}" if c != "all" else "overall" for c in cols) + " |",
           "|---|" + "---|" * len(cols),
           "| scenarios | " + " | ".join(str(n_by[c]) for c in cols) + " |"]
    for p in planners:
        out.append(f"| {NAMES.get(p, p)} | " + " | ".join(_mean_sd(_rewards(rows, p, c, key)) for c in cols) + " |")
    if "tigris" in planners:
        for base in (b for b in planners if b != "tigris"):
            diff, pct, pv, paired, wins = [], [], [], [], []
            for c in cols:
                a, b = _rewards(rows, "tigris", c, key), _rewards(rows, base, c, key)  # aligned by seed
                if len(a) and len(b):
                    d = float(np.mean(a) - np.mean(b))
                    diff.append(f"{d:.2f}")
                    pct.append(f"{100 * d / np.mean(b):.1f} %" if np.mean(b) > 0 else "-")
                    wins.append(f"{int(np.sum(a > b))} / {len(a)}")
                else:
                    diff.append("-")
                    pct.append("-")
                    wins.append("-")
                pv.append(_fmt_p(_p_value(a, b)))
                paired.append(_fmt_p(_paired_p_value(a, b)))
            name = NAMES.get(base, base)
            out += [f"| difference vs {name} | " + " | ".join(diff) + " |",
                    f"| percent difference vs {name} | " + " | ".join(pct) + " |",
                    f"| p (one-sided Welch t, TIGRIS > {name}) | " + " | ".join(pv) + " |",
                    "| p (one-sided paired t on the same scenarios) | " + " | ".join(paired) + " |",
                    f"| scenarios where TIGRIS > {name} | " + " | ".join(wins) + " |"]
    return out + [""]


def _rest(out: list[str], rows, planners, anytime, evaluator) -> str:
    out += ["", "The paper's Table I at 5 s, for reference: "
            + "; ".join(f"{NAMES[p]} " + ", ".join(f"{c}: {m} ± {s}" for c, (m, s) in PAPER[p].items()) for p in PAPER), ""]
    out += ["## Speed and memory (mean over trials)", "",
            "| planner | iterations | tree size | iterations/s | nodes/s | planning time [s] | wall time [s] | CPU time [s] | peak memory [MB] (max) |",
            "|---|---|---|---|---|---|---|---|---|"]
    for p in planners:
        mine = [r for r in rows if r["planner"] == p]
        if not mine:
            continue

        def mean(key):
            v = np.array([r[key] for r in mine], dtype=float)
            v = v[np.isfinite(v)]
            return f"{np.mean(v):.1f}" if len(v) else "-"

        peak = max(r["peak_memory_mb"] for r in mine)
        out.append(f"| {NAMES.get(p, p)} | {mean('iterations')} | {mean('tree_size')} | {mean('iterations_per_s')} | "
                   f"{mean('nodes_per_s')} | {mean('planning_time_s')} | {mean('wall_time_s')} | {mean('cpu_time_s')} | {peak:.0f} |")
    if anytime:
        out += _anytime_section(anytime, rows, planners, evaluator)
    return "\n".join(out) + "\n"


def anytime_means(anytime: list[dict], rows: list[dict], planners: list[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per planner: (checkpoints, mean best reward there) over the complete scenarios."""
    seeds = {r["seed"] for r in rows}
    out = {}
    for p in planners:
        by_at = defaultdict(list)
        for a in anytime:
            if a["planner"] == p and a["seed"] in seeds:
                by_at[a["at"]].append(a["reward"])
        if by_at:
            at = np.array(sorted(by_at))
            out[p] = (at, np.array([np.mean(by_at[t]) for t in at]))
    return out


def _anytime_section(anytime, rows, planners, evaluator) -> list[str]:
    means = anytime_means(anytime, rows, planners)
    if not means:
        return []
    out = ["", f"## Anytime: mean best reward ({evaluator} evaluator) at a checkpoint, as a fraction of the final mean", "",
           "| planner | " + " | ".join(["checkpoint", "mean reward", "fraction of final"]) + " |", "|---|---|---|---|"]
    for p, (at, mean) in means.items():
        final = mean[-1]
        for t in sorted({float(at[len(at) // 8]), float(at[len(at) // 4]), float(at[len(at) // 2]), 5.0, float(at[-1])}):
            k = np.flatnonzero(np.isclose(at, t))
            if len(k) and final > 0:
                out.append(f"| {NAMES.get(p, p)} | {t:g} | {mean[k[0]]:.2f} | {100 * mean[k[0]] / final:.1f} % |")
    return out


def anytime_png(path: Path, anytime: list[dict], rows: list[dict], planners: list[str], unit: str, title: str) -> None:
    """Mean best reward over planning time per planner, with TIGRIS's percent lead over RIG-tree."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = complete_rows(rows, planners)
    means = anytime_means(anytime, rows, planners)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for p, (at, mean) in means.items():
        ax.plot(at, mean, label=NAMES.get(p, p), lw=2 if p == "tigris" else 1.5)
    ax.set_xlabel("planning time [s]" if unit == "s" else "iterations")
    ax.set_ylabel("mean best reward (common evaluator)")
    ax.grid(alpha=0.3)
    if "tigris" in means and "rig-tree" in means:
        (at_t, m_t), (at_r, m_r) = means["tigris"], means["rig-tree"]
        if len(at_t) == len(at_r) and np.allclose(at_t, at_r):
            ax2 = ax.twinx()
            with np.errstate(divide="ignore", invalid="ignore"):
                pct = np.where(m_r > 0, 100 * (m_t - m_r) / m_r, np.nan)
            ax2.plot(at_t, pct, "k--", lw=1, label="TIGRIS vs RIG-tree [%]")
            ax2.set_ylabel("percent difference TIGRIS vs RIG-tree [%]")
            ax2.legend(loc="lower right", fontsize=8)
    ax.legend(loc="upper left", fontsize=8)
    n = len({r["seed"] for r in rows})
    ax.set_title(f"{title} ({n} scenarios)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
