"""The planner's CPU time per plan on a mission, this tree against another (a benchmark, not a test).

    python -m tigris_companion.bench.planner_speed [--against DIR] [--missions mission/default.yaml ...]
        [--iterations 300] [--repeats 5] [--seeds 0 1 2]

Each measurement is one child process planning `--iterations` TIGRIS iterations from the mission's
start, per seed, and reporting the CPU time of the plans (after a warm-up plan that compiles or
loads the kernels). With `--against DIR` the same runs are made with DIR's package (an older
checkout) first on the path, alternating with this tree's, so both see the same machine load;
the ratio of the medians is the figure (docs/terrain.md, "Footprints on the ground").
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

CHILD = """
import json, sys, time
from tigris_companion.config import load_mission
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import run_planner
from tigris_companion.planning.problem import Problem
mission, iterations, seeds = sys.argv[1], int(sys.argv[2]), [int(s) for s in sys.argv[3:]]
problem = Problem.from_mission(load_mission(mission))
run_planner(problem, "tigris", seed=0, limit=PlanningLimit(iterations=2))
t0 = time.process_time()
rewards = [run_planner(problem, "tigris", seed=s, limit=PlanningLimit(iterations=iterations)).reward for s in seeds]
print(json.dumps({"cpu_s": time.process_time() - t0, "rewards": rewards}))
"""


def measure(tree: Path, mission: str, iterations: int, seeds: list[int]) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", CHILD, mission, str(iterations), *map(str, seeds)], env=env,
                         capture_output=True, text=True, check=True, cwd=tree)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", type=Path, help="another checkout to compare with (its package first on the path)")
    ap.add_argument("--missions", nargs="+", default=["mission/default.yaml"])
    ap.add_argument("--iterations", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = ap.parse_args(argv)
    here = Path(__file__).resolve().parents[2]
    trees = {"this tree": here} | ({"against": args.against.resolve()} if args.against else {})
    print(f"| mission | tree | CPU s per plan of {args.iterations} iterations (median of {args.repeats}) | "
          "rewards (seeds " + " ".join(map(str, args.seeds)) + ") |\n|---|---|---|---|")
    for mission in args.missions:
        times: dict[str, list[float]] = {name: [] for name in trees}
        rewards: dict[str, list[float]] = {}
        started = time.monotonic()
        for r in range(args.repeats):
            for name, tree in (trees.items() if r % 2 == 0 else reversed(trees.items())):
                got = measure(tree, str((here / mission).resolve()), args.iterations, args.seeds)
                times[name].append(got["cpu_s"] / len(args.seeds))
                rewards[name] = got["rewards"]
            print(f"  {mission}: repeat {r + 1}/{args.repeats} ({time.monotonic() - started:.0f} s)", file=sys.stderr)
        for name in trees:
            print(f"| {mission} | {name} | {statistics.median(times[name]):.3f} | "
                  + " ".join(f"{x:.4f}" for x in rewards[name]) + " |")
        if args.against:
            ratio = statistics.median(times["this tree"]) / statistics.median(times["against"])
            print(f"| {mission} | ratio | {ratio:.3f} | |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
