"""Benchmark: where one TIGRIS extension's CPU time goes, kernel by kernel.

Run: python -m tigris_companion.bench.kernel_split [--seed 7] [--planning-iterations 60] [--extensions 3000]

Grows a TIGRIS tree for a fixed iteration count on an iros2022 scenario, then replays extensions
of that tree (every open node within the near radius of fresh informed samples, as the paper's
Near loop extends them) through each compiled kernel of `tigris._extend_kernel` separately.
Prints CPU microseconds per call; each call includes numba's dispatch (about 1-2 us), so the parts
add up to a little more than the whole.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tigris_companion.belief import coverage
from tigris_companion.belief.reward import look_kernel
from tigris_companion.bench import iros2022
from tigris_companion.planning import dubins_closed_form
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.problem import Problem
from tigris_companion.planning.tigris import MIN_STEP_M, TreeSearch, _dominated, _extend_kernel, _open_within, _within_margin
from tigris_companion.planning.tree import _path_beliefs


def per_call_us(f, items) -> tuple[float, list]:
    """CPU microseconds per call of f over items (after one warm-up call), and the results."""
    f(items[0])
    t0 = time.process_time()
    out = [f(x) for x in items]
    return 1e6 * (time.process_time() - t0) / len(items), out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--planning-iterations", type=int, default=60)
    ap.add_argument("--extensions", type=int, default=3000)
    args = ap.parse_args(argv)
    problem = Problem.from_mission(iros2022.scenario(args.seed).mission())
    search = TreeSearch(problem, True, True, np.random.default_rng(args.seed), near_loop="paper")
    search.run(PlanningLimit(iterations=args.planning_iterations))
    t, cov, look, state = search.tree, problem.coverage.kernel_args, problem.look_args, search.tree.kernel_state
    pairs: list[tuple[int, np.ndarray]] = []
    while len(pairs) < args.extensions:
        goal = search.sampler.sample()
        pairs += [(int(k), goal) for k in _open_within(t.pose, t.closed, t.size, goal, search.near_m)]
    pairs = pairs[: args.extensions]
    extend_m, budget_m, spacing_m, radius_m, climb = search._steer

    def steer(p):
        return dubins_closed_form.steer(t.pose[p[0]], p[1], min(extend_m, budget_m - t.cost_m[p[0]]), spacing_m,
                                        radius_m, climb, MIN_STEP_M)[0]

    rows = []
    us, edges = per_call_us(steer, pairs)
    rows.append(("dubins_closed_form.steer", us))
    kept = [(p[0], e) for p, e in zip(pairs, edges) if e.shape[0] > 0]
    rows.append(("tigris._within_margin", per_call_us(lambda x: _within_margin(search._area, x[1], search._margin_m), kept)[0]))
    kept = [(k, e) for k, e in kept if _within_margin(search._area, e, search._margin_m)]
    us, frames = per_call_us(lambda x: coverage.level_frame_kernel(x[1][-1], cov), kept)
    rows.append(("coverage.level_frame_kernel", us))
    us, refined = per_call_us(lambda x: coverage._refine_arcs(x[1], cov[2]), kept)
    rows.append(("  coverage._refine_arcs", us))
    us, breaks = per_call_us(lambda e: coverage._piece_breaks(e, cov[2]), refined)
    rows.append(("  coverage._piece_breaks", us))
    chains = [(e[b[:-1]].copy(), e[b[1:]].copy()) for e, b in zip(refined, breaks)]
    us, swept = per_call_us(lambda c: coverage.sweep_pieces(c[0], c[1], cov), chains)
    pieces = np.mean([len(b) - 1 for b in breaks])
    rows.append((f"  coverage.sweep_pieces ({pieces:.1f} pieces, {us / pieces:.2f} us each)", us))
    idx = list(range(len(kept)))
    us, edge = per_call_us(lambda i: coverage.edge_minus_frame_kernel(kept[i][1], frames[i][0], cov), idx)
    rows.append(("coverage.edge_minus_frame_kernel", us))
    us, beliefs = per_call_us(lambda i: _path_beliefs(kept[i][0], edge[i][0], frames[i][0], state), idx)
    rows.append(("tree._path_beliefs", us))
    rows.append(("reward.look_kernel, twice", per_call_us(
        lambda i: (look_kernel(beliefs[i][0], edge[i][1], look), look_kernel(beliefs[i][1], frames[i][1], look)), idx)[0]))
    rows.append(("tigris._dominated", per_call_us(
        lambda x: _dominated(t.pose, t.cost_m, t.reward, t.size, x[1][-1], search.prune_m, np.inf, -np.inf), kept)[0]))
    rows.append(("tigris._extend_kernel (the whole extension)", per_call_us(
        lambda p: _extend_kernel(p[0], p[1], t.pose, t.cost_m, t.reward, t.size, search._steer, search._area,
                                 search._margin_m, float(search.prune_m), True, cov, look, state), pairs)[0]))
    print(f"scenario {args.seed}, tree of {t.size} nodes after {args.planning_iterations} iterations; {len(pairs)} extensions, "
          f"{len(kept)} steered inside the area, {np.mean([len(c) for c, _ in swept]):.0f} swept cells each")
    for name, us in rows:
        print(f"{name:58s} {us:7.1f} us")


if __name__ == "__main__":
    main()
