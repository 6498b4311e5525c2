"""Where the SITL's time goes: its real-time factor layer by layer (in-process).

    python -m tigris_companion.sitl.rtf_layers [--sim-s 600]

The headline figure (the whole ``tigris-companion sitl`` process) is
``tigris_companion/bench/sitl_bench.py``; this breaks it down. Flies the default mission's
aircraft in AUTO around a 1.6 km square for ``--sim-s`` simulated seconds, never sleeping:

1. the JSBSim airframe's share: wall time spent inside ``JSBSimModel.step`` during row 2;
2. + the FlightController (L1, TECS, attitude loops) at 40 Hz;
3. + the simulated camera at 2 frames per simulated second (Bernoulli targets from the prior);
4. the whole session in-process: + MAVLink endpoint on a UDP loopback socket with a listening
   peer asking for 5 Hz position and attitude, + frames sent as UDP datagrams, + the truth log.
"""

from __future__ import annotations

import argparse
import socket
import sys
import tempfile
import time
from pathlib import Path

from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.mavlink_ids import MsgId
from tigris_companion.config import load_mission
from tigris_companion.sitl.flight_controller import MissionStep, Mode, StepKind
from tigris_companion.sitl.flight import Aircraft
from tigris_companion.sitl.runner import SitlSession, SitlSettings

SIDE_M = 1600.0


def _square(aircraft: Aircraft) -> list[MissionStep]:
    n0, e0, h = aircraft.nav.north_m, aircraft.nav.east_m, aircraft.nav.up_m
    corners = [(n0 + SIDE_M, e0), (n0 + SIDE_M, e0 + SIDE_M), (n0, e0 + SIDE_M), (n0, e0)]
    steps = [MissionStep(StepKind.WAYPOINT, north_m=n, east_m=e, alt_m=h) for n, e in corners]
    return [MissionStep(StepKind.HOME)] + steps * 20


def _timed(step, sim_seconds: float, sim_time) -> float:
    start_sim, start = sim_time(), time.perf_counter()
    while sim_time() - start_sim < sim_seconds:
        step()
    return (sim_time() - start_sim) / (time.perf_counter() - start)


def bench(sim_s: float) -> list[tuple[str, float]]:
    mission = load_mission()
    rows = []
    with tempfile.TemporaryDirectory() as tmp, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as feed:
        feed.bind(("127.0.0.1", 0))
        settings = SitlSettings(mavlink_url="udpin:127.0.0.1:0", speedup=None, seed=0,
                                observations_url=f"udp:127.0.0.1:{feed.getsockname()[1]}",
                                truth_log=Path(tmp) / "truth.jsonl")
        with SitlSession(mission, settings) as session:
            ac = session.aircraft
            ac.controller.set_mission(_square(ac))
            ac.controller.set_mode(Mode.AUTO)
            inner = {"s": 0.0}
            step = ac.model.step

            def timed_step(n: int = 1) -> None:
                t0 = time.perf_counter()
                step(n)
                inner["s"] += time.perf_counter() - t0

            ac.model.step = timed_step
            start_sim = ac.time_s
            rtf = _timed(ac.control_step, sim_s, lambda: ac.time_s)
            ac.model.step = step
            rows.append(("JSBSim airframe's share (time inside JSBSimModel.step)", (ac.time_s - start_sim) / inner["s"]))
            rows.append(("+ FlightController (40 Hz)", rtf))

            def with_camera():
                ac.control_step()
                if ac.time_s >= state["next"]:
                    state["next"] += 0.5
                    session.camera.capture(session.camera_pose(), session.rng)

            state = {"next": ac.time_s}
            rows.append(("+ simulated camera (2 frames/s)", _timed(with_camera, sim_s, lambda: ac.time_s)))
        with SitlSession(mission, settings) as session:
            ac = session.aircraft
            ac.controller.set_mission(_square(ac))
            ac.controller.set_mode(Mode.AUTO)
            peer = Link.open(session.link.local_url(), source_system=1, source_component=191)
            try:
                peer.send("HEARTBEAT", type=18, autopilot=8)
                for mid, hz in ((MsgId.GLOBAL_POSITION_INT, 5.0), (MsgId.ATTITUDE, 5.0), (MsgId.VFR_HUD, 2.0)):
                    peer.send("COMMAND_LONG", target_system=1, target_component=1, command=511,
                              param1=float(mid), param2=1e6 / hz)
                received = [0]

                def full():
                    session.step()
                    received[0] += len(peer.poll())

                rows.append(("whole session (+ MAVLink endpoint, feed, truth log)", _timed(full, sim_s, lambda: ac.time_s)))
                rows.append((f"  (peer received {received[0]} MAVLink messages)", float("nan")))
            finally:
                peer.close()
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-s", type=float, default=600.0, help="simulated seconds per configuration (default 600)")
    args = parser.parse_args(argv)
    print(f"SITL real-time factor by layer, {args.sim_s:.0f} simulated s per row, never sleeping\n")
    print("| configuration | real-time factor |")
    print("|---|---|")
    for name, rtf in bench(args.sim_s):
        print(f"| {name} | {'' if rtf != rtf else f'{rtf:.0f}x'} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
