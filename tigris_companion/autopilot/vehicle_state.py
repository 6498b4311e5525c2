"""What the companion knows about the vehicle, and how fresh each part is (pure).

``VehicleState.update(message, now_s)`` folds in HEARTBEAT, GLOBAL_POSITION_INT, ATTITUDE,
VFR_HUD, HOME_POSITION, MISSION_CURRENT, MISSION_ITEM_REACHED, STATUSTEXT, TERRAIN_REPORT and the
wind (ArduPilot's WIND, PX4's WIND_COV: autopilot/wind.py). Every group
remembers when it was last set; ``age_s(group, now_s)`` says how old it is. NaN/inf values
are ignored (the previous value stays) and counted in ``nan_values``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from tigris_companion.autopilot.dialect import DIALECTS, dialect_for_heartbeat
from tigris_companion.autopilot.mavlink_ids import INT_DEG_SCALE, MAV_MODE_FLAG_SAFETY_ARMED
from tigris_companion.autopilot.messages import Message
from tigris_companion.autopilot.wind import Wind, wind_from_ardupilot, wind_from_px4


def autopilot_kind(autopilot: int) -> str:
    """The dialect name (``ardupilot``, ``px4``) of HEARTBEAT.autopilot, or ``other``."""
    known = dialect_for_heartbeat(autopilot)
    return "other" if known is None else known.name


def mode_name(kind: str, custom_mode: int) -> str:
    known = DIALECTS.get(kind)
    return f"MODE({custom_mode})" if known is None else known.mode_names(custom_mode)


def _finite(*values: float) -> bool:
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


@dataclass
class VehicleState:
    """The latest vehicle facts, each group stamped with the time it was set [s]."""

    kind: str | None = None  # ardupilot | px4 | other
    vehicle_type: int | None = None
    custom_mode: int | None = None
    base_mode: int | None = None
    armed: bool | None = None
    system_status: int | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_amsl_m: float | None = None
    alt_rel_m: float | None = None
    velocity_ned_m_s: tuple[float, float, float] | None = None
    roll_rad: float | None = None
    pitch_rad: float | None = None
    yaw_rad: float | None = None  # NED yaw from ATTITUDE: 0 = north, clockwise
    airspeed_m_s: float | None = None
    groundspeed_m_s: float | None = None
    heading_deg: float | None = None
    climb_m_s: float | None = None
    throttle_pct: float | None = None
    home_lat_deg: float | None = None
    home_lon_deg: float | None = None
    home_alt_amsl_m: float | None = None
    mission_seq: int | None = None
    mission_total: int | None = None
    last_item_reached: int | None = None
    terrain_spacing_m: int | None = None  # TERRAIN_REPORT.spacing: 0 when the autopilot has no terrain data here
    terrain_pending: int | None = None  # TERRAIN_REPORT.pending: grid blocks it still waits for
    wind: Wind | None = None  # the autopilot's wind estimate (autopilot/wind.py)
    statustexts: deque = field(default_factory=lambda: deque(maxlen=20))
    nan_values: int = 0
    updated_s: dict[str, float] = field(default_factory=dict)

    @property
    def mode(self) -> str | None:
        if self.kind is None or self.custom_mode is None:
            return None
        return mode_name(self.kind, self.custom_mode)

    def age_s(self, group: str, now_s: float) -> float:
        """Seconds since ``group`` (heartbeat, position, attitude, vfr_hud, home, mission_current,
        item_reached, statustext, terrain, wind) was last set; inf if never."""
        t = self.updated_s.get(group)
        return math.inf if t is None else now_s - t

    def update(self, message: Message, now_s: float) -> bool:
        """Fold one message in; True if it was one this state tracks."""
        handler = getattr(self, f"_on_{message.name.lower()}", None)
        if handler is None:
            return False
        handler(message.fields, now_s)
        return True

    def _stamp(self, group: str, now_s: float) -> None:
        self.updated_s[group] = now_s

    def _on_heartbeat(self, f, now_s: float) -> None:
        self.kind = autopilot_kind(int(f["autopilot"]))
        self.vehicle_type = int(f["type"])
        self.custom_mode = int(f["custom_mode"])
        self.base_mode = int(f["base_mode"])
        self.armed = bool(self.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
        self.system_status = int(f["system_status"])
        self._stamp("heartbeat", now_s)

    def _on_global_position_int(self, f, now_s: float) -> None:
        self.lat_deg = f["lat"] / INT_DEG_SCALE
        self.lon_deg = f["lon"] / INT_DEG_SCALE
        self.alt_amsl_m = f["alt"] / 1000.0
        self.alt_rel_m = f["relative_alt"] / 1000.0
        self.velocity_ned_m_s = (f["vx"] / 100.0, f["vy"] / 100.0, f["vz"] / 100.0)
        self._stamp("position", now_s)

    def _on_attitude(self, f, now_s: float) -> None:
        if not _finite(f["roll"], f["pitch"], f["yaw"]):
            self.nan_values += 1
            return
        self.roll_rad, self.pitch_rad, self.yaw_rad = float(f["roll"]), float(f["pitch"]), float(f["yaw"])
        self._stamp("attitude", now_s)

    def _on_vfr_hud(self, f, now_s: float) -> None:
        values = (f["airspeed"], f["groundspeed"], f["climb"])
        if not _finite(*values):
            self.nan_values += 1
            return
        self.airspeed_m_s, self.groundspeed_m_s, self.climb_m_s = (float(v) for v in values)
        self.heading_deg = float(f["heading"])
        self.throttle_pct = float(f["throttle"])
        self._stamp("vfr_hud", now_s)

    def _on_home_position(self, f, now_s: float) -> None:
        self.home_lat_deg = f["latitude"] / INT_DEG_SCALE
        self.home_lon_deg = f["longitude"] / INT_DEG_SCALE
        self.home_alt_amsl_m = f["altitude"] / 1000.0
        self._stamp("home", now_s)

    def _on_mission_current(self, f, now_s: float) -> None:
        self.mission_seq = int(f["seq"])
        total = f.get("total", 0)
        self.mission_total = int(total) if total not in (0, 0xFFFF) else None
        self._stamp("mission_current", now_s)

    def _on_mission_item_reached(self, f, now_s: float) -> None:
        self.last_item_reached = int(f["seq"])
        self._stamp("item_reached", now_s)

    def _on_terrain_report(self, f, now_s: float) -> None:
        self.terrain_spacing_m, self.terrain_pending = int(f["spacing"]), int(f["pending"])
        self._stamp("terrain", now_s)

    def _on_wind(self, f, now_s: float) -> None:
        self._wind(wind_from_ardupilot(float(f["direction"]), float(f["speed"]), float(f["speed_z"])), now_s)

    def _on_wind_cov(self, f, now_s: float) -> None:
        self._wind(wind_from_px4(float(f["wind_x"]), float(f["wind_y"])), now_s)

    def _wind(self, wind: Wind, now_s: float) -> None:
        if not _finite(wind.north_m_s, wind.east_m_s):
            self.nan_values += 1
            return
        self.wind = wind
        self._stamp("wind", now_s)

    def has_terrain_data(self, now_s: float, max_age_s: float) -> bool:
        """ArduPilot reports terrain data under the aircraft and none pending (AP_Terrain::send_terrain_report:
        spacing is nonzero only where it has data; pending counts the grid blocks it still waits for)."""
        return (self.age_s("terrain", now_s) <= max_age_s and bool(self.terrain_spacing_m)
                and self.terrain_pending == 0)

    def _on_statustext(self, f, now_s: float) -> None:
        text = f["text"]
        if isinstance(text, bytes):
            text = text.decode("utf-8", "replace")
        self.statustexts.append((now_s, int(f["severity"]), text.rstrip("\x00")))
        self._stamp("statustext", now_s)
