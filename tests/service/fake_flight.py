"""Test helpers: the service in-process against the independent test vehicle, placed about the mission.

`PlacedVehicle` is the test vehicle (tigris_companion/testing/fake_vehicle.py) reporting a position in the
mission's own frame, SYSTEM_TIME, and moving at a velocity the test sets. `FakeFlight` runs the
Supervisor against it with a real sd_notify socket, and records the start-up extensions, READY=1,
the watchdog pings and the companion heartbeats the vehicle heard.
"""

from __future__ import annotations

import math
import socket
import time
from collections.abc import Callable
from pathlib import Path

from tests.service.sitl_flight import free_udp_port, settings_yaml, short_mission
from tigris_companion.config import load_mission
from tigris_companion.service.notify import Notifier
from tigris_companion.service.run_store import RunStore
from tigris_companion.service.settings import parse_settings
from tigris_companion.service.supervisor import Supervisor
from tigris_companion.testing.fake_vehicle import FakeVehicle
from tigris_companion.testing.loopback import LossyUdpProxy

ARDUPLANE_AUTO, ARDUPLANE_LOITER = 10, 12
WATCHDOG_USEC = 1_000_000  # WATCHDOG=1 every 0.25 s (a quarter)
UNIT_WATCHDOG_S = 20.0  # deploy/tigris-companion.service WatchdogSec
EXTEND_S = 30.0  # what each EXTEND_TIMEOUT_USEC asks for (Notifier.alive's extend_s)


class PlacedVehicle(FakeVehicle):
    """The test vehicle at `east_m`, `north_m` about `origin` (a geo.Origin), 120 m up, flying `yaw_ned_rad`."""

    def __init__(self, origin, east_m: float, north_m: float, **kw):
        self.origin = origin
        self.east_m, self.north_m = east_m, north_m
        self.velocity_en_m_s = (0.0, 0.0)
        self._moved_s: float | None = None
        super().__init__(**kw)

    def _streams(self, t: float) -> None:
        if self._moved_s is not None:
            dt = t - self._moved_s
            self.east_m += self.velocity_en_m_s[0] * dt
            self.north_m += self.velocity_en_m_s[1] * dt
        self._moved_s = t
        ve, vn = self.velocity_en_m_s
        yaw_ned = math.atan2(ve, vn) if (ve or vn) else math.pi / 2
        lat, lon, _ = self.origin.to_geodetic(self.east_m, self.north_m, 0.0)
        home = self.origin.alt_amsl_m
        boot_ms = int(t * 1000) & 0xFFFFFFFF
        self.mav.system_time_send(int(time.time() * 1e6), boot_ms)
        self.mav.global_position_int_send(boot_ms, int(float(lat) * 1e7), int(float(lon) * 1e7),
                                          int((home + 120) * 1000), 120000, 0, 0, 0, int(math.degrees(yaw_ned) % 360 * 100))
        self.mav.attitude_send(boot_ms, 0.0, 0.02, yaw_ned, 0.0, 0.0, 0.0)
        self.mav.vfr_hud_send(20.0, 20.0, int(math.degrees(yaw_ned) % 360), 45, 120.0, 0.0)
        self.mav.mission_current_send(self.current_seq, len(self.mission), 0, 0)
        self.mav.home_position_send(int(self.origin.lat_deg * 1e7), int(self.origin.lon_deg * 1e7), int(home * 1000),
                                    0, 0, 0, [1, 0, 0, 0], 0, 0, 0)


class FakeFlight:
    """A Supervisor (in this process) against a PlacedVehicle; `fly(hook, until)` runs it."""

    def __init__(self, tmp_path: Path, *, east_m: float, north_m: float, budget_m: float = 3000.0,
                 faults=None, params: dict[str, float] | None = None, start_mode: int = ARDUPLANE_AUTO,
                 wall_limit_s: float = 120.0, worker=None, profile: str = "ardupilot", fly_item_s: float | None = None,
                 proxy: Callable[[tuple[str, int]], LossyUdpProxy] | None = None, terrain: dict | None = None,
                 **settings_over):
        self.mission_path = short_mission(tmp_path, budget_m, terrain)
        self.mission = load_mission(self.mission_path)
        self.vehicle = PlacedVehicle(self.mission.origin.geo(), east_m, north_m, profile=profile, faults=faults,
                                     params=params, stream_hz=10.0, fly_item_s=fly_item_s)
        self.vehicle.custom_mode = start_mode
        self.data_dir = tmp_path / "runs"
        port = int(self.vehicle.url.rsplit(":", 1)[1])
        self.proxy = None if proxy is None else proxy(("127.0.0.1", port)).start()  # a radio between them
        if self.proxy is not None:
            port = int(self.proxy.url.rsplit(":", 1)[1])
        settings_over.setdefault("link__autopilot", "ardupilot" if profile == "ardupilot" else "px4")
        settings_over.setdefault("replanning__period_s", None)
        text = settings_yaml(self.mission_path, self.data_dir, port, free_udp_port(), **settings_over)
        self.settings = parse_settings(text, "test settings")
        self.notify_path = str(tmp_path / "notify.sock")
        self.notify_sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.notify_sock.bind(self.notify_path)
        self.notify_sock.setblocking(False)
        self.extend_s: list[float] = []  # wall times an EXTEND_TIMEOUT_USEC arrived (before READY=1)
        self.ready_s: float | None = None  # wall time READY=1 arrived
        self.watchdog_s: list[float] = []  # wall times a WATCHDOG=1 arrived
        self.modes: list[int] = []  # the vehicle's mode, once per loop pass
        self.store = RunStore.create(self.data_dir, {"mission": self.mission.name})
        self.wall_limit_s = wall_limit_s
        self.sup = Supervisor(self.settings, self.mission, store=self.store, seed=1, worker=worker,
                              notifier=Notifier(self.notify_path, WATCHDOG_USEC), stop_requested=self._stop)
        self._until = lambda sup: False

    def _stop(self) -> bool:
        return time.monotonic() - self.t0 > self.wall_limit_s or self._until(self.sup)

    def _drain_notify(self) -> None:
        while True:
            try:
                data = self.notify_sock.recv(4096)
            except BlockingIOError:
                return
            now = time.monotonic()
            if b"EXTEND_TIMEOUT_USEC=" in data:
                self.extend_s.append(now)
            if b"READY=1" in data and self.ready_s is None:
                self.ready_s = now
            if b"WATCHDOG=1" in data:
                self.watchdog_s.append(now)

    def fly(self, until, hook=None):
        """Run until `until(sup)` (or the wall limit); returns the final state."""
        self._until = until
        self.t0 = time.monotonic()

        def step(sup):
            self._drain_notify()
            self.modes.append(self.vehicle.custom_mode)
            if hook is not None:
                hook(sup)

        self.vehicle.start()
        try:
            return self.sup.run(on_step=step)
        finally:
            self.sup.close()
            self.sup.notifier.close()
            self.vehicle.stop()
            if self.proxy is not None:
                self.proxy.stop()
            self.notify_sock.close()
            self.t1 = time.monotonic()
            self.wall_s = self.t1 - self.t0

    # systemd's rules: until READY=1 the start timeout, which each EXTEND_TIMEOUT_USEC renews; from
    # READY=1 on the watchdog. Before READY=1 (the planner worker's warm-up, longer on a busy machine)
    # no WATCHDOG=1 is due, so the watchdog's figures are taken from READY=1 on.

    def max_start_gap_s(self) -> float:
        """The longest wait for the next EXTEND_TIMEOUT_USEC or READY=1, from the start (inf: never READY)."""
        if self.ready_s is None:
            return float("inf")
        times = [self.t0] + self.extend_s + [self.ready_s]
        return max(b - a for a, b in zip(times, times[1:]))

    @property
    def watched_s(self) -> float:
        """How long the watchdog ran: from READY=1 to the end [s] (0 if never READY)."""
        return 0.0 if self.ready_s is None else self.t1 - self.ready_s

    def max_watchdog_gap_s(self) -> float:
        """The longest wait for the next WATCHDOG=1, from READY=1 (inf: never READY, or no WATCHDOG=1)."""
        if self.ready_s is None:
            return float("inf")
        times = [self.ready_s] + self.watchdog_s
        return max(b - a for a, b in zip(times, times[1:])) if len(times) > 1 else float("inf")
