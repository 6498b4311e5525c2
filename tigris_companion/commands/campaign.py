"""`tigris-companion campaign`: the Monte Carlo of closed-loop search (lock-step flights, paired trials)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from tigris_companion.argtypes import comma_list, non_negative, positive, probability
from tigris_companion.closed_loop.campaign import PROTOCOLS, CampaignConfig, run_campaign
from tigris_companion.closed_loop.calibration import Calibration, calibrate
from tigris_companion.closed_loop.planner import DEFAULT_ITERATIONS_PER_S, DEFAULT_PLANNING_LIMIT, lockstep_limit
from tigris_companion.closed_loop.team_flight import COORDINATIONS, team_arm
from tigris_companion.commands.planning_args import add_planning_limit_arguments, planning_limit
from tigris_companion.config import DEFAULT_MISSION, load_mission
from tigris_companion.errors import ExitCode, TigrisError
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.planners import ARMS
from tigris_companion.yaml_validation import read_config_text

HELP = ("fly every planner on the same seeded hidden targets in lock-step (resumable); "
        "write trials.csv, mass_seen.csv, table.md, found.png")
DEFAULT_PLANNERS = ("tigris", "survey", "rig-tree")  # the survey: what a search team flies
COMPUTE = ("equal-cpu", "equal-iterations")


class CampaignUsageError(TigrisError):
    exit_code = ExitCode.USAGE


def configure(parser: argparse.ArgumentParser) -> None:
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--mission", type=Path, help="mission file (default: the embedded one)")
    where.add_argument("--protocol", choices=PROTOCOLS, help="a benchmark scenario per seed instead of one mission")
    parser.add_argument("--planners", type=comma_list(ARMS), default=DEFAULT_PLANNERS,
                        help=f"comma-separated, from {', '.join(ARMS)} (NAME-once: planned once at take-off, "
                        f"never replanned; NAME+find: the reward is the probability of confirming a target, "
                        f"reward.objective find_probability; NAME+flat: the service is not told the mission's "
                        f"terrain while the SITL flies over it, the contrast for a mission with terrain; NAME+calm: plans as "
                        f"if the air were still whatever wind the autopilot reports, the contrast for --wind-m-s; "
                        f"default: {','.join(DEFAULT_PLANNERS)})")
    parser.add_argument("--trials", type=positive(int), required=True, help="number of paired trials (seeds S, S+1, ...)")
    parser.add_argument("--seed", type=non_negative(int), default=0, help="first trial seed S (default 0)")
    parser.add_argument("--jobs", type=positive(int), default=1, help="local worker processes (default 1)")
    parser.add_argument("--cluster", metavar="ADDRESS", help="a Dask distributed scheduler (e.g. tcp://host:8786) instead of --jobs")
    parser.add_argument("--cluster-timeout", type=positive(float), default=30.0, metavar="S",
                        help="how long to try reaching the --cluster scheduler [s] (default 30)")
    parser.add_argument("--out", type=Path, default=Path("campaign-out"), help="output folder; an interrupted campaign resumes there")
    parser.add_argument("--targets", type=positive(int), default=1, metavar="N", help="hidden targets per trial (default 1)")
    add_planning_limit_arguments(parser, str(DEFAULT_PLANNING_LIMIT), "simulated planner time per plan [s]")
    parser.add_argument("--replan-period", type=positive(float), default=60.0, metavar="S", help="replan period [s] (default 60)")
    parser.add_argument("--iterations-per-s", type=positive(float), default=DEFAULT_ITERATIONS_PER_S, metavar="R",
                        help="the planner's iterations per simulated second, which turns the planning limit into each "
                        f"plan's iterations and simulated cost (default {DEFAULT_ITERATIONS_PER_S:g})")
    parser.add_argument("--sim-limit", type=positive(float), metavar="S", help="end each flight after S simulated seconds")
    parser.add_argument("--wind-m-s", type=non_negative(float), default=0.0, metavar="W",
                        help="fly every trial in a steady wind of W m/s from a direction drawn from its seed; the "
                        "budget is then flight time, the mission's metres at its airspeed (default 0: calm)")
    parser.add_argument("--aircraft", type=positive(int), default=1, metavar="N",
                        help="N > 1: each planner also flies as a team of N aircraft with 1/N of the budget each, "
                        "once per --coordination, beside itself alone with the whole budget (docs/team.md)")
    parser.add_argument("--coordination", type=comma_list(COORDINATIONS, "coordination"), default=("shared",),
                        help=f"comma-separated, from {', '.join(COORDINATIONS)} (default shared): shared frames and "
                        "plans; independent: each on its own frames; split: the area cut in N strips of equal prior mass")
    parser.add_argument("--team-loss", type=probability, default=0.0, metavar="P",
                        help="each datagram between the aircraft is lost with probability P (default 0)")
    parser.add_argument("--compute", choices=COMPUTE, default="equal-cpu",
                        help="equal-cpu (default): every tree search's iterations per plan calibrated on this machine "
                        "so that each costs the CPU of TIGRIS's plan (recorded in campaign.json, reused on resume); "
                        "equal-iterations: --iterations-per-s for every planner")


def _calibration(cfg: CampaignConfig, limit: PlanningLimit, iterations_per_s: float) -> Calibration | None:
    """The calibration recorded in the output folder (a resumed campaign), else one measured now; None
    for a folder that holds something else (the campaign's store then says what)."""
    if limit.time_s is None:
        raise CampaignUsageError("--compute equal-cpu needs a planning time (each plan's simulated cost); "
                                 "give --planning-time, or --compute equal-iterations")
    manifest = cfg.out / "campaign.json"
    if manifest.exists():
        try:
            recorded = json.loads(manifest.read_text())
        except (OSError, ValueError):
            return None
        if not isinstance(recorded, dict) or recorded.get("compute") != "equal-cpu":
            return None
        return Calibration.from_json(recorded["calibration"])
    print("calibrating: each tree search's iterations for the CPU of TIGRIS's plan, on this machine",
          file=sys.stderr, flush=True)
    reference = lockstep_limit(limit, iterations_per_s).iterations
    mission = cfg.task(cfg.first_seed, cfg.planners[0]).mission()
    arms = tuple(dict.fromkeys(team_arm(p)[0] for p in cfg.planners))  # a team's aircraft plan as the arm alone
    found = calibrate(mission, arms, reference, wind_en_m_s=cfg.task(cfg.first_seed, cfg.planners[0]).wind_en_m_s)
    print("calibrated: " + ", ".join(f"{p} {n} iterations ({found.cpu_s[p]:.2f} s of CPU)"
                                     for p, n in found.iterations.items()), file=sys.stderr, flush=True)
    return found


def run(args: argparse.Namespace) -> int:
    text = source = None
    if args.protocol is None:
        path = args.mission or DEFAULT_MISSION
        load_mission(path)  # a bad mission file is a ConfigError here, not in every worker
        text, source = read_config_text(path), str(path)
    limit = planning_limit(args, DEFAULT_PLANNING_LIMIT)
    if args.aircraft > 8:
        raise CampaignUsageError(f"--aircraft is at most 8, got {args.aircraft}")
    arms = tuple(args.planners) if args.aircraft == 1 else tuple(
        arm for p in args.planners for arm in (p, *(f"{p}@{args.aircraft}:{c}" for c in args.coordination)))
    cfg = CampaignConfig(arms, args.trials, args.seed, args.out, text, source or "<mission>", args.protocol,
                         args.jobs, args.cluster, args.cluster_timeout, args.targets, limit,
                         args.replan_period, args.iterations_per_s, args.sim_limit, wind_m_s=args.wind_m_s,
                         team_loss=args.team_loss)
    if args.compute == "equal-cpu":
        cfg = dataclasses.replace(cfg, calibration=_calibration(cfg, limit, args.iterations_per_s))
    summary = run_campaign(cfg)
    print(f"{summary.ran} flight(s) now, {summary.skipped} already done; wrote {cfg.out / 'trials.csv'}, "
          f"{cfg.out / 'mass_seen.csv'}, {summary.table_path}, {summary.plot_path}")
    return 0
