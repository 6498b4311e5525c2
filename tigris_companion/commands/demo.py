"""`tigris-companion demo`: fly the embedded default search in SITL and write a report."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tigris_companion.argtypes import non_negative, positive, probability
from tigris_companion.config import DEFAULT_MISSION, load_mission
from tigris_companion.errors import ExitCode
from tigris_companion.extras import require_extra
from tigris_companion.planning.planners import ARMS
from tigris_companion.closed_loop.planner import DEFAULT_ITERATIONS_PER_S, DEFAULT_PLANNING_LIMIT
from tigris_companion.commands.planning_args import add_planning_limit_arguments, planning_limit
from tigris_companion.service.demo import DemoOptions, run_demo

HELP = "fly a whole search in software-in-the-loop (JSBSim + the service) and write a report folder"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mission", type=Path, default=DEFAULT_MISSION, help="mission file (default: the embedded one)")
    parser.add_argument("--planner", choices=ARMS, default="tigris",
                        help="NAME-once: the tree search NAME planned once at take-off, never replanned; NAME+find: "
                             "the find objective; NAME+flat: the service not told the mission's terrain")
    parser.add_argument("--out", type=Path, help="report folder (default: out/demo-PLANNER)")
    parser.add_argument("--realtime", action="store_true",
                        help="run the SITL as its own process on the wall clock (at --speedup) instead of lock-step")
    parser.add_argument("--speedup", default="10", help="with --realtime: SITL speed-up, a number (default 10) or 'max'. "
                        "Plans then take wall-clock time, so at 'max' the aircraft flies far while each plan is made")
    parser.add_argument("--seed", type=int, default=0, help="seed of the targets, the camera and the planner")
    add_planning_limit_arguments(parser, str(DEFAULT_PLANNING_LIMIT),
                                 "simulated planner time per plan [s] (with --realtime: wall time)")
    parser.add_argument("--iterations-per-s", type=positive(float), default=DEFAULT_ITERATIONS_PER_S, metavar="R",
                        help="lock-step: the planner's iterations per simulated second, which turns the planning limit "
                        f"into each plan's iterations and simulated cost (default {DEFAULT_ITERATIONS_PER_S:g})")
    parser.add_argument("--sim-limit", type=positive(float), metavar="S", help="end the search after S simulated seconds")
    parser.add_argument("--targets", type=int, default=1, metavar="N",
                        help="place N targets drawn from the prior (default 1, a missing hiker; 0: a Bernoulli draw per cell)")
    parser.add_argument("--aircraft", type=positive(int), default=1, metavar="N",
                        help="lock-step: N aircraft, each with 1/N of the budget, its own altitude band, SITL, sysid "
                        "and service, sharing frames and plans over the team link (docs/team.md; default 1)")
    parser.add_argument("--team-loss", type=probability, default=0.0, metavar="P",
                        help="with --aircraft: each datagram between the aircraft is lost with probability P (default 0)")
    parser.add_argument("--team-delay", type=non_negative(float), default=0.0, metavar="S",
                        help="with --aircraft: and delivered S simulated seconds later (default 0)")


def run(args: argparse.Namespace) -> int:
    require_extra("sitl")  # the SITL flies in this process (lock-step) or its own: find out here
    mission = load_mission(args.mission)
    out = args.out or Path("out") / f"demo-{args.planner}"
    opts = DemoOptions(mission_path=args.mission, out_dir=out, planner=args.planner, realtime=args.realtime,
                       speedup=args.speedup, seed=args.seed,
                       planning_limit=planning_limit(args, DEFAULT_PLANNING_LIMIT),
                       iterations_per_s=args.iterations_per_s, sim_limit_s=args.sim_limit, targets=args.targets or None,
                       aircraft=args.aircraft, team_loss=args.team_loss, team_delay_s=args.team_delay)
    if args.aircraft > 1 and args.realtime:
        print("demo: --aircraft flies in lock-step only (without --realtime)", file=sys.stderr)
        return ExitCode.USAGE
    if args.team_delay > 60.0 or args.aircraft > 8:
        print("demo: --team-delay is at most 60 s and --aircraft at most 8", file=sys.stderr)
        return ExitCode.USAGE
    summary = run_demo(opts, mission)
    keys = ("targets_found", "targets_detected", "targets_total", "likely_target_cells", "time_to_first_detection_s", "entropy_reduction_bits", "flown_m",
            "replans", "uploads", "detections")
    print(json.dumps({k: summary.get(k) for k in keys}))
    print(f"wrote {out}/report.png, report.geojson, last-mission.plan, summary.json")
    return 0
