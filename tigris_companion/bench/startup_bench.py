"""Start-up time of `serve` to READY=1 and the resident memory of the service, against the SITL.

    python -m tigris_companion.bench.startup_bench [--run-s 60] [--cold]

Starts the SITL (the [sitl] extra) on a loopback port and lets it fly for a few seconds, then
starts `tigris-companion serve` as systemd would: with NOTIFY_SOCKET on a datagram socket this
process reads. Prints the wall time from the service's start to READY=1 (the vehicle known:
heartbeat, position, home), the resident memory (VmRSS) of the service's processes (the main
process and its planner worker) at READY, and the peak of their summed VmRSS over `--run-s`
seconds after READY (first plan, upload, replans; sampled every 0.5 s), each one's
high-water mark (VmHWM), and from the run's event log the plans, the uploads and the time of the
first upload. `--cold` gives the service an empty numba cache (NUMBA_CACHE_DIR), so
its first plan compiles the kernels, as after an install without warming the cache. Linux only
(/proc).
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

from tigris_companion.config import DEFAULT_MISSION
from tigris_companion.extras import require_extra
from tigris_companion.free_ports import free_udp_ports

SITL_SETTLE_S = 3.0  # the SITL's aircraft is airborne and streaming before the service starts
READY_TIMEOUT_S = 120.0
SAMPLE_S = 0.5


def _settings_yaml(port: int, feed_port: int, data_dir: Path) -> str:
    return json.dumps({  # JSON is YAML
        "link": {"url": f"udpout:127.0.0.1:{port}", "autopilot": "ardupilot", "link_timeout_s": 3.0},
        "mission_file": str(DEFAULT_MISSION), "data_dir": str(data_dir),
        "observations": {"url": f"udp:127.0.0.1:{feed_port}"},
        "replanning": {"period_s": 30.0, "min_interval_s": 5.0, "planning_time_s": 2.0, "upload_time_s": 2.0},
        "control": {"may_set_auto": True, "may_retake_control": False, "end_action": "loiter"},
    })


def _status_kb(pid: int, key: str) -> int:
    """A `kB` field of /proc/PID/status (0 once the process is gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1])
    except (OSError, ValueError):
        pass
    return 0


def _tree(pid: int) -> list[int]:
    """The process and its descendants."""
    found, todo = [], [pid]
    while todo:
        p = todo.pop()
        found.append(p)
        try:
            for task in Path(f"/proc/{p}/task").iterdir():
                todo += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return found


def measure(run_s: float, cold: bool) -> dict[str, float]:
    """One SITL and one service; the figures described in the module docstring."""
    require_extra("sitl")
    port, feed_port = free_udp_ports(2)
    with tempfile.TemporaryDirectory() as tmp, socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as notify:
        tmp_path = Path(tmp)
        notify.bind(str(tmp_path / "notify.sock"))
        settings = tmp_path / "companion.json"
        settings.write_text(_settings_yaml(port, feed_port, tmp_path / "runs"))
        env = {**os.environ, "NOTIFY_SOCKET": str(tmp_path / "notify.sock")}
        if cold:
            env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba-cache")
        sitl = subprocess.Popen([sys.executable, "-m", "tigris_companion.cli", "sitl", "--mavlink", f"udpin:127.0.0.1:{port}",
                                 "--observations", f"udp:127.0.0.1:{feed_port}"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        serve = None
        try:
            time.sleep(SITL_SETTLE_S)
            t0, t0_unix_s = time.monotonic(), time.time()
            serve = subprocess.Popen([sys.executable, "-m", "tigris_companion.cli", "serve", "--config", str(settings)],
                                     env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            notify.settimeout(READY_TIMEOUT_S)
            while b"READY=1" not in notify.recv(4096).split(b"\n"):
                pass
            ready_s = time.monotonic() - t0
            rss_at_ready_kb = sum(_status_kb(p, "VmRSS") for p in _tree(serve.pid))
            peak_kb, hwm_kb = rss_at_ready_kb, {}
            end = time.monotonic() + run_s
            while time.monotonic() < end and serve.poll() is None:
                pids = _tree(serve.pid)
                peak_kb = max(peak_kb, sum(_status_kb(p, "VmRSS") for p in pids))
                hwm_kb.update({p: max(hwm_kb.get(p, 0), _status_kb(p, "VmHWM")) for p in pids})
                time.sleep(SAMPLE_S)
            events = [json.loads(line) for path in (tmp_path / "runs").glob("*/events.jsonl")
                      for line in path.read_text().splitlines()]
        finally:
            for proc in (serve, sitl):
                if proc is not None and proc.poll() is None:
                    proc.send_signal(signal.SIGTERM)
                    try:
                        proc.wait(15)
                    except subprocess.TimeoutExpired:
                        proc.kill()
    uploads = [e["unix_s"] - t0_unix_s for e in events if e["event"] == "uploaded"]
    return {"ready_s": round(ready_s, 2), "first_upload_s": round(uploads[0], 2) if uploads else None,
            "plans": sum(e["event"] == "planned" for e in events), "uploads": len(uploads), "rss_at_ready_mb": round(rss_at_ready_kb / 1024, 1),
            "peak_rss_sum_mb": round(peak_kb / 1024, 1), "processes": len(hwm_kb),
            "vm_hwm_mb": sorted((round(v / 1024, 1) for v in hwm_kb.values()), reverse=True)}


def main(argv: list[str] | None = None) -> int:
    """Run the measurement and print its figures as JSON."""
    parser = argparse.ArgumentParser(prog="python -m tigris_companion.bench.startup_bench",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--run-s", type=float, default=60.0, help="how long to sample memory after READY [s] (default 60)")
    parser.add_argument("--cold", action="store_true", help="an empty numba cache: the first plan compiles")
    args = parser.parse_args(argv)
    print(json.dumps(measure(args.run_s, args.cold)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
