"""The campaign report: table.md (P(found) with Wilson intervals, paired McNemar tests) and found.png.

Only complete trials (every planner of the campaign has flown the seed) are compared, so every
figure is over the same hidden targets. A flight *found* the target when it confirmed at least one
true target (a confirmation within 100 m of one); P(found) is at the budget, the whole flight.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from tigris_companion.bench.report import complete_rows
from tigris_companion.closed_loop.campaign_stats import found_by, mcnemar_exact, mean_curve, paired_difference, wilson_interval
from tigris_companion.closed_loop.campaign_store import load_mass_seen, load_trials
from tigris_companion.service.settings import ObservationSettings
from tigris_companion.planning.planners import FIND, FLAT, ONCE

NAMES = {"tigris": "TIGRIS", "rig-tree": "RIG-tree", "lawnmower": "Lawnmower", "survey": "Survey"}
REFERENCE = "tigris"  # the planner every other is tested against
CONFIRM_P = ObservationSettings().confirm_threshold  # the lock-step flights' confirmation threshold


def reference_of(planners: list[str]) -> str:
    """The arm every other is tested against: a team's shared arm (NAME@N:shared) if there is one, else TIGRIS."""
    return next((p for p in planners if p.endswith(":shared")), REFERENCE)


def _name(arm: str) -> str:
    """A planner's name, "NAME once" for an arm NAME-once, "NAME (find probability)" for NAME+find, "NAME
    (terrain off)" for NAME+flat (planners.ARMS), "NAME x2 shared" for a team arm NAME@2:shared."""
    planner, sep, team = arm.partition("@")
    if sep:
        n, _, coordination = team.partition(":")
        return f"{_name(planner)} x{n} {coordination}"
    if arm.endswith(FIND):
        return f"{_name(arm.removesuffix(FIND))} (find probability)"
    if arm.endswith(FLAT):
        return f"{_name(arm.removesuffix(FLAT))} (terrain off)"
    planner = arm.removesuffix(ONCE)
    return f"{_name(planner)} once" if planner != arm else NAMES.get(arm, arm)


def _fmt_p(p: float) -> str:
    return f"{p:.2e}" if p < 1e-3 else f"{p:.4f}"


def _median(x: np.ndarray, fmt: str = "{:.0f}") -> str:
    x = x[np.isfinite(x)]
    return f"{fmt.format(np.median(x))} (n = {len(x)})" if len(x) else "-"


def _least(x: np.ndarray) -> str:
    """The lowest of a column, '-' where no flight had terrain."""
    x = x[np.isfinite(x)]
    return f"{np.min(x):.0f}" if len(x) else "-"


def _column(rows: list[dict], planner: str, key: str) -> np.ndarray:
    return np.array([r[key] for r in rows if r["planner"] == planner], dtype=float)


def table_md(rows: list[dict], planners: list[str], title: str) -> str:
    rows = complete_rows(rows, planners)
    n = len(_column(rows, planners[0], "seed")) if planners else 0
    out = [f"# {title}", "",
           f"{n} paired trials: every planner flew each seed, with the same hidden targets drawn from the prior. "
           "Found: at least one true target confirmed (P >= confirm_threshold, within 100 m of a target) "
           "within the budget. Prior mass seen: the share of the prior in cells the camera footprint covered "
           "within the sensor cutoff along the flown track, the ceiling of P(found).", "",
           "| planner | P(found at budget) [95 % Wilson] | found | median distance to find [m] | "
           "median time to find [s] | false confirmations / flight | mean prior mass seen | "
           "entropy reduction [bit] | replans | uploads | CPU [s] / flight | crashes | least height above the DEM [m] |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in planners:
        found = _column(rows, p, "found")
        if not len(found):
            continue
        k = int(found.sum())
        lo, hi = wilson_interval(k, len(found))
        out.append(f"| {_name(p)} | {k / len(found):.3f} [{lo:.3f}, {hi:.3f}] | {k} / {len(found)} | "
                   f"{_median(_column(rows, p, 'first_true_flown_m'))} | {_median(_column(rows, p, 'first_true_t_s'))} | "
                   f"{np.mean(_column(rows, p, 'false_confirmations')):.3f} | {np.mean(_column(rows, p, 'prior_mass_seen')):.3f} | "
                   f"{np.mean(_column(rows, p, 'entropy_reduction_bits')):.1f} | {np.mean(_column(rows, p, 'replans')):.1f} | "
                   f"{np.mean(_column(rows, p, 'uploads')):.1f} | {np.mean(_column(rows, p, 'cpu_s')):.1f} | "
                   f"{int(np.sum(_column(rows, p, 'crashed')))} | {_least(_column(rows, p, 'lowest_agl_m'))} |")
    out += _funnel(rows, planners)
    reference = reference_of(planners)
    if reference in planners and len(planners) > 1:
        ref = _name(reference)
        out += ["", f"## Paired: {ref} against each baseline (exact McNemar test on the discordant trials)", "",
                f"| baseline | both found | only {ref} | only the baseline | neither | P(found) ratio {ref} / baseline | "
                f"p (two-sided) | p (one-sided, {ref} finds more) |",
                "|---|---|---|---|---|---|---|---|"]
        a = _column(rows, reference, "found")
        for base in (b for b in planners if b != reference):
            b = _column(rows, base, "found")
            m = mcnemar_exact(a, b)
            ratio = f"{a.sum() / b.sum():.2f}" if b.sum() > 0 else "-"
            out.append(f"| {_name(base)} | {m.both} | {m.only_a} | {m.only_b} | {m.neither} | {ratio} | "
                       f"{_fmt_p(m.p_two_sided)} | {_fmt_p(m.p_a_better)} |")
        out += _paired_figures(rows, planners)
    return "\n".join(out) + "\n"


def _funnel(rows: list[dict], planners: list[str]) -> list[str]:
    """Where each trial's target was lost: in view -> detected -> its belief at the confirmation threshold -> found."""
    out = ["", "## The funnel: where the targets were lost", "",
           "Shares of the trials. In view: a target in the camera's footprint within the sensor cutoff at "
           "least once (the SITL's truth). Detected: at least one true detection. Confirmable: a cell within "
           "100 m of it reached the confirmation threshold. Found: confirmed within the budget.", "",
           "| planner | in view | detected | confirmable | found | found / in view | median frames in view "
           "| median closest range [m] | median true detections | median highest belief near it "
           "| first detection to confirmation, median / 90th percentile [s] |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in planners:
        frames, found = _column(rows, p, "in_view_frames"), _column(rows, p, "found")
        if not len(frames):
            continue
        seen = frames > 0
        detections, belief = _column(rows, p, "true_detections"), _column(rows, p, "max_posterior")
        share = lambda mask: f"{np.mean(mask):.3f}"  # noqa: E731
        out.append(f"| {_name(p)} | {share(seen)} | {share(detections > 0)} | {share(belief >= CONFIRM_P)} "
                   f"| {share(found > 0)} | {found[seen].sum() / max(seen.sum(), 1):.3f} "
                   f"| {_median(frames[seen])} | {_median(_column(rows, p, 'closest_range_m'))} "
                   f"| {_median(detections[seen])} | {_median(belief[seen], '{:.3f}')} | {_to_confirm(rows, p)} |")
    return out


def _to_confirm(rows: list[dict], planner: str) -> str:
    """Median and 90th percentile of the time from a target's first true detection to its confirmation."""
    waited = _column(rows, planner, "first_true_t_s") - _column(rows, planner, "first_detection_t_s")
    waited = waited[np.isfinite(waited)]
    if not len(waited):
        return "-"
    return f"{np.median(waited):.0f} / {np.quantile(waited, 0.9):.0f} (n = {len(waited)})"


PAIRED_FIGURES = (("prior_mass_seen", "prior mass seen", "{:+.4f}"), ("entropy_reduction_bits", "entropy reduction [bit]", "{:+.1f}"))


def _paired_figures(rows: list[dict], planners: list[str]) -> list[str]:
    """The reference minus each baseline per trial, for the figures P(found) rests on: far more power than found/not."""
    reference = reference_of(planners)
    ref = _name(reference)
    out = ["", f"## Paired: {ref} minus each baseline, per trial (mean [95 % t interval]; sign test)", "",
           "Found or not is one bit a trial; the prior mass seen (the chance the "
           "target was in view at all) and the entropy reduction are continuous, so a difference too small "
           "for the McNemar test shows here.", "",
           "| baseline | figure | mean difference [95 %] | {ref} higher | baseline higher | p (sign test) |".format(ref=ref),
           "|---|---|---|---|---|---|"]
    for base in (b for b in planners if b != reference):
        for key, label, fmt in PAIRED_FIGURES:
            d = paired_difference(_column(rows, reference, key), _column(rows, base, key))
            interval = f"{fmt.format(d.mean)} [{fmt.format(d.low)}, {fmt.format(d.high)}]"
            out.append(f"| {_name(base)} | {label} | {interval} | {d.a_higher} | {d.b_higher} | {_fmt_p(d.p_sign)} |")
    return out


def found_png(path: Path, rows: list[dict], mass: list[dict], planners: list[str], title: str) -> None:
    """P(found) against distance flown per planner, with its mean prior-mass-seen curve (dashed) as the ceiling."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = complete_rows(rows, planners)
    seeds = {r["seed"] for r in rows}
    curves = defaultdict(list)
    by_trial = defaultdict(list)
    for m in mass:
        if m["seed"] in seeds:
            by_trial[(m["seed"], m["planner"])].append((m["flown_m"], m["prior_mass_seen"]))
    for (_, planner), points in by_trial.items():
        x, y = np.array(sorted(points)).T
        curves[planner].append((x, y))
    flown = max((r["flown_m"] for r in rows), default=1.0)
    at = np.linspace(0.0, flown, 400)
    late = max((r["sim_s"] for r in rows), default=1.0)
    at_s = np.linspace(0.0, late, 400)
    reference = reference_of(planners)
    fig, (ax, by_time) = plt.subplots(1, 2, figsize=(13, 4.8))
    for k, p in enumerate(planners):
        colour, lw = f"C{k}", 2 if p == reference else 1.5
        ax.plot(at, found_by(_column(rows, p, "first_true_flown_m"), at), color=colour, lw=lw, label=_name(p))
        ax.plot(at, mean_curve(curves[p], at), color=colour, ls="--", lw=1)
        ax.plot(at, found_by(_column(rows, p, "first_in_view_flown_m"), at), color=colour, ls=":", lw=1)
        by_time.plot(at_s, found_by(_column(rows, p, "first_true_t_s"), at_s), color=colour, lw=lw, label=_name(p))
    ax.set_xlabel("distance flown [m] (a team: all its aircraft's)")
    ax.set_ylabel("P(found) / prior mass seen")
    by_time.set_xlabel("time since take-off [s] (what the missing person waits)")
    by_time.set_ylabel("P(found)")
    for a in (ax, by_time):
        a.set_ylim(0, 1)
        a.grid(alpha=0.3)
        a.legend(loc="upper left", fontsize=8)
    ax.set_title(f"{title}: P(found) against distance flown\n{len(seeds)} paired trials; dashed: prior mass seen, "
                 f"the ceiling of P(found); dotted: P(in view)", fontsize=9)
    by_time.set_title("P(found) against time", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write(cfg) -> tuple[Path, Path]:
    """table.md and found.png of the campaign in `cfg.out` (a `CampaignConfig`), from what it holds now."""
    rows = load_trials(cfg.out)
    planners = [p for p in cfg.planners if any(r["planner"] == p for r in rows)]
    where = cfg.protocol or cfg.task(cfg.first_seed, cfg.planners[0]).mission().name
    title = f"campaign on {where}"
    table, plot = cfg.out / "table.md", cfg.out / "found.png"
    table.write_text(table_md(rows, planners, title), encoding="utf-8")
    found_png(plot, rows, load_mass_seen(cfg.out), planners, title)
    return table, plot
