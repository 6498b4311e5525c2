"""`tigris-companion plan`: plan an informative search path for a mission file."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from tigris_companion.commands.planning_args import add_planning_limit_arguments, planning_limit
from tigris_companion.config import DEFAULT_MISSION, load_mission
from tigris_companion.errors import ConfigError, InputProblem
from tigris_companion.planning.limit import mission_planning_limit
from tigris_companion.planning.plan import PLANNERS, run_planner, save_plan
from tigris_companion.planning.plot import plot_plan
from tigris_companion.planning.problem import Problem
from tigris_companion.progress import Progress

HELP = "plan an informative search path (TIGRIS, RIG-tree, lawnmower or survey) for a mission file"


def _start(text: str):
    try:
        east, north, up, yaw_deg = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected east_m,north_m,up_m,yaw_deg, got {text!r}") from None
    if not all(math.isfinite(v) for v in (east, north, up, yaw_deg)):
        raise argparse.ArgumentTypeError(f"start values must be finite numbers, got {text!r}")
    return east, north, up, math.radians(yaw_deg)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mission", nargs="?", type=Path, default=DEFAULT_MISSION,
                        help=f"mission file (default: the embedded {DEFAULT_MISSION.name})")
    parser.add_argument("--planner", choices=PLANNERS, default="tigris")
    add_planning_limit_arguments(parser, "the mission's planner.planning_time_s and planner.planning_iterations",
                                 "wall-clock planner time [s]")
    parser.add_argument("--seed", type=int, help="random seed (default: the mission's)")
    parser.add_argument("--start", type=_start, metavar="E,N,U,YAW_DEG",
                        help="start pose: east_m,north_m,up_m and ENU yaw in degrees (0 = east, 90 = north)")
    parser.add_argument("--out", type=Path, default=Path("plan.json"), help="plan file to write (default: plan.json)")
    parser.add_argument("--plot", type=Path, help="also draw the plan to this PNG")


def run(args: argparse.Namespace) -> int:
    mission = load_mission(args.mission)
    problem = Problem.from_mission(mission, start=args.start)
    if args.start is not None:
        lo, hi = problem.altitude_band_m
        problems = []
        if not lo <= args.start[2] <= hi:
            problems.append(InputProblem("up_m", f"{args.start[2]} is outside the altitude band [{lo}, {hi}]"))
        if not problem.within_area(problem.start[None, :]):
            problems.append(InputProblem("east_m,north_m", "the start lies outside the search area and its margin"))
        if problems:
            raise ConfigError("--start", problems)
    seed = mission.planner.seed if args.seed is None else args.seed
    limit = planning_limit(args, mission_planning_limit(mission))
    total, unit = (limit.iterations, "iterations") if limit.counts_iterations else (limit.time_s, "s")
    with Progress(f"planning ({args.planner})", total=total, unit=unit) as bar:
        plan = run_planner(problem, args.planner, seed=seed, limit=limit, progress=bar.fraction)
    prior = save_plan(plan, problem, args.out, str(args.mission.resolve()))
    print(f"{args.planner}: reward {plan.reward:.2f}, length {plan.length_m:.0f} m of {plan.budget_m:.0f} m, "
          f"{plan.iterations} iterations, {plan.tree_size} nodes, {plan.planning_time_s:.2f} s, seed {seed}")
    print(f"wrote {args.out} and {prior}")
    if args.plot:
        plot_plan(args.plot, problem, plan.poses_enu, f"{mission.name}: {args.planner}, reward {plan.reward:.1f}")
        print(f"wrote {args.plot}")
    return 0
