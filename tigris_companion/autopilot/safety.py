"""Safety checks run before anything is sent (pure). A violation raises ``SafetyError``.

- every positional item, every leg between consecutive positional items (the aircraft flies
  the straight line, and a chord across a concave area can leave it between two waypoints
  inside) and the whole final loiter circle inside the search area plus ``margin_m``;
- every altitude, converted to metres above the plan's ground (over a mission's terrain: above the
  DEM's ground at the item), inside ``[alt_min, alt_max]``;
- every DO_CHANGE_SPEED inside the airspeed band, every loiter radius at least the turn radius;
- the item count within the autopilot's limit;
- over a mission's terrain (its `terrain:` DEM), every waypoint, every leg (sampled every half DEM
  step, the altitude linear between its ends) and the loiter circle at least ``min_clearance_m``
  above the ground; a point where the ground is not known is a violation too.

The limits come from the operator's files (``limits_for_mission``: the mission file, and the
settings where serve has them), never from the plan being checked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tigris_companion.autopilot.errors import SafetyError
from tigris_companion.autopilot.mavlink_ids import FRAME_MEANING, MavCmd
from tigris_companion.autopilot.messages import MissionItem
from tigris_companion.config import Mission
from tigris_companion.geo import Origin
from tigris_companion.geometry import segments_beyond_margin_m
from tigris_companion.terrain.ground import Terrain

_CIRCLE_CHORDS = 48  # a chord of a 48-gon lies within 0.22 % of the radius inside the circle
_NO_CHANGE = -1.0  # DO_CHANGE_SPEED param2: leave the speed alone


@dataclass(frozen=True)
class SafetyLimits:
    polygon_en_m: np.ndarray  # search area (K, 2) [m] about ``origin``
    origin: Origin
    alt_min_agl_m: float
    alt_max_agl_m: float
    margin_m: float = 100.0  # how far outside the area a point may lie [m]
    max_items: int = 700  # the autopilot's mission size limit
    home_alt_amsl_m: float | None = None  # datum of relative altitudes (default: origin altitude)
    skip_seq0: bool = False  # ArduPilot's home placeholder is not a flown point
    alt_tolerance_m: float = 0.5  # rounding slack on the altitude band [m]
    airspeed_band_m_s: tuple[float, float] | None = None  # allowed DO_CHANGE_SPEED speeds [m/s] (None: unchecked)
    min_loiter_radius_m: float | None = None  # the vehicle's turn radius [m] (None: unchecked)
    speed_tolerance_m_s: float = 0.01  # float rounding slack on the airspeed band [m/s]
    ground: Terrain | None = None  # the mission's terrain (None: flat ground, no clearance check)
    min_clearance_m: float = 0.0  # over `ground` [m]


def limits_for_mission(mission: Mission, *, band_agl_m: tuple[float, float] | None = None,
                       margin_m: float | None = None, max_items: int = 700, home_alt_amsl_m: float | None = None,
                       skip_seq0: bool = False) -> SafetyLimits:
    """The limits an upload of a plan for ``mission`` must meet: its area, altitude band, airspeed and turn radius.

    ``band_agl_m`` and ``margin_m`` override the mission's (serve's ``limits`` settings).
    The airspeed band is the mission's one cruise airspeed: the plan's turns assume it.
    """
    v = mission.vehicle
    lo, hi = band_agl_m or (v.altitude_agl_m.min_m, v.altitude_agl_m.max_m)
    return SafetyLimits(
        polygon_en_m=mission.area_en_m, origin=mission.origin.geo(), alt_min_agl_m=lo, alt_max_agl_m=hi,
        margin_m=mission.area.margin_m if margin_m is None else margin_m, max_items=max_items,
        home_alt_amsl_m=home_alt_amsl_m, skip_seq0=skip_seq0,
        airspeed_band_m_s=(v.airspeed_m_s, v.airspeed_m_s), min_loiter_radius_m=v.min_turn_radius_m,
        ground=mission.ground, min_clearance_m=mission.safety.min_clearance_m,
    )


def _agl_m(item: MissionItem, limits: SafetyLimits) -> float:
    meaning = FRAME_MEANING.get(item.frame)
    if meaning == "amsl":
        return item.z - limits.origin.alt_amsl_m
    if meaning == "terrain":
        return item.z
    home = limits.origin.alt_amsl_m if limits.home_alt_amsl_m is None else limits.home_alt_amsl_m
    return item.z + home - limits.origin.alt_amsl_m


def _amsl_m(item: MissionItem, point_en_m: np.ndarray, limits: SafetyLimits) -> float:
    """The item's altitude [m AMSL]: a terrain-frame altitude is above the DEM's ground there."""
    if FRAME_MEANING.get(item.frame) == "terrain":
        return float(limits.ground.height_amsl_m(*point_en_m)) + item.z
    return _agl_m(item, limits) + limits.origin.alt_amsl_m


def _clearance_problem(what: str, en_m: np.ndarray, amsl_m: np.ndarray, limits: SafetyLimits) -> str | None:
    """The worst point of a flown shape (east/north (N, 2), altitudes (N,)) below the clearance, as a line."""
    ground = limits.ground.height_amsl_m(en_m[:, 0], en_m[:, 1])
    unknown = np.isnan(ground)
    clearance = np.where(unknown, -np.inf, amsl_m - ground)
    k = int(np.argmin(clearance))
    if clearance[k] >= limits.min_clearance_m:
        return None
    lat, lon, _ = limits.origin.to_geodetic(en_m[k, 0], en_m[k, 1], 0.0)
    where = f"{float(lat):.5f}, {float(lon):.5f} ({en_m[k, 0]:.0f} E, {en_m[k, 1]:.0f} N m)"
    if unknown[k]:
        return (f"{what}: the ground at {where} is not in the mission's terrain (its DEM's sampled region): widen "
                "terrain.margin_m, and the DEM, to cover it")
    return (f"{what} passes {clearance[k]:.1f} m above the ground at {where}: aircraft {amsl_m[k]:.0f} m, ground "
            f"{ground[k]:.0f} m AMSL; the clearance is {limits.min_clearance_m:g} m")


def _leg_points(a_en: np.ndarray, b_en: np.ndarray, a_amsl: float, b_amsl: float, step_m: float):
    """Points every `step_m` or less from a to b, ends included, with linear altitudes."""
    n = max(int(np.ceil(np.hypot(*(b_en - a_en)) / step_m)), 1)
    t = np.linspace(0.0, 1.0, n + 1)
    return a_en + t[:, None] * (b_en - a_en), a_amsl + t * (b_amsl - a_amsl)


def _circle_chords(centre: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(starts, ends) of the chords of a regular polygon circumscribing the circle (so it contains it)."""
    angles = np.linspace(0.0, 2 * np.pi, _CIRCLE_CHORDS + 1)
    r = radius_m / np.cos(np.pi / _CIRCLE_CHORDS)
    ring = centre + r * np.column_stack([np.cos(angles), np.sin(angles)])
    return ring[:-1], ring[1:]


def _speed_problem(item: MissionItem, limits: SafetyLimits) -> str | None:
    speed = item.param2
    if limits.airspeed_band_m_s is None or speed == _NO_CHANGE:
        return None
    lo, hi = limits.airspeed_band_m_s
    if not lo - limits.speed_tolerance_m_s <= speed <= hi + limits.speed_tolerance_m_s:
        band = f"{lo:g} m/s" if lo == hi else f"[{lo:g}, {hi:g}] m/s"
        return f"seq {item.seq}: speed {speed:g} m/s is not the vehicle's airspeed ({band})"
    return None


def violations(items: list[MissionItem], limits: SafetyLimits) -> list[str]:
    """Every violation, as a readable line naming the item's seq."""
    out: list[str] = []
    if len(items) > limits.max_items:
        out.append(f"{len(items)} items exceed the autopilot's limit of {limits.max_items}")
    flown: list[tuple[int, np.ndarray, float]] = []  # (seq, east/north, m AMSL) of every positional item, in order
    shapes: list[tuple[str, np.ndarray, np.ndarray]] = []  # (what, starts, ends) checked against the area
    for item in items:
        if item.command == MavCmd.DO_CHANGE_SPEED:
            problem = _speed_problem(item, limits)
            if problem:
                out.append(problem)
            continue
        if limits.skip_seq0 and item.seq == 0:
            continue
        if item.command not in (MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_UNLIM):
            continue
        if item.frame not in FRAME_MEANING or FRAME_MEANING[item.frame] == "mission":
            out.append(f"seq {item.seq}: positional command {item.command} in non-global frame {item.frame}")
            continue
        e, n, _ = limits.origin.to_enu(item.lat_deg, item.lon_deg, limits.origin.alt_amsl_m)
        point = np.array([float(e), float(n)])
        shapes.append((f"seq {item.seq}: waypoint", point[None, :], point[None, :]))
        if flown:
            shapes.append((f"seq {item.seq}: the leg from seq {flown[-1][0]}", flown[-1][1][None, :], point[None, :]))
        amsl = np.nan
        if limits.ground is not None:
            amsl = _amsl_m(item, point, limits)
            out.extend(_terrain_problems(item, point, amsl, flown, limits))
        flown.append((item.seq, point, amsl))
        if item.command == MavCmd.NAV_LOITER_UNLIM:
            r = abs(item.param3)
            shapes.append((f"seq {item.seq}: loiter circle (radius {r:.0f} m)", *_circle_chords(point, r)))
            if limits.min_loiter_radius_m is not None and r < limits.min_loiter_radius_m:
                out.append(f"seq {item.seq}: loiter radius {r:g} m is below the vehicle's turn radius "
                           f"{limits.min_loiter_radius_m:g} m")
        agl = _agl_m(item, limits) if limits.ground is None else amsl - float(limits.ground.height_amsl_m(*point))
        lo, hi = limits.alt_min_agl_m - limits.alt_tolerance_m, limits.alt_max_agl_m + limits.alt_tolerance_m
        if not np.isnan(agl) and not lo <= agl <= hi:  # an unknown ground is said by the clearance check
            out.append(f"seq {item.seq}: altitude {agl:.1f} m above ground outside the band "
                       f"[{limits.alt_min_agl_m:g}, {limits.alt_max_agl_m:g}] m")
    if shapes:
        starts = np.vstack([s for _, s, _ in shapes])
        ends = np.vstack([e for _, _, e in shapes])
        outside = segments_beyond_margin_m(limits.polygon_en_m, starts, ends, margin_m=limits.margin_m)
        owner = np.repeat(np.arange(len(shapes)), [len(s) for _, s, _ in shapes])
        worst = np.full(len(shapes), 0.0)
        np.maximum.at(worst, owner, outside)
        for (what, _, _), w in zip(shapes, worst):
            if w > limits.margin_m:
                out.append(f"{what} lies {w:.1f} m outside the search area (margin {limits.margin_m:g} m)")
    return out


def _terrain_problems(item: MissionItem, point: np.ndarray, amsl: float, flown: list, limits: SafetyLimits) -> list[str]:
    """The clearance problems of a positional item at `amsl` [m AMSL] over the mission's ground: its point, the
    leg to it, its loiter."""
    step_m = limits.ground.step_m / 2
    found = [_clearance_problem(f"seq {item.seq}: waypoint", point[None, :], np.array([amsl]), limits)]
    if np.isnan(amsl):
        return [p for p in found if p]  # the point's ground is unknown: said once
    if flown and np.isfinite(flown[-1][2]):
        seq, start, start_amsl = flown[-1]
        found.append(_clearance_problem(f"seq {item.seq}: the leg from seq {seq}",
                                        *_leg_points(start, point, start_amsl, amsl, step_m), limits))
    if item.command == MavCmd.NAV_LOITER_UNLIM:
        starts, _ = _circle_chords(point, abs(item.param3))
        ring = np.vstack([_leg_points(a, b, amsl, amsl, step_m)[0] for a, b in zip(starts, np.roll(starts, -1, 0))])
        found.append(_clearance_problem(f"seq {item.seq}: loiter circle", ring, np.full(len(ring), amsl), limits))
    return [p for p in found if p]


def enforce(items: list[MissionItem], limits: SafetyLimits) -> None:
    """Raise ``SafetyError`` listing every violation; return quietly if there is none."""
    found = violations(items, limits)
    if found:
        raise SafetyError(found)
