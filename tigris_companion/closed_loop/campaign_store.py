"""A campaign's output folder: campaign.json (what was asked), trials.csv and mass_seen.csv, appended per flight.

The folder logic is the bench's (bench/store.py): a torn last line is dropped, orphan curve rows
are removed, and a folder holding a campaign with other settings is refused.
"""

from __future__ import annotations

import math
from pathlib import Path

from tigris_companion.bench.store import ResultStore, read_rows
from tigris_companion.closed_loop.campaign_trial import MASS_FIELDS, TRIAL_FIELDS, FlightOutcome

# Must match to resume: what changes a flight. Trials, seeds and planners may be added.
MANIFEST_KEYS = ("protocol", "mission_sha256", "targets", "planning_time_s", "planning_iterations", "replan_period_s",
                 "iterations_per_s", "compute", "calibration", "sim_limit_s", "mass_step_m", "wind_m_s", "team_loss")
TEXT_FIELDS = ("planner", "confirmations")


class CampaignStore(ResultStore):
    kind = "campaign"
    manifest_name, results_name, curve_name = "campaign.json", "trials.csv", "mass_seen.csv"
    result_fields, curve_fields, manifest_keys = TRIAL_FIELDS, MASS_FIELDS, MANIFEST_KEYS

    def append(self, outcome: FlightOutcome) -> None:
        row = outcome.row
        self.append_rows(row, [{"seed": row["seed"], "planner": row["planner"], "flown_m": f"{a:.1f}",
                                "prior_mass_seen": f"{m:.6f}"} for a, m in outcome.mass_seen])


def load_trials(folder: Path) -> list[dict]:
    """trials.csv as dicts with numbers parsed (empty cells become NaN)."""
    out = []
    for r in read_rows(folder / "trials.csv", TRIAL_FIELDS):
        row = {k: v if k in TEXT_FIELDS else (float(v) if v != "" else math.nan) for k, v in r.items()}
        row["seed"] = int(r["seed"])
        out.append(row)
    return out


def load_mass_seen(folder: Path) -> list[dict]:
    return [{"seed": int(r["seed"]), "planner": r["planner"], "flown_m": float(r["flown_m"]),
             "prior_mass_seen": float(r["prior_mass_seen"])} for r in read_rows(folder / "mass_seen.csv", MASS_FIELDS)]
