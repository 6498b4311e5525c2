"""The service's watchdog through a lossy radio, as systemd sees it (a benchmark, not a test).

    python -m tigris_companion.bench.watchdog_bench [--loss 0.4] [--watchdog-s 5] [--sim-min 30] [--speedup 10]

Starts the SITL (the [sitl] extra) at ``--speedup``, a seeded lossy UDP proxy (``--loss`` each
way) in front of its MAVLink port, and `tigris-companion serve` as systemd runs it: NOTIFY_SOCKET
on a datagram socket this process reads, WATCHDOG_USEC for ``--watchdog-s``. The mission is the
embedded one with a budget for ``--sim-min`` minutes of flight. Prints, as JSON: the largest gap
between WATCHDOG=1 messages after READY=1 and the watchdog's half (the bound), whether the
service was still running at the end, else its exit code and last state (DONE and 0: the
mission flown; systemd restarts only a watchdog kill or a failure), and from the
run's event log the plans, the uploads, the stretches written and the failed transfers.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from tigris_companion.config import DEFAULT_MISSION
from tigris_companion.extras import require_extra
from tigris_companion.free_ports import free_udp_ports
from tigris_companion.testing.loopback import LossyUdpProxy


def _mission(path: Path, budget_m: float) -> Path:
    doc = yaml.safe_load(DEFAULT_MISSION.read_text())
    doc["vehicle"]["budget_m"] = budget_m
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def measure(loss: float, watchdog_s: float, sim_min: float, speedup: float, seed: int) -> dict:
    require_extra("sitl")
    sitl_port, feed_port = free_udp_ports(2)
    with tempfile.TemporaryDirectory() as tmp, socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as notify, \
            LossyUdpProxy(("127.0.0.1", sitl_port), loss=loss, seed=seed) as proxy:
        tmp_path = Path(tmp)
        notify.bind(str(tmp_path / "notify.sock"))
        mission = _mission(tmp_path / "mission.yaml", budget_m=20.0 * 60.0 * sim_min)
        settings = tmp_path / "companion.json"
        settings.write_text(json.dumps({  # JSON is YAML
            "link": {"url": proxy.url, "autopilot": "ardupilot"}, "mission_file": str(mission),
            "data_dir": str(tmp_path / "runs"), "observations": {"url": f"udp:127.0.0.1:{feed_port}"},
        }))
        env = {**os.environ, "NOTIFY_SOCKET": str(tmp_path / "notify.sock"), "WATCHDOG_USEC": str(int(watchdog_s * 1e6))}
        sitl = subprocess.Popen([sys.executable, "-m", "tigris_companion.cli", "sitl", "--mission", str(mission),
                                 "--mavlink", f"udpin:127.0.0.1:{sitl_port}", "--observations",
                                 f"udp:127.0.0.1:{feed_port}", "--speedup", str(speedup), "--seed", str(seed)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        serve = subprocess.Popen([sys.executable, "-m", "tigris_companion.cli", "serve", "--config", str(settings)],
                                 env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        pings: list[float] = []
        ready_s = None
        try:
            end = time.monotonic() + 60.0 * sim_min / speedup + 120.0  # the start-up and the flight
            notify.settimeout(1.0)
            while time.monotonic() < end and serve.poll() is None:
                try:
                    data = notify.recv(4096)
                except socket.timeout:
                    continue
                now = time.monotonic()
                if b"READY=1" in data and ready_s is None:
                    ready_s = now
                if b"WATCHDOG=1" in data:
                    pings.append(now)
            running = serve.poll() is None
            exit_code = serve.returncode
        finally:
            for proc in (serve, sitl):
                if proc.poll() is None:
                    proc.send_signal(signal.SIGTERM)
                    try:
                        proc.wait(15)
                    except subprocess.TimeoutExpired:
                        proc.kill()
        events = [json.loads(line) for path in (tmp_path / "runs").glob("*/events.jsonl")
                  for line in path.read_text().splitlines()]
    after = [t for t in pings if ready_s is not None and t >= ready_s]
    gaps = [b - a for a, b in zip(after, after[1:])]
    count = lambda name: sum(e["event"] == name for e in events)  # noqa: E731
    states = [e["state"] for e in events if e["event"] == "state"]
    return {"loss_each_way": loss, "watchdog_s": watchdog_s, "sim_min": sim_min, "speedup": speedup,
            "watchdog_pings": len(after), "largest_gap_s": round(max(gaps), 3) if gaps else None,
            "bound_s": watchdog_s / 2, "service_running_at_end": running,
            "exit_code": exit_code, "last_state": states[-1] if states else None,
            "plans": count("planned"), "uploads": count("uploaded"), "stretches": count("extended"),
            "failed_transfers": count("upload_failed"), "link_losses": count("link_lost")}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tigris_companion.bench.watchdog_bench",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--loss", type=float, default=0.4, help="loss each way (default 0.4)")
    parser.add_argument("--watchdog-s", type=float, default=5.0, help="WatchdogSec (default 5)")
    parser.add_argument("--sim-min", type=float, default=30.0, help="minutes of flight (default 30)")
    parser.add_argument("--speedup", type=float, default=10.0, help="the SITL's speed-up (default 10)")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    print(json.dumps(measure(args.loss, args.watchdog_s, args.sim_min, args.speedup, args.seed)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
