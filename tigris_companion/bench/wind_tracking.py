"""Plans in wind, flown: how far the SITL's track strays from the plan, and what it saw against what the plan said.

    python -m tigris_companion.bench.wind_tracking [--wind-m-s 10] [--directions 8] [--turbulence-m-s 0]
                                                   [--iterations 60] [--profile airframe|arduplane]

For each wind direction (evenly spaced from north, `--directions` of them), the default mission's first
TIGRIS plan is made twice from its start pose: in the wind (trochoids, the footprint at the crab angle)
and as today's planner made it (calm air, Dubins). Each is turned into mission items as the service
uploads them (`plan_to_items`, ArduPilot) and flown in lock-step by the project's SITL in that wind
(`flight_check.fly_plan`, no sockets). Printed per plan:
- the horizontal distance from the flown track to the planned path: median and 95th percentile;
- the prior mass the plan says it puts in view (its own swept cells) and the prior mass the flown
  track put in view (the same sweep along the track, the camera at the crab angle the wind gives),
  and their difference as a share of the flown;
- the flight time to the plan's end against the plan's air length over the airspeed.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from tigris_companion.autopilot.mission_items import MissionOptions, plan_to_items
from tigris_companion.autopilot.plan_file import plan_from_dict
from tigris_companion.autopilot.wind import Wind
from tigris_companion.belief.coverage import sweep_pieces
from tigris_companion.bench.flight_check import distance_to_path, fly_plan
from tigris_companion.closed_loop.campaign_trial import track_poses
from tigris_companion.config import load_mission
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import plan_json, run_planner
from tigris_companion.planning.problem import Problem
from tigris_companion.sitl.arduplane import AIRFRAME, PROFILES
from tigris_companion.sitl.runner import autopilot_params


def mass_in_view(problem: Problem, poses: np.ndarray) -> float:
    """The prior mass of the cells a level footprint sliding along `poses` covers (the campaign's measure)."""
    if len(poses) < 2:
        return 0.0
    cells, _ = sweep_pieces(poses[:-1], poses[1:], problem.coverage.kernel_args)
    return float(problem.belief.prob[cells].sum())


def fly_one(mission, wind_en_m_s, plan_wind_en_m_s, iterations: int, turbulence_m_s: float = 0.0,
            budget_m: float | None = None, profile: str = AIRFRAME) -> dict:
    """Plan in `plan_wind_en_m_s` (with `budget_m` air metres, default the mission's), fly in `wind_en_m_s`:
    the figures of the module docstring."""
    problem = Problem.from_mission(mission, wind_en_m_s=plan_wind_en_m_s, budget_m=budget_m)
    plan = run_planner(problem, "tigris", seed=0, limit=PlanningLimit(iterations=iterations))
    doc = plan_json(plan, problem, "<prior>", None)
    items = plan_to_items(plan_from_dict(doc), MissionOptions(kind="ardupilot"))
    params = autopilot_params(mission, profile)
    track = fly_plan(mission, params, (wind_en_m_s[1], wind_en_m_s[0]), items, turbulence_m_s=turbulence_m_s)
    flown = np.c_[track.east, track.north, track.up]
    horiz, _ = distance_to_path(flown[::10], plan.poses_enu[:, :3])
    truth = Problem.from_mission(mission, wind_en_m_s=wind_en_m_s)  # the camera crabs in the real wind
    planned = mass_in_view(problem, plan.poses_enu)
    seen = mass_in_view(truth, track_poses(flown[:, :2], float(np.median(flown[:, 2])), truth.wind_ratio_en))
    return {"median_m": float(np.median(horiz)), "p95_m": float(np.quantile(horiz, 0.95)),
            "planned_mass": planned, "flown_mass": seen, "flown_s": float(track.t[-1] - track.t[0]),
            "planned_s": float(plan.search.tree.cost_m[plan.search.best_node]) / mission.vehicle.airspeed_m_s}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--wind-m-s", type=float, default=10.0, help="the steady wind's speed (default 10)")
    ap.add_argument("--directions", type=int, default=8, help="wind directions, evenly spaced (default 8)")
    ap.add_argument("--turbulence-m-s", type=float, default=0.0, help="Dryden turbulence over it (default 0: none)")
    ap.add_argument("--iterations", type=int, default=60, help="TIGRIS iterations per plan (default 60)")
    ap.add_argument("--profile", choices=PROFILES, default=AIRFRAME, help="the SITL autopilot's (sitl/arduplane.py)")
    args = ap.parse_args(argv)
    mission = load_mission()
    print(f"wind {args.wind_m_s:g} m/s, turbulence {args.turbulence_m_s:g} m/s, {args.iterations} iterations, "
          f"default mission's first plan, the project's SITL (profile {args.profile})\n")
    print("| wind from [deg] | planner | track to plan, median [m] | 95 % [m] | mass planned in view | flown in view "
          "| (planned - flown) / flown | flown [s] | plan's air time [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    rows = {"wind": [], "calm": []}
    for k in range(args.directions):
        from_deg = 360.0 * k / args.directions
        w = Wind.from_direction(from_deg, args.wind_m_s, "bench")
        wind = (w.east_m_s, w.north_m_s)
        for label, plan_wind in (("wind", wind), ("calm", (0.0, 0.0))):
            r = fly_one(mission, wind, plan_wind, args.iterations, args.turbulence_m_s, profile=args.profile)
            rows[label].append(r)
            gap = (r["planned_mass"] - r["flown_mass"]) / r["flown_mass"]
            print(f"| {from_deg:03.0f} | {'TIGRIS in wind' if label == 'wind' else 'TIGRIS calm (today)'} "
                  f"| {r['median_m']:.1f} | {r['p95_m']:.1f} | {r['planned_mass']:.4f} | {r['flown_mass']:.4f} "
                  f"| {gap:+.1%} | {r['flown_s']:.0f} | {r['planned_s']:.0f} |", flush=True)
    print("\n| planner | median of medians [m] | worst 95 % [m] | worst abs. mass gap | mean flown mass |")
    print("|---|---|---|---|---|")
    for label, rs in rows.items():
        gaps = [abs(r["planned_mass"] - r["flown_mass"]) / r["flown_mass"] for r in rs]
        print(f"| {label} | {np.median([r['median_m'] for r in rs]):.1f} | {max(r['p95_m'] for r in rs):.1f} "
              f"| {max(gaps):.1%} | {np.mean([r['flown_mass'] for r in rs]):.4f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
