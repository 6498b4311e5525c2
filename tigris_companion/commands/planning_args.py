"""The planning limit's options, shared by ``plan``, ``bench``, ``demo`` and ``campaign``."""

from __future__ import annotations

import argparse

from tigris_companion.argtypes import positive
from tigris_companion.planning.limit import PlanningLimit


def add_planning_limit_arguments(parser: argparse.ArgumentParser, default: str, time_help: str = "planner time per plan [s]") -> None:
    """`--planning-time S` and `--planning-iterations N`; with both, whichever is reached first. `default` says what neither gives."""
    g = parser.add_argument_group(f"planning limit (either or both, whichever is reached first; default: {default})")
    g.add_argument("--planning-time", type=positive(float), metavar="S", help=time_help)
    g.add_argument("--planning-iterations", type=positive(int), metavar="N",
                   help="planner iterations per plan (alone: the same plan on any machine)")


def planning_limit(args: argparse.Namespace, default: PlanningLimit) -> PlanningLimit:
    """The options' limit when either is given (the two together: neither takes anything from `default`), else `default`."""
    if args.planning_time is None and args.planning_iterations is None:
        return default
    return PlanningLimit(args.planning_time, args.planning_iterations)
