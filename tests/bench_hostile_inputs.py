"""Time every class of hostile input (issue 15) through the real parsers and commands (a benchmark, not a test).

    nice -n 10 .venv/bin/python tests/bench_hostile_inputs.py

Prints one row per input: what it is, the outcome (accepted / the first problem of the
ConfigError / the exit code of the command) and the wall time. Exits 1 if any input raised
anything but a ConfigError, was accepted where it should be refused, or took over 10 s.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import tempfile
import time
from collections.abc import Callable
from contextlib import redirect_stderr, redirect_stdout
from io import StringIO
from pathlib import Path

import numpy as np
import yaml

from tigris_companion import geometry
from tigris_companion.autopilot.plan_file import load_plan
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.cli import main as cli_main
from tigris_companion.config import DEFAULT_MISSION, MAX_POLYGON_VERTICES, load_mission, parse_mission
from tigris_companion.errors import ConfigError, ExitCode
from tigris_companion.service.settings import load_settings
from tigris_companion.testing.plan_builders import plan_dict, write_plan_and_mission

HERE = Path(__file__).resolve().parent
LIMIT_S = 10.0
rows: list[tuple[str, str, float, bool]] = []


def run(name: str, expect_accept: bool, fn: Callable[[], object]) -> None:
    t0 = time.perf_counter()
    try:
        out = fn()
        code = out if isinstance(out, int) and not isinstance(out, bool) else None
        outcome, accepted = ("accepted" if code is None else f"exit {code}"), code in (None, 0)
    except ConfigError as err:
        outcome, accepted = f"refused: {err.problems[0]}", False
    except Exception as err:  # noqa: BLE001 - this is what the benchmark exists to catch
        outcome, accepted = f"CRASH {type(err).__name__}: {err}", None
    dt = time.perf_counter() - t0
    ok = accepted is not None and accepted == expect_accept and dt <= LIMIT_S
    rows.append((name, outcome.replace("\n", " ")[:110], dt, ok))


def quiet(fn: Callable[[], int]) -> Callable[[], int]:
    def wrapped() -> int:
        with redirect_stdout(StringIO()), redirect_stderr(StringIO()):
            return fn()
    return wrapped


def corpus() -> None:
    for kind, load in (("mission", load_mission), ("settings", load_settings), ("plan", load_plan)):
        for path in sorted((HERE / "data" / "hostile" / kind).glob("*.*")):
            if path.suffix in (".yaml", ".json"):
                run(f"{kind}/{path.name}", path.name.startswith("accept-"), lambda p=path, f=load: f(p))


def generated(tmp: Path) -> None:
    base = DEFAULT_MISSION.read_text()
    big = tmp / "big.yaml"
    big.write_text(base + "#" * (2 << 20))
    run("mission: 2 MiB file", False, lambda: load_mission(big))
    ring = lambda n: np.column_stack([np.cos(t := np.linspace(0, 2 * math.pi, n, endpoint=False)), np.sin(t)]) * 2000.0
    for n in (3000, 10_000):
        data = yaml.safe_load(base)
        data["area"] = {"polygon_en_m": ring(n).tolist()}
        text = yaml.safe_dump(data)
        run(f"mission: area of {n} vertices", False, lambda t=text: parse_mission(t))
    circle = ring(MAX_POLYGON_VERTICES)
    run(f"self_intersection: {MAX_POLYGON_VERTICES}-vertex circle", True, lambda: geometry.self_intersection(circle))
    k = MAX_POLYGON_VERTICES // 2  # a comb of long horizontal teeth: every edge overlaps every other in east
    comb = np.array([(x, y) for i in range(k) for x, y in (((0.0 if i % 2 else 1000.0), i), ((1000.0 if i % 2 else 0.0), i))])
    run(f"self_intersection: {len(comb)}-vertex comb (worst case)", True, lambda: geometry.self_intersection(comb))
    e, n = np.meshgrid(np.linspace(-2500, 2500, 1000), np.linspace(-2500, 2500, 1000))
    run(f"contains: 1e6 cells x {MAX_POLYGON_VERTICES} vertices", True, lambda: geometry.contains(circle, e.ravel(), n.ravel()))
    rng = np.random.default_rng(0)
    for where, half in (("20 km outside", 20_000.0), ("inside", 1400.0)):
        starts = rng.uniform(-half, half, size=(750, 2))
        run(f"safety: 750 legs {where} a {MAX_POLYGON_VERTICES}-vertex area", True,
            lambda s=starts: geometry.segments_beyond_margin_m(circle, s, np.roll(s, -1, axis=0), margin_m=150.0))
    data = yaml.safe_load(base)
    data["grid"]["cell_size_m"] = 4.6  # just under 1e6 cells over the default area
    text = yaml.safe_dump(data)
    run("mission: ~1e6 cells, parse + BeliefGrid", True, lambda: BeliefGrid.from_mission(parse_mission(text)))


def commands(tmp: Path) -> None:
    good = write_plan_and_mission(tmp, plan_dict(), name="good.json")
    run("mission command: honest plan", True, quiet(lambda: cli_main(["mission", str(good), "--out", str(tmp / "g.plan")])))
    same = plan_dict()
    same["path"]["poses_enu"] = [[0.0, 0.0, 120.0, 0.0]] * 100_000
    same["path"]["geodetic"] = None
    p = write_plan_and_mission(tmp, same, name="same.json")
    run("mission command: 100,000 identical poses", False, quiet(lambda: cli_main(["mission", str(p), "--out", str(tmp / "s.plan")])))
    line = plan_dict()
    xs = np.linspace(-1400.0, 1400.0, 100_000)
    line["path"]["poses_enu"] = np.column_stack([xs, np.zeros_like(xs), np.full_like(xs, 120.0), np.zeros_like(xs)]).tolist()
    line["path"]["geodetic"] = None
    p = write_plan_and_mission(tmp, line, name="line.json")
    run("mission command: 100,000-pose straight", True, quiet(lambda: cli_main(["mission", str(p), "--out", str(tmp / "l.plan")])))
    for what, edit in (("enlarged area + path 47 km away", lambda d: (d["area"].update(polygon_en_m=[[-9e4, -9e4], [9e4, -9e4], [9e4, 9e4], [-9e4, 9e4]]),
                                                                    [q.__setitem__(0, q[0] + 47e3) for q in d["path"]["poses_enu"]])),
                       ("band from 0 m + path at 1 m", lambda d: (d["vehicle"].update(altitude_agl_m={"min": 0.0, "max": 5000.0}),
                                                                  [q.__setitem__(2, 1.0) for q in d["path"]["poses_enu"]])),
                       ("airspeed 1e6 m/s, turn radius 0", lambda d: d["vehicle"].update(airspeed_m_s=1e6, min_turn_radius_m=1e-9))):
        p = write_plan_and_mission(tmp, plan_dict(), name="edited.json")
        doc = json.loads(p.read_text())
        edit(doc)
        doc["path"]["geodetic"] = None
        p.write_text(json.dumps(doc))
        out = tmp / "e.plan"
        code = quiet(lambda: cli_main(["mission", str(p), "--out", str(out)]))
        # refused, or exported with the mission file's airspeed and turn radius
        expect_accept = what.startswith("airspeed")
        run(f"mission command: edited plan, {what}", expect_accept, code)
        if expect_accept:
            items = json.loads(out.read_text())["mission"]["items"]
            assert next(i for i in items if i["command"] == 178)["params"][1] == 20.0
    p = write_plan_and_mission(tmp, plan_dict(), name="changed.json")
    mission = tmp / "changed.mission.yaml"
    mission.write_text(mission.read_text() + "\n# edited\n")
    run("mission command: mission file changed since the plan", False,
        quiet(lambda: cli_main(["mission", str(p), "--out", str(tmp / "c.plan")])))
    assert hashlib.sha256(mission.read_bytes()).hexdigest() != json.loads(p.read_text())["mission_sha256"]


def main() -> int:
    with tempfile.TemporaryDirectory() as d:
        corpus()
        generated(Path(d))
        commands(Path(d))
    width = max(len(r[0]) for r in rows)
    for name, outcome, dt, ok in rows:
        print(f"{'ok ' if ok else 'BAD'} {dt:7.3f} s  {name:<{width}}  {outcome}")
    bad = [r for r in rows if not r[3]]
    slowest = max(rows, key=lambda r: r[2])
    print(f"\n{len(rows)} inputs, {len(bad)} bad; slowest {slowest[2]:.2f} s ({slowest[0]}); limit {LIMIT_S:g} s")
    return int(ExitCode.FAILURE) if bad else 0


if __name__ == "__main__":
    sys.exit(main())
