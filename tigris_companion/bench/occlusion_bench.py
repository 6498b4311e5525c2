"""What leaving occlusion out costs: the share of the prior mass credited as seen along a plan whose every
sighting is hidden behind the ground (a benchmark, not a test).

    python -m tigris_companion.bench.occlusion_bench [--mission mission/mountain-creek.yaml] [--ridge-m H]
        [--planners tigris survey] [--iterations 60] [--seed 0] [--spacing-m 20]

For each planner's plan from the mission's start, frames every `--spacing-m` along it (the frame
evaluator's model); every cell a frame credits (belief/coverage.py, no occlusion) is checked for a
line of sight: the ray from the camera to the cell's point on the DEM, cast onto the DEM
(`Coverage.cast`), must not meet the ground more than a cell short of it. Prints, per
planner, the prior mass credited, the mass never actually in sight, and the share of sightings hidden.
`--ridge-m H` flies the mission over a ridge H metres high instead of its own ground (tests/terrain/dems.py's
"ridge": a Gaussian 500 m wide, across the area at 17 degrees from north).
"""

from __future__ import annotations

import argparse

import numpy as np

from tigris_companion.config import load_mission
from tigris_companion.planning.evaluate import frame_poses
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import run_planner
from tigris_companion.planning.problem import Problem
from tigris_companion.terrain.ground import Terrain


def sightings(problem: Problem, poses: np.ndarray, spacing_m: float) -> tuple[set[int], set[int], int, int]:
    """(cells credited, cells in sight at least once, sightings, sightings hidden) along `poses`."""
    cov = problem.coverage
    args = cov.kernel_args
    east, north = problem.belief.geometry.centres_en_m()
    credited, in_sight = set(), set()
    total = hidden = 0
    for pose in frame_poses(poses, spacing_m):
        seen = cov.frame(pose)
        if not len(seen.cells):
            continue
        height = cov.camera_height_m(pose[0], pose[1], pose[2])
        to = np.column_stack([east[seen.cells] - pose[0], north[seen.cells] - pose[1],
                              args.cell_ground_m[seen.cells] - height])
        _, dist = cov.cast(pose[0], pose[1], pose[2], to, float(seen.range_m.max()))
        blocked = dist < seen.range_m - args.cell_m
        credited.update(seen.cells.tolist())
        in_sight.update(seen.cells[~blocked].tolist())
        total += len(seen.cells)
        hidden += int(blocked.sum())
    return credited, in_sight, total, hidden


def ridge(mission, height_m: float, step_m: float = 25.0) -> Terrain:
    """A ridge `height_m` high over the mission's area plus 2 km (the module docstring)."""
    lo, hi = mission.area_en_m.min(axis=0) - 2000.0, mission.area_en_m.max(axis=0) + 2000.0
    east, north = np.meshgrid(np.arange(lo[0], hi[0], step_m), np.arange(lo[1], hi[1], step_m))
    heights = 500.0 + height_m * np.exp(-(((east - 0.3 * north) / 500.0) ** 2))
    return Terrain((float(lo[0]), float(lo[1])), step_m, heights, 0, f"a {height_m:g} m ridge")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", default="mission/mountain-creek.yaml")
    ap.add_argument("--planners", nargs="+", default=["tigris", "survey"])
    ap.add_argument("--iterations", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--spacing-m", type=float, default=20.0)
    ap.add_argument("--ridge-m", type=float, help="over a ridge this high instead of the mission's ground")
    args = ap.parse_args(argv)
    mission = load_mission(args.mission)
    if args.ridge_m is not None:
        mission = mission.model_copy()
        mission._ground = ridge(mission, args.ridge_m)
    problem = Problem.from_mission(mission)
    if problem.coverage.ground is None:
        raise SystemExit(f"{args.mission}: no terrain, nothing can be hidden")
    prior = problem.belief.prob
    area_mass = float(prior[problem.belief.inside].sum())
    ground = f" over {problem.coverage.ground.source}" if args.ridge_m is not None else ""
    print(f"{args.mission}{ground}, frames every {args.spacing_m:g} m\n\n| planner | prior mass credited | never in sight "
          "| share of the credit | sightings hidden |\n|---|---|---|---|---|")
    for name in args.planners:
        plan = run_planner(problem, name, seed=args.seed, limit=PlanningLimit(iterations=args.iterations))
        credited, in_sight, total, hidden = sightings(problem, plan.poses_enu, args.spacing_m)
        mass = float(prior[list(credited)].sum()) / area_mass
        lost = float(prior[list(credited - in_sight)].sum()) / area_mass
        print(f"| {name} | {mass:.3f} | {lost:.4f} | {lost / mass:.1%} | {hidden / max(total, 1):.1%} of {total} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
