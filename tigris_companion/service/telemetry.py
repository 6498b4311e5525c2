"""Telemetry into the service's own records: pose history, distance flown, vehicle clock rate."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

from tigris_companion.autopilot.messages import Message
from tigris_companion.service.pose_history import PoseHistory

MAX_STEP_M = 500.0  # a jump larger than this between two positions is a glitch or a reset, not flight


class Odometer:
    """Distance flown [m], summed from successive positions while `counting`: horizontal, or with
    `climbs` (over a mission's terrain, where the aircraft climbs and descends with the ground) the
    path's length in three dimensions, so that the climbs count against the budget. With
    `airspeed_m_s` (a budget in flight time) it counts air metres instead: the airspeed times the
    vehicle time between positions, whatever the wind did to the ground speed."""

    def __init__(self, flown_m: float = 0.0, climbs: bool = False, airspeed_m_s: float | None = None):
        self.flown_m = flown_m
        self.counting = False
        self.climbs = climbs
        self.airspeed_m_s = airspeed_m_s
        self._last: tuple[float, float, float, float] | None = None

    def add(self, east_m: float, north_m: float, alt_m: float = 0.0, time_s: float = 0.0) -> None:
        """A position [m] at vehicle time `time_s`; `alt_m` (any fixed datum) counts only with `climbs`, the
        time only with `airspeed_m_s` (a clock that goes back, a restart, adds nothing)."""
        if self._last is not None and self.counting:
            if self.airspeed_m_s is not None:
                self.flown_m += self.airspeed_m_s * max(time_s - self._last[3], 0.0)
            else:
                step = math.hypot(east_m - self._last[0], north_m - self._last[1])
                if self.climbs:
                    step = math.hypot(step, alt_m - self._last[2])
                if step <= MAX_STEP_M:
                    self.flown_m += step
        self._last = (east_m, north_m, alt_m, time_s)


class ClockRate:
    """Vehicle seconds per wall second over a sliding window (1 on a real aircraft)."""

    def __init__(self, window_s: float = 10.0):
        self.window_s = window_s
        self._samples: deque[tuple[float, float]] = deque()

    def add(self, wall_s: float, vehicle_s: float) -> None:
        if self._samples and vehicle_s < self._samples[-1][1]:
            self._samples.clear()  # the vehicle's clock went back: it restarted
        self._samples.append((wall_s, vehicle_s))
        while len(self._samples) > 2 and wall_s - self._samples[0][0] > self.window_s:
            self._samples.popleft()

    @property
    def rate(self) -> float:
        if len(self._samples) < 2:
            return 1.0
        (w0, v0), (w1, v1) = self._samples[0], self._samples[-1]
        return (v1 - v0) / (w1 - w0) if w1 - w0 > 0.5 else 1.0


class Telemetry:
    """Folds MAVLink messages into the pose history, the odometer and the clock rate."""

    def __init__(self, history: PoseHistory, odometer: Odometer, wall_clock: Callable[[], float]):
        self.history = history
        self.odometer = odometer
        self.rate = ClockRate()
        self._wall = wall_clock

    def on_message(self, m: Message) -> None:
        f = m.fields
        if m.name == "SYSTEM_TIME":
            if f["time_unix_usec"] > 0:
                self.history.add_system_time(int(f["time_unix_usec"]), int(f["time_boot_ms"]))
        elif m.name == "GLOBAL_POSITION_INT":
            if f["lat"] == 0 and f["lon"] == 0:
                return  # no fix yet
            lat, lon = f["lat"] / 1e7, f["lon"] / 1e7
            self.history.add_position(int(f["time_boot_ms"]), lat, lon, f["relative_alt"] / 1e3)
            east, north, _ = self.history.origin.to_enu(lat, lon, self.history.origin.alt_amsl_m)
            self.odometer.add(float(east), float(north), f["relative_alt"] / 1e3, f["time_boot_ms"] / 1e3)
            unix = self.history.unix_s(int(f["time_boot_ms"]))
            if unix is not None:
                self.rate.add(self._wall(), unix)
        elif m.name == "ATTITUDE":
            self.history.add_attitude(int(f["time_boot_ms"]), f["roll"], f["pitch"], f["yaw"])
        elif m.name == "HOME_POSITION":
            self.history.set_home_alt_amsl_m(f["altitude"] / 1e3)
