"""SITL flight check: how closely the SITL's autopilot flies two missions, in calm air and wind.

    python -m tigris_companion.bench.flight_check [--wind-m-s 0,0 --wind-m-s 8,0] [--param NAME=VALUE ...]

(a) The standard square: home placeholder, four NAV_WAYPOINT corners 600 m apart with a 30 m
acceptance radius (param2) at 100 m above home, then NAV_LOITER_UNLIM at the square's centre;
the aircraft starts at the first leg's start, heading along it, in AUTO. Printed per leg:
cross-track RMS over the middle 60 % of the leg, the largest height error there, and whether
the corner was reached (MISSION_ITEM_REACHED).
(b) A TIGRIS plan over the default mission (``--plan``, default the recorded
``tests/sitl/data/default_tigris_plan.json``: the items ``plan_to_items`` makes, as the service
uploads them, and the plan's dense Dubins path): the horizontal distance from the flown track
to the Dubins path, median and 95th percentile.

Both are flown in-process in lock-step simulated time, as fast as the CPU allows (no wall
clock, no sockets): the mission items go through ``sitl.vehicle.mission_steps``, the same
conversion a MAVLink upload to the SITL ends in. Prints Markdown tables and the targets of
issue 11 (square RMS < 12 m, height error < 2 m, every corner; plan median < 5 m, 95 % < 20 m);
exits 1 if one is missed. ``--profile arduplane`` (sitl/arduplane.py) is scored instead against
ArduPlane 4.7's own SITL in calm air: the square's RMS pooled over its four legs, the plan's median
and 90th percentile, each within 0.67-1.5x of ArduPilot's (the wind rows are reported only).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tigris_companion.argtypes import wind_en_m_s
from tigris_companion.autopilot.messages import MissionItem
from tigris_companion.config import Mission, load_mission
from tigris_companion.errors import ConfigError, InputProblem
from tigris_companion.geo import Origin
from tigris_companion.sitl import params as sitl_params
from tigris_companion.sitl.arduplane import AIRFRAME, ARDUPLANE, PROFILES
from tigris_companion.sitl.flight_controller import AutopilotParams, Mode
from tigris_companion.sitl.flight import Aircraft, StartPose
from tigris_companion.sitl.runner import autopilot_params
from tigris_companion.sitl.vehicle import mission_steps

SQUARE_SIDE_M = 600.0
SQUARE_ALT_M = 100.0
SQUARE_ACCEPTANCE_M = 30.0
MIDDLE = (0.2, 0.8)  # the part of each leg the cross-track figure covers
DEFAULT_PLAN = Path(__file__).resolve().parents[2] / "tests" / "sitl" / "data" / "default_tigris_plan.json"
TARGETS = {"square_rms_m": 12.0, "square_alt_err_m": 2.0, "plan_median_m": 5.0, "plan_p95_m": 20.0}
# ArduPlane 4.7's own SITL (its plane model, plane.parm), calm air, measured in issue 28 part 4: the
# square's cross-track RMS and a default-mission TIGRIS plan's distance median and 90th percentile;
# the arduplane profile is scored against them within ARDUPILOT_BAND.
ARDUPILOT_FIGURES = {"square_rms_m": 12.2, "plan_median_m": 9.5, "plan_p90_m": 21.6}
ARDUPILOT_BAND = (0.67, 1.5)
CMD_NAV_WAYPOINT, CMD_NAV_LOITER_UNLIM = 16, 17
FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT = 0, 3


def turn_radius_m(t: np.ndarray, v_north: np.ndarray, v_east: np.ndarray, window_s: float = 1.0) -> np.ndarray:
    """Ground-track radius of curvature over sliding windows: V_g / |d(course)/dt| [m]."""
    dt = float(np.median(np.diff(t)))
    k = max(1, int(round(window_s / dt)))
    course = np.unwrap(np.arctan2(v_east, v_north))
    rate = (course[k:] - course[:-k]) / (t[k:] - t[:-k])
    vg = np.hypot(v_north, v_east)
    return 0.5 * (vg[k:] + vg[:-k]) / np.maximum(np.abs(rate), 1e-9)


@dataclass
class Track:
    """Samples at the controller rate: time [s], local north/east/up [m], ground velocity
    north/east [m/s], mission seq."""

    t: np.ndarray
    north: np.ndarray
    east: np.ndarray
    up: np.ndarray
    v_north: np.ndarray
    v_east: np.ndarray
    seq: np.ndarray

    def turn_radius_m(self, window_s: float = 1.0) -> np.ndarray:
        return turn_radius_m(self.t, self.v_north, self.v_east, window_s)


def fly_items(origin: Origin, start: StartPose, items: list[MissionItem], params: AutopilotParams,
              wind_ne_m_s: tuple[float, float], last_seq: int, max_s: float,
              turbulence_m_s: float = 0.0) -> tuple[Track, list[int]]:
    """Fly items (seq 0 home) in AUTO from start until item last_seq is current or max_s;
    returns the track and the seqs reported reached."""
    aircraft = Aircraft(origin, start, params=params, wind_ne_m_s=wind_ne_m_s, turbulence_m_s=turbulence_m_s)
    aircraft.controller.set_mission(mission_steps(items, origin))
    aircraft.controller.set_mode(Mode.AUTO)
    rows, reached = [], []
    end = aircraft.time_s + max_s
    while aircraft.time_s < end and aircraft.controller.current_seq != last_seq:
        aircraft.control_step()
        n = aircraft.nav
        rows.append((aircraft.time_s, n.north_m, n.east_m, n.up_m, n.north_m_s, n.east_m_s,
                     aircraft.controller.current_seq))
        reached.extend(aircraft.controller.pop_reached())
    return Track(*np.array(rows).T), reached


def _item(origin: Origin, seq: int, command: int, north_m: float, east_m: float, alt_m: float,
          param2: float = 0.0) -> MissionItem:
    lat, lon, _ = origin.to_geodetic(east_m, north_m, 0.0)
    return MissionItem(seq=seq, command=command, frame=FRAME_GLOBAL_RELATIVE_ALT, param2=param2,
                       x=round(float(lat) * 1e7), y=round(float(lon) * 1e7), z=alt_m)


def square_items(origin: Origin, corners_ne: list[tuple[float, float]], centre_ne: tuple[float, float]) -> list[MissionItem]:
    """Home placeholder, the corners as NAV_WAYPOINT (30 m acceptance), LOITER_UNLIM at the centre."""
    home = MissionItem(seq=0, command=CMD_NAV_WAYPOINT, frame=FRAME_GLOBAL, x=round(origin.lat_deg * 1e7),
                       y=round(origin.lon_deg * 1e7), z=origin.alt_amsl_m)
    items = [home] + [_item(origin, k, CMD_NAV_WAYPOINT, n, e, SQUARE_ALT_M, SQUARE_ACCEPTANCE_M)
                      for k, (n, e) in enumerate(corners_ne, start=1)]
    return items + [_item(origin, len(items), CMD_NAV_LOITER_UNLIM, *centre_ne, SQUARE_ALT_M)]


def leg_crosstrack(track: Track, seq: int, a, b) -> tuple[np.ndarray, np.ndarray]:
    """Cross-track errors [m] over the middle 60 % of leg a -> b ((north, east)) flown while seq was
    current, and the mask of those samples in the track."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = float(np.linalg.norm(b - a))
    d = (b - a) / length
    rel = np.c_[track.north, track.east] - a
    along = rel @ d
    mask = (track.seq == seq) & (along > MIDDLE[0] * length) & (along < MIDDLE[1] * length)
    return rel[mask, 0] * d[1] - rel[mask, 1] * d[0], mask


def leg_figures(track: Track, seq: int, a, b, alt_m: float) -> tuple[float, float]:
    """Cross-track RMS and the largest |height error| [m] over the middle 60 % of leg a -> b
    ((north, east)), from the samples flown while seq was current."""
    xt, mask = leg_crosstrack(track, seq, a, b)
    if not mask.any():
        return math.nan, math.nan
    return float(np.sqrt(np.mean(xt**2))), float(np.max(np.abs(track.up[mask] - alt_m)))


def pooled_rms_m(rows: list[dict]) -> float:
    """The square's cross-track RMS [m] over the middle 60 % of all its legs together (check_square's rows)."""
    return float(np.sqrt(np.mean(np.concatenate([r["xt_m"] for r in rows]) ** 2)))


def check_square(mission: Mission, params: AutopilotParams, wind_ne_m_s) -> list[dict]:
    """Fly the square; one row per leg (``xt_m``: that leg's cross-track samples)."""
    origin = mission.origin.geo()
    s = mission.vehicle.start
    side = SQUARE_SIDE_M
    n0, e0 = s.north_m, s.east_m
    corners = [(n0 + side, e0), (n0 + side, e0 + side), (n0, e0 + side), (n0, e0)]
    items = square_items(origin, corners, (n0 + side / 2, e0 + side / 2))
    start = StartPose(east_m=e0, north_m=n0, alt_agl_m=SQUARE_ALT_M, heading_rad=0.0)
    track, reached = fly_items(origin, start, items, params, wind_ne_m_s, last_seq=len(items) - 1, max_s=400.0)
    rows = []
    for k, (a, b) in enumerate(zip([(n0, e0)] + corners[:-1], corners), start=1):
        rms, alt_err = leg_figures(track, k, a, b, SQUARE_ALT_M)
        rows.append({"leg": k, "rms_m": rms, "alt_err_m": alt_err, "reached": k in reached,
                     "xt_m": leg_crosstrack(track, k, a, b)[0]})
    return rows


def distance_to_path(points_enu: np.ndarray, path_enu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each (east, north, up) point: the horizontal distance [m] to the polyline path_enu,
    and the height error [m] against the path's height at the nearest point."""
    a, ab = path_enu[:-1, :2], np.diff(path_enu[:, :2], axis=0)
    l2 = np.maximum((ab**2).sum(1), 1e-9)
    horiz, vert = np.empty(len(points_enu)), np.empty(len(points_enu))
    for i, (e, n, u) in enumerate(points_enu):
        t = np.clip((((e, n) - a) * ab).sum(1) / l2, 0.0, 1.0)
        d = np.hypot(*(a + t[:, None] * ab - (e, n)).T)
        k = int(d.argmin())
        horiz[i] = d[k]
        vert[i] = u - (path_enu[k, 2] + t[k] * (path_enu[k + 1, 2] - path_enu[k, 2]))
    return horiz, vert


def load_plan(path: Path) -> tuple[list[MissionItem], np.ndarray]:
    """The recorded plan: its mission items and its dense (east, north, up) path."""
    try:
        data = json.loads(Path(path).read_text())
        items = [MissionItem(seq=s, command=c, frame=f, param1=p1, param2=p2, param3=p3, x=x, y=y, z=z)
                 for s, c, f, p1, p2, p3, x, y, z in data["items"]]
        return items, np.asarray(data["path_enu_m"], float)
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ConfigError(str(path), [InputProblem("items/path_enu_m", f"cannot read the plan: {err}")]) from None


def fly_plan(mission: Mission, params: AutopilotParams, wind_ne_m_s, items: list[MissionItem],
             turbulence_m_s: float = 0.0) -> Track:
    """Fly plan items from the mission's start until the last item (the final loiter) is current."""
    s = mission.vehicle.start
    start = StartPose(s.east_m, s.north_m, s.alt_agl_m, math.radians(s.heading_deg))
    track, _ = fly_items(mission.origin.geo(), start, items, params, wind_ne_m_s, last_seq=len(items) - 1,
                         max_s=1200.0, turbulence_m_s=turbulence_m_s)
    return track


def with_acceptance(items: list[MissionItem], radius_m: float) -> list[MissionItem]:
    """The same items with every NAV_WAYPOINT's acceptance radius (param2) set to radius_m."""
    return [dataclasses.replace(it, param2=radius_m) if it.seq > 0 and it.command == CMD_NAV_WAYPOINT else it
            for it in items]


def check_plan(mission: Mission, params: AutopilotParams, wind_ne_m_s, items: list[MissionItem],
               path_enu: np.ndarray) -> dict:
    """Fly the plan; distance of the flown track to its Dubins path (every 10th sample, 4 Hz)."""
    track = fly_plan(mission, params, wind_ne_m_s, items)
    horiz, vert = distance_to_path(np.c_[track.east, track.north, track.up][::10], path_enu)
    return {"median_m": float(np.median(horiz)), "p90_m": float(np.quantile(horiz, 0.90)),
            "p95_m": float(np.quantile(horiz, 0.95)),
            "max_m": float(horiz.max()), "height_p95_m": float(np.quantile(np.abs(vert), 0.95)),
            "flown_s": float(track.t[-1] - track.t[0]), "finished": int(track.seq[-1]) == len(items) - 1}


def param_assignment(text: str) -> tuple[str, float]:
    """argparse type of ``--param NAME=VALUE``: a known ArduPlane name and a value in range."""
    try:
        return sitl_params.parse_assignment(text)
    except sitl_params.ParameterError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def within_band(value: float, reference: float) -> bool:
    """value within [ARDUPILOT_BAND[0], ARDUPILOT_BAND[1]] x reference."""
    return ARDUPILOT_BAND[0] * reference <= value <= ARDUPILOT_BAND[1] * reference


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--wind-m-s", type=wind_en_m_s, action="append", metavar="E,N",
                    help="wind (air velocity east,north [m/s]); repeat for several (default: 0,0 and 8,0)")
    ap.add_argument("--param", type=param_assignment, action="append", default=[], metavar="NAME=VALUE",
                    help="an ArduPlane parameter of the SITL autopilot (sitl/params.py)")
    ap.add_argument("--profile", choices=PROFILES, default=AIRFRAME,
                    help="autopilot profile (sitl/arduplane.py): airframe (default; issue 11's targets) or "
                         "arduplane (scored against ArduPilot's own SITL in calm air, 0.67-1.5x)")
    ap.add_argument("--plan", type=Path, default=DEFAULT_PLAN, help="recorded plan JSON (items, path_enu_m)")
    args = ap.parse_args(argv)
    winds = args.wind_m_s or [(0.0, 0.0), (8.0, 0.0)]
    mission = load_mission()
    params = sitl_params.with_assignments(autopilot_params(mission, args.profile), args.param)
    arduplane = args.profile == ARDUPLANE
    ok = True
    print(f"SITL flight check (profile {args.profile}; parameters: "
          f"{', '.join(f'{n}={v:g}' for n, v in args.param) or 'defaults'})\n")
    print("| wind E,N [m/s] | leg | cross-track RMS, middle 60 % [m] | max height error there [m] | corner reached |")
    print("|---|---|---|---|---|")
    for east, north in winds:
        rows = check_square(mission, params, (north, east))
        for r in rows:
            print(f"| {east:g},{north:g} | {r['leg']} | {r['rms_m']:.1f} | {r['alt_err_m']:.2f} | {'yes' if r['reached'] else 'NO'} |")
            if not arduplane:
                ok &= r["rms_m"] < TARGETS["square_rms_m"] and r["alt_err_m"] < TARGETS["square_alt_err_m"] and r["reached"]
        pooled = pooled_rms_m(rows)
        print(f"| {east:g},{north:g} | all | {pooled:.1f} | {max(r['alt_err_m'] for r in rows):.2f} "
              f"| {sum(r['reached'] for r in rows)} of {len(rows)} |")
        if arduplane and (east, north) == (0.0, 0.0):
            ok &= within_band(pooled, ARDUPILOT_FIGURES["square_rms_m"])
    items, path = load_plan(args.plan)
    print("\n| wind E,N [m/s] | plan items | median distance to the Dubins path [m] | 90 % [m] | 95 % [m] | max [m] "
          "| height error 95 % [m] | flown [s] | finished |")
    print("|---|---|---|---|---|---|---|---|---|")
    variants = [("as uploaded", items, True), ("param2 = 10 m", with_acceptance(items, 10.0), False)]
    for east, north in winds:
        for label, plan_items, scored in variants:
            r = check_plan(mission, params, (north, east), plan_items, path)
            print(f"| {east:g},{north:g} | {label} | {r['median_m']:.1f} | {r['p90_m']:.1f} | {r['p95_m']:.1f} "
                  f"| {r['max_m']:.1f} | {r['height_p95_m']:.1f} | {r['flown_s']:.0f} | {'yes' if r['finished'] else 'NO'} |")
            if scored and not arduplane:
                ok &= r["median_m"] < TARGETS["plan_median_m"] and r["p95_m"] < TARGETS["plan_p95_m"] and r["finished"]
            elif scored and (east, north) == (0.0, 0.0):
                ok &= (within_band(r["median_m"], ARDUPILOT_FIGURES["plan_median_m"])
                       and within_band(r["p90_m"], ARDUPILOT_FIGURES["plan_p90_m"]) and r["finished"])
    if arduplane:
        f = ARDUPILOT_FIGURES
        print(f"\ntargets (calm air, {ARDUPILOT_BAND[0]:g}-{ARDUPILOT_BAND[1]:g}x ArduPlane 4.7's own SITL): square RMS "
              f"{f['square_rms_m']:g} m, plan median {f['plan_median_m']:g} m, plan 90 % {f['plan_p90_m']:g} m; "
              f"the wind rows are reported only: {'met' if ok else 'NOT met'}")
    else:
        print(f"\ntargets: square RMS < {TARGETS['square_rms_m']:g} m, height error < {TARGETS['square_alt_err_m']:g} m, "
              f"every corner; plan median < {TARGETS['plan_median_m']:g} m, 95 % < {TARGETS['plan_p95_m']:g} m: "
              f"{'met' if ok else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
