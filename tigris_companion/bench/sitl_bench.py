"""SITL real-time factor: simulated seconds per wall second of ``tigris-companion sitl --speedup max``.

    python -m tigris_companion.bench.sitl_bench [--sim-s 600] [--runs 3] [--target 20]

Runs the SITL as its own process, as the service meets it (this module does not import
``sitl/``): the default mission, the autopilot flying (LOITER at the start, then AUTO around a
1.6 km square uploaded by this process), the camera at 2 frames per simulated second on the
observation feed, the truth log written. This process is the MAVLink peer: it listens on
``udpin``, answers the SITL's HEARTBEAT by asking for 5 Hz position and attitude and 2 Hz
VFR_HUD, uploads the mission and switches to AUTO, and counts what arrives.

The factor is measured from the vehicle's own clock: the GLOBAL_POSITION_INT ``time_boot_ms``
advance between the first and the last message over the wall time between their arrival, so
process start-up and JSBSim loading are excluded. Prints a Markdown table; exits 1 if the
median is below ``--target``.
"""

from __future__ import annotations

import argparse
import math
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.dialect import ARDUPILOT
from tigris_companion.autopilot.mavlink_ids import MavCmd, MavFrame, MsgId
from tigris_companion.autopilot.messages import MissionItem
from tigris_companion.autopilot.mission_protocol import MissionUploader
from tigris_companion.config import load_mission

SIDE_M = 1600.0
RATES_HZ = {MsgId.GLOBAL_POSITION_INT: 5.0, MsgId.ATTITUDE: 5.0, MsgId.VFR_HUD: 2.0}
AUTO = ARDUPILOT.auto_mode  # the SITL flies as an ArduPlane


def _square_items(mission) -> list[MissionItem]:
    origin = mission.origin.geo()
    s = mission.vehicle.start
    corners = [(s.north_m + SIDE_M, s.east_m), (s.north_m + SIDE_M, s.east_m + SIDE_M),
               (s.north_m, s.east_m + SIDE_M), (s.north_m, s.east_m)] * 10
    items = [MissionItem(seq=0, command=int(MavCmd.NAV_WAYPOINT), frame=int(MavFrame.GLOBAL),
                         x=round(origin.lat_deg * 1e7), y=round(origin.lon_deg * 1e7), z=origin.alt_amsl_m)]
    for k, (north, east) in enumerate(corners, start=1):
        lat, lon, _ = origin.to_geodetic(east, north, 0.0)
        items.append(MissionItem(seq=k, command=int(MavCmd.NAV_WAYPOINT), frame=int(MavFrame.GLOBAL_RELATIVE_ALT_INT),
                                 param2=30.0, x=round(float(lat) * 1e7), y=round(float(lon) * 1e7), z=s.alt_agl_m))
    return items


def run_once(sim_s: float) -> dict[str, float]:
    """One SITL process for sim_s simulated seconds; returns its real-time factor and counts."""
    mission = load_mission()
    items = _square_items(mission)
    with tempfile.TemporaryDirectory() as tmp, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as feed, \
            Link.open("udpin:127.0.0.1:0", source_system=1, source_component=191) as peer:
        feed.bind(("127.0.0.1", 0))
        feed.setblocking(False)
        cmd = [sys.executable, "-m", "tigris_companion.cli", "sitl", "--speedup", "max",
               "--duration-s", str(sim_s), "--mavlink", f"udpout:127.0.0.1:{peer.local_address[1]}",
               "--observations", f"udp:127.0.0.1:{feed.getsockname()[1]}",
               "--truth-log", str(Path(tmp) / "truth.jsonl")]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        first = last = None
        messages = frames = 0
        uploader: MissionUploader | None = None
        auto_sent = in_auto = False
        try:
            while proc.poll() is None:
                for m in peer.poll():
                    messages += 1
                    if m.name == "HEARTBEAT" and uploader is None:
                        for mid, hz in RATES_HZ.items():
                            peer.send("COMMAND_LONG", target_system=1, target_component=1,
                                      command=int(MavCmd.SET_MESSAGE_INTERVAL),
                                      param1=float(mid), param2=1e6 / hz)
                        uploader = MissionUploader(items, target_system=1, target_component=1)
                        peer.send_all(uploader.start(peer.clock()))
                    elif uploader is not None and not uploader.done:
                        peer.send_all(uploader.handle(m, peer.clock()))
                    if m.name == "HEARTBEAT" and m["custom_mode"] == AUTO.custom_mode:
                        in_auto = True
                    if m.name == "GLOBAL_POSITION_INT":
                        stamp = (time.perf_counter(), m["time_boot_ms"] / 1000.0)
                        first = first or stamp
                        last = stamp
                if uploader is not None and not uploader.done:
                    peer.send_all(uploader.tick(peer.clock()))
                elif uploader is not None and uploader.succeeded and not auto_sent:
                    peer.send("COMMAND_LONG", target_system=1, target_component=1, command=int(MavCmd.DO_SET_MODE),
                              param1=float(AUTO.params[0]), param2=float(AUTO.params[1]))
                    auto_sent = True
                while True:
                    try:
                        feed.recv(65536)
                        frames += 1
                    except BlockingIOError:
                        break
                time.sleep(0.001)
        finally:
            if proc.poll() is None:
                proc.terminate()
                proc.wait(10)
        if proc.returncode != 0:
            raise RuntimeError(f"sitl exited {proc.returncode}: {proc.stderr.read().decode(errors='replace')}")
    if first is None or last is None or last[0] <= first[0]:
        raise RuntimeError("no GLOBAL_POSITION_INT received from the SITL")
    return {"rtf": (last[1] - first[1]) / (last[0] - first[0]), "messages": messages, "frames": frames,
            "auto": float(in_auto)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-s", type=float, default=600.0, help="simulated seconds per run (default 600)")
    parser.add_argument("--runs", type=int, default=3, help="runs (default 3)")
    parser.add_argument("--target", type=float, default=20.0, help="minimum median real-time factor (default 20)")
    args = parser.parse_args(argv)
    results = [run_once(args.sim_s) for _ in range(args.runs)]
    print(f"tigris-companion sitl --speedup max, {args.sim_s:.0f} simulated s per run, autopilot and camera running\n")
    print("| run | real-time factor | MAVLink messages received | feed datagrams | mission flown in AUTO |")
    print("|---|---|---|---|---|")
    for k, r in enumerate(results, start=1):
        print(f"| {k} | {r['rtf']:.0f}x | {r['messages']:.0f} | {r['frames']:.0f} | {'yes' if r['auto'] else 'no'} |")
    median = statistics.median(r["rtf"] for r in results)
    met = math.isfinite(median) and median >= args.target
    print(f"\nmedian {median:.0f}x; target >= {args.target:.0f}x: {'met' if met else 'NOT met'}")
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
