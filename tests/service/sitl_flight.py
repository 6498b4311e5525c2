"""Test helpers: the SITL as its own process, a UDP relay with faults, and the service's settings."""

from __future__ import annotations

import select
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import yaml
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tigris_companion.config import DEFAULT_MISSION, load_mission
from tigris_companion.free_ports import free_udp_port  # the flight tests take it from here

REPO = Path(__file__).resolve().parents[2]


def short_mission(tmp_path: Path, budget_m: float = 3000.0, terrain: dict | None = None) -> Path:
    """The default mission with a short budget and a quick planner (and a `terrain:` section when given)."""
    data = yaml.safe_load(DEFAULT_MISSION.read_text())
    data["vehicle"]["budget_m"] = budget_m
    if terrain is not None:
        data["terrain"] = terrain
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    load_mission(path)  # still valid
    return path


def settings_yaml(mission: Path, data_dir: Path, mavlink_port: int, obs_port: int, **over) -> str:
    doc = {
        "link": {"url": f"udpout:127.0.0.1:{mavlink_port}", "autopilot": "ardupilot", "link_timeout_s": 3.0},
        "mission_file": str(mission),
        "data_dir": str(data_dir),
        "observations": {"url": f"udp:127.0.0.1:{obs_port}"},
        "replanning": {"period_s": 40.0, "min_interval_s": 5.0, "planning_time_s": 1.0, "upload_time_s": 2.0},
        "control": {"may_set_auto": True, "end_action": "loiter"},
        "shutdown": {"graceful_timeout_s": 5.0},
    }
    for dotted, value in over.items():
        *parents, leaf = dotted.split("__")
        node = doc
        for key in parents:
            node = node.setdefault(key, {})
        node[leaf] = value
    return yaml.safe_dump(doc, sort_keys=False)


class Sitl:
    """`tigris-companion sitl` in its own process, listening on udpin:127.0.0.1:PORT."""

    def __init__(self, mission: Path, tmp_path: Path, obs_port: int, speedup: float = 10.0, seed: int = 3,
                 targets: int = 1):
        self.port = free_udp_port()
        self.truth_log = tmp_path / "truth.jsonl"
        self.log = open(tmp_path / "sitl.log", "wb")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tigris_companion.cli", "sitl", "--mission", str(mission),
             "--mavlink", f"udpin:127.0.0.1:{self.port}", "--observations", f"udp:127.0.0.1:{obs_port}",
             "--speedup", str(speedup), "--seed", str(seed), "--targets", str(targets),
             "--truth-log", str(self.truth_log)],
            stdout=self.log, stderr=subprocess.STDOUT, cwd=REPO)

    def close(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.log.close()


class Relay:
    """A UDP relay between the service (udpout to `port`) and the SITL, with a blackout and injection.

    Without `vehicle_port` it drops what the service sends until `vehicle_port` is set (the SITL
    started). `repeat_until_answered`: until the vehicle first answers, the service's last datagram
    (its HEARTBEAT) goes to the vehicle again every 20 ms, so that a SITL, which answers only a
    peer it heard, hears the service at its first simulated step instead of up to a second later
    (10 simulated seconds) at the service's next heartbeat."""

    REPEAT_S = 0.02

    def __init__(self, vehicle_port: int | None = None, repeat_until_answered: bool = False):
        self.vehicle_port = vehicle_port
        self._repeat: bytes | None = None  # the service's last datagram, while the vehicle never answered
        self._repeating = repeat_until_answered
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind(("127.0.0.1", 0))
        self.port = self.front.getsockname()[1]
        self._service: tuple[str, int] | None = None
        self._blackout_until = 0.0
        self.dropped = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        self._mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)  # a ground station

    @property
    def vehicle(self) -> tuple[str, int] | None:
        return None if self.vehicle_port is None else ("127.0.0.1", self.vehicle_port)

    def blackout(self, seconds: float) -> None:
        self._blackout_until = time.monotonic() + seconds

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.front, self.back], [], [], self.REPEAT_S if self._repeating else 0.05)
            for sock in ready:
                try:
                    data, addr = sock.recvfrom(65535)
                except OSError:
                    continue
                if time.monotonic() < self._blackout_until:
                    self.dropped += 1
                    continue
                if sock is self.front:
                    self._service = addr
                    self._repeat = data
                    if self.vehicle is not None:
                        self.back.sendto(data, self.vehicle)
                elif self._service is not None:
                    self._repeating = False  # the vehicle answered
                    self.front.sendto(data, self._service)
            if not ready and self._repeating and self._repeat is not None and self.vehicle is not None:
                self.back.sendto(self._repeat, self.vehicle)

    def gcs_set_mode(self, custom_mode: int) -> None:
        """An operator's ground station commands a mode (DO_SET_MODE) straight to the vehicle."""
        msg = self._mav.command_long_encode(1, 1, 176, 0, 1, float(custom_mode), 0, 0, 0, 0, 0)
        self.back.sendto(msg.pack(self._mav), self.vehicle)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.front.close()
        self.back.close()


class FirstPlanGate:
    """The camera feed from the SITL (to `port`) to the service's `service_port`, held until `open()`
    (then sent on in order, and every later frame as it comes)."""

    def __init__(self, service_port: int):
        self.service = ("127.0.0.1", service_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.held: list[bytes] = []
        self.released = 0  # frames held, then sent on at `open()`
        self._open = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def is_open(self) -> bool:
        return self._open.is_set()

    def open(self) -> None:
        self._open.set()

    def _run(self) -> None:
        while not self._stop.is_set():
            if self._open.is_set() and self.held:
                self.released = len(self.held)
                for data in self.held:
                    self.sock.sendto(data, self.service)
                self.held = []
            if not select.select([self.sock], [], [], 0.02)[0]:
                continue
            try:
                data, _ = self.sock.recvfrom(65535)
            except OSError:
                continue
            if self._open.is_set() and not self.held:
                self.sock.sendto(data, self.service)
            else:
                self.held.append(data)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.sock.close()


def events(run_root: Path) -> list[dict]:
    import json

    out = []
    for path in sorted(run_root.glob("*/events.jsonl")):
        out += [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return out
