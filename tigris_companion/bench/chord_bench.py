"""Mission items per km against the tracking error, by chord tolerance (a benchmark, not a test).

    python -m tigris_companion.bench.chord_bench [--tolerances 2.5 5 10 15 20]

The default mission's TIGRIS plan (bench/replan_bench.py ``default_plan``: seed 3, 60 iterations)
is cut into chords within each tolerance of its Dubins curve (``mission_items.plan_to_items``,
ArduPilot's acceptance radius 0: its own turn anticipation) and flown by the project's SITL in
lock-step, in calm air, with ArduPlane's rules (``bench/flight_check.py``). Prints the items, the
items per km of plan, and the flown track's distance to the plan (median, 95th percentile).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from tigris_companion.autopilot.mission_items import MissionOptions, plan_to_items
from tigris_companion.bench.flight_check import distance_to_path, fly_plan
from tigris_companion.bench.replan_bench import default_plan
from tigris_companion.config import load_mission
from tigris_companion.geometry import arc_length_m
from tigris_companion.sitl.runner import autopilot_params


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tolerances", type=float, nargs="+", default=[2.5, 5.0, 10.0, 15.0, 20.0])
    args = parser.parse_args(argv)
    mission = load_mission()
    params = autopilot_params(mission)
    plan = default_plan()
    km = float(arc_length_m(plan.poses_enu)[-1]) / 1000.0
    print(f"| chord tolerance [m] | items | items per km | flown to plan, median [m] | 95th percentile [m] |\n"
          f"|---|---|---|---|---|  (plan of {km:.2f} km)", flush=True)
    for tolerance in args.tolerances:
        items = plan_to_items(plan, MissionOptions(kind="ardupilot", max_deviation_m=tolerance))
        track = fly_plan(mission, params, (0.0, 0.0), items)
        horiz, _ = distance_to_path(np.c_[track.east, track.north, track.up][::10], plan.poses_enu[:, :3])
        print(f"| {tolerance:g} | {len(items)} | {len(items) / km:.1f} | {np.median(horiz):.1f} "
              f"| {np.quantile(horiz, 0.95):.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
