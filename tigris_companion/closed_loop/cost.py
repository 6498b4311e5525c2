"""What one lock-step flight costs: `python -m tigris_companion.closed_loop.cost [--planners A,B] [--seed N]`.

Flies the default mission (or `--mission`) once per planner in this process and prints, per
flight, the CPU seconds of this process (`time.process_time`), the wall seconds, the simulated
seconds, the plans with their iterations, the detections and the confirmations. The first
flight also pays for loading the compiled kernels (about a second from a warm cache).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from tigris_companion.closed_loop.lockstep import FlightOptions, fly
from tigris_companion.config import DEFAULT_MISSION, load_mission
from tigris_companion.planning.planners import ARMS


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tigris_companion.closed_loop.cost", description=__doc__)
    parser.add_argument("--mission", type=Path, default=DEFAULT_MISSION)
    parser.add_argument("--planners", default="tigris,rig-tree,lawnmower,tigris-once")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    mission = load_mission(args.mission)
    planners = args.planners.split(",")
    unknown = [p for p in planners if p not in ARMS]
    if unknown:
        parser.error(f"unknown planner(s) {', '.join(unknown)}; choose from {', '.join(ARMS)}")
    print("| planner | CPU [s] | wall [s] | simulated [s] | flown [m] | plans | iterations per plan | detections "
          "(true/false) | confirmed (true) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for planner in planners:
        cpu0, wall0 = time.process_time(), time.monotonic()
        r = fly(mission, FlightOptions(planner=planner, seed=args.seed))
        cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
        s = r.summary
        true_confirmed = sum(1 for c in r.confirmations if c.true_target >= 0)
        print(f"| {planner} | {cpu:.1f} | {wall:.1f} | {r.sim_s:.0f} | {r.flown_m:.0f} | {s['plans']} | "
              f"{', '.join(map(str, r.iterations))} | {s['detections']} ({s['true_detections']}/{s['false_detections']}) | "
              f"{len(r.confirmations)} ({true_confirmed}) |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
