"""`tigris-companion bench`: the Monte Carlo benchmark of the planners on seeded scenarios."""

from __future__ import annotations

import argparse
from pathlib import Path

from tigris_companion.argtypes import comma_list, non_negative, positive
from tigris_companion.bench.runner import DEFAULT_PLANNING_LIMIT, BenchConfig, run_bench
from tigris_companion.bench.trial import PROTOCOLS
from tigris_companion.commands.planning_args import add_planning_limit_arguments, planning_limit
from tigris_companion.planning.evaluate import EVALUATORS
from tigris_companion.planning.plan import PLANNERS
from tigris_companion.planning.tigris import NEAR_LOOPS

HELP = "run planners on seeded benchmark scenarios (resumable); write results.csv, anytime.csv, table.md, anytime.png"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--protocol", choices=sorted(PROTOCOLS), default="iros2022")
    parser.add_argument("--trials", type=positive(int), required=True, help="number of scenarios (seeds S, S+1, ...)")
    add_planning_limit_arguments(parser, str(DEFAULT_PLANNING_LIMIT), "planner time per trial [s], on --clock")
    parser.add_argument("--planners", type=comma_list(PLANNERS), default=PLANNERS, help=f"comma-separated (default: {','.join(PLANNERS)})")
    parser.add_argument("--jobs", type=positive(int), default=1, help="local worker processes (default 1)")
    parser.add_argument("--seed", type=non_negative(int), default=0, help="first scenario seed S (default 0)")
    parser.add_argument("--out", type=Path, default=Path("bench-out"), help="output folder; an interrupted bench resumes there")
    parser.add_argument("--cluster", metavar="ADDRESS", help="a Dask distributed scheduler (e.g. tcp://host:8786) instead of --jobs")
    parser.add_argument("--cluster-timeout", type=positive(float), default=30.0, metavar="S",
                        help="how long to try reaching the --cluster scheduler [s] (default 30)")
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                        help="clock of --planning-time: wall (default; what a flight gets) or cpu (the trial process's CPU "
                             "time: one dedicated core's worth on a shared machine)")
    parser.add_argument("--near-loop", choices=NEAR_LOOPS, default="paper",
                        help="the tree searches' Near loop: paper (Algorithm 1, default) or fast (docs/planning.md)")
    parser.add_argument("--evaluator", choices=EVALUATORS, default="pieces",
                        help="what `reward` and the anytime curve are: pieces (default) or frames; table.md shows both")
    parser.add_argument("--anytime-step", type=positive(float), default=0.25, metavar="S",
                        help="anytime checkpoint spacing [s] (default 0.25)")


def run(args: argparse.Namespace) -> int:
    cfg = BenchConfig(args.protocol, args.trials, args.seed, args.planners, planning_limit(args, DEFAULT_PLANNING_LIMIT),
                      args.anytime_step, args.out, args.jobs, args.cluster, args.cluster_timeout,
                      args.clock, args.near_loop, args.evaluator)
    summary = run_bench(cfg)
    print(f"{summary.ran} planner run(s) now, {summary.skipped} already done; wrote {cfg.out / 'results.csv'}, "
          f"{cfg.out / 'anytime.csv'}, {summary.table_path}, {summary.plot_path}")
    return 0
