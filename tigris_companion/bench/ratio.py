"""How close a short planning time gets to a long one: mean reward at the short limit / at the long limit.

    python -m tigris_companion.bench.ratio SHORT_DIR LONG_DIR [--planner tigris]

SHORT_DIR and LONG_DIR are two `bench` output folders over the same protocol (e.g. --planning-time 5
and --planning-time 30). Over the seeds both hold, it prints the mean reward of each run and their
ratio, and the same ratio inside the long run alone (its anytime checkpoint at the short limit
against its final reward), which needs no second run, then that ratio at every whole second of
the long run's checkpoints (the curve the target sits on).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from tigris_companion.bench.store import load_anytime, load_results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("short", type=Path)
    parser.add_argument("long", type=Path)
    parser.add_argument("--planner", default="tigris")
    args = parser.parse_args(argv)
    short_s = json.loads((args.short / "bench.json").read_text())["time_limit_s"]
    long_s = json.loads((args.long / "bench.json").read_text())["time_limit_s"]
    short = {r["seed"]: r["reward"] for r in load_results(args.short) if r["planner"] == args.planner}
    long = {r["seed"]: r["reward"] for r in load_results(args.long) if r["planner"] == args.planner}
    seeds = sorted(set(short) & set(long))
    a, b = np.array([short[s] for s in seeds]), np.array([long[s] for s in seeds])
    print(f"{args.planner}, {len(seeds)} scenarios (seeds {seeds[0]}..{seeds[-1]})")
    print(f"separate runs: mean {a.mean():.2f} at {short_s:g} s, {b.mean():.2f} at {long_s:g} s: "
          f"ratio {100 * a.mean() / b.mean():.1f} %")
    at = {(x["seed"]): x["reward"] for x in load_anytime(args.long)
          if x["planner"] == args.planner and abs(x["at"] - short_s) < 1e-9}
    inner = np.array([at[s] for s in seeds if s in at])
    if len(inner) == len(seeds):
        print(f"within the {long_s:g} s run: mean {inner.mean():.2f} at its {short_s:g} s checkpoint: "
              f"ratio {100 * inner.mean() / b.mean():.1f} %")
    curve: dict[float, dict[int, float]] = {}
    for x in load_anytime(args.long):
        if x["planner"] == args.planner and x["seed"] in long and float(x["at"]).is_integer():
            curve.setdefault(float(x["at"]), {})[x["seed"]] = x["reward"]
    points = [f"{at:g} s {100 * np.mean([by_seed[s] for s in seeds]) / b.mean():.1f}"
              for at, by_seed in sorted(curve.items()) if len(by_seed) == len(seeds)]
    if points:
        print("within the long run, % of its final mean at: " + ", ".join(points))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
