"""Dense plan path -> MAVLink mission items (pure).

The dense poses of ``plan.json`` are cut into chords so that no point of the flown Dubins
curve is farther than ``max_deviation_m`` from the chord polyline; straights collapse to one
leg. The mission is::

    [home placeholder (ArduPilot only)] DO_CHANGE_SPEED(airspeed)
    NAV_WAYPOINT ... (acceptance radius param2 from the dialect: ArduPilot 0, its turn anticipation)
    NAV_LOITER_UNLIM (circle tangent to the last leg, on the side deeper inside the area)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tigris_companion.autopilot.dialect import DIALECTS, dialect
from tigris_companion.autopilot.errors import SafetyError
from tigris_companion.autopilot.mavlink_ids import INT_DEG_SCALE, MavCmd, MavFrame
from tigris_companion.autopilot.messages import MissionItem
from tigris_companion.autopilot.plan_file import PlanFile
from tigris_companion.geometry import arc_length_m, signed_depth_m
from tigris_companion.terrain.ground import Terrain
from tigris_companion.terrain.profile import corridor_ground_m, leg_lift_m, limit_gradient, required_amsl_m

ALTITUDE_FRAMES = {
    "relative": MavFrame.GLOBAL_RELATIVE_ALT_INT,
    "amsl": MavFrame.GLOBAL_INT,
    "terrain": MavFrame.GLOBAL_TERRAIN_ALT_INT,
}
KINDS = tuple(DIALECTS)


@dataclass(frozen=True)
class MissionOptions:
    """How to turn a plan into items.

    ``home_alt_amsl_m`` is the vehicle's home altitude, the datum of the ``relative`` frame
    (default: the plan origin's altitude); ``home_lat_deg``/``home_lon_deg`` fill ArduPilot's
    seq-0 placeholder (default: the origin).
    """

    kind: str = "ardupilot"
    altitude_frame: str = "relative"
    max_deviation_m: float = 5.0  # largest distance of the Dubins curve from the chords [m]
    acceptance_radius_m: float | None = None  # NAV_WAYPOINT param2 [m], whole metres; None: the dialect's
    loiter_radius_m: float | None = None  # final loiter [m], whole metres; default 1.2 x min turn radius
    airspeed_m_s: float | None = None  # DO_CHANGE_SPEED; default the plan's airspeed
    home_alt_amsl_m: float | None = None
    home_lat_deg: float | None = None
    home_lon_deg: float | None = None
    ground: Terrain | None = None  # the mission's terrain: the plan's heights are above it (terrain/profile.py)
    climb_gradient: float = 0.0  # over ground: the steepest climb or descent, tan(max climb angle)
    corridor_m: float = 30.0  # over ground: the width either side of the track whose ground is cleared [m]

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        if self.altitude_frame not in ALTITUDE_FRAMES:
            raise ValueError(f"altitude_frame must be one of {tuple(ALTITUDE_FRAMES)}, got {self.altitude_frame!r}")
        if not self.max_deviation_m > 0:
            raise ValueError(f"max_deviation_m must be > 0, got {self.max_deviation_m!r}")
        if self.acceptance_radius_m is not None and not 0 <= self.acceptance_radius_m <= 255:
            raise ValueError(f"acceptance_radius_m must be in [0, 255], got {self.acceptance_radius_m!r}")
        if self.ground is not None and not self.climb_gradient > 0:
            raise ValueError(f"climb_gradient must be > 0 over ground, got {self.climb_gradient!r}")


def over_ground(mission) -> dict:
    """The MissionOptions fields that make items follow a `config.Mission`'s terrain (none on flat ground)."""
    if mission.ground is None:
        return {}
    return {"ground": mission.ground, "climb_gradient": math.tan(math.radians(mission.vehicle.max_climb_angle_deg))}


def waypoint_acceptance_m(options: MissionOptions) -> float:
    """NAV_WAYPOINT param2 [m]: the option, else the dialect's; whole metres as ArduPlane keeps them
    (a radius never rounds down to 0, which would mean the autopilot's own rule)."""
    radius = dialect(options.kind).waypoint_acceptance_m if options.acceptance_radius_m is None \
        else options.acceptance_radius_m
    return 0.0 if radius == 0 else float(max(1, round(radius)))


def _segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    denom = float(ab @ ab)
    if denom < 1e-12:
        return np.linalg.norm(points - a, axis=1)
    t = np.clip((points - a) @ ab / denom, 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


def chord_indices(points_m: np.ndarray, tolerance_m: float) -> list[int]:
    """Indices of ``points_m`` (N, 3) kept as chord ends: every dropped point within ``tolerance_m``
    of its chord. Always keeps the first and last point.

    Each chord is grown as far as it fits by doubling its span, then bisecting between the last
    span that fits and the first that does not: O(N log N) point tests, where growing it one
    point at a time was O(N^2) (minutes for a long straight of dense poses).
    """
    n = len(points_m)

    def fits(i: int, j: int) -> bool:
        return bool(np.all(_segment_distances(points_m[i + 1 : j], points_m[i], points_m[j]) <= tolerance_m))

    keep = [0]
    i = 0
    while i < n - 1:
        good, bad, step = i + 1, None, 1  # a chord to the next point always fits
        while good < n - 1:
            candidate = min(good + step, n - 1)
            if not fits(i, candidate):
                bad = candidate
                break
            good, step = candidate, 2 * step
        while bad is not None and bad - good > 1:
            mid = (good + bad) // 2
            good, bad = (mid, bad) if fits(i, mid) else (good, mid)
        keep.append(good)
        i = good
    return keep


def effective_tolerance_m(max_deviation_m: float, spacing_m: float, min_turn_radius_m: float) -> float:
    """Tolerance at the dense samples so the curve *between* samples also stays in bound:
    an arc of radius R bulges at most s^2 / (8 R) beyond the chord of its samples s apart."""
    sagitta = spacing_m**2 / (8.0 * min_turn_radius_m)
    return max(max_deviation_m - sagitta, 0.05 * max_deviation_m)


def _item(seq: int, command: int, frame: int, lat_deg: float, lon_deg: float, z: float, **params) -> MissionItem:
    return MissionItem(
        seq=seq, command=int(command), frame=int(frame),
        x=round(lat_deg * INT_DEG_SCALE), y=round(lon_deg * INT_DEG_SCALE), z=float(z), **params,
    )


def _z(amsl_m: np.ndarray, above_ground_m: np.ndarray, plan: PlanFile, options: MissionOptions) -> np.ndarray:
    """Item z in the options' frame from altitudes [m AMSL] (terrain frame: heights above the ground)."""
    if options.altitude_frame == "amsl":
        return amsl_m
    if options.altitude_frame == "terrain":
        return above_ground_m
    home_alt = plan.origin.alt_amsl_m if options.home_alt_amsl_m is None else options.home_alt_amsl_m
    return amsl_m - home_alt


def _over_ground(poses: np.ndarray, plan: PlanFile, options: MissionOptions, centre: np.ndarray,
                 radius_m: float) -> tuple[list[int], np.ndarray]:
    """Chord indices and their altitudes [m AMSL] over the options' ground for `poses` (their heights above
    it), the last one the loiter's (see `mission_body`)."""
    s = arc_length_m(poses)
    profile = required_amsl_m(options.ground, poses, s, options.corridor_m, options.climb_gradient)
    if np.isnan(profile).any():
        raise SafetyError(["the plan leaves the mission's terrain (its DEM's sampled region): widen "
                           "terrain.margin_m, and the DEM, to cover it"])
    tol = effective_tolerance_m(options.max_deviation_m, plan.spacing_m, plan.min_turn_radius_m)
    keep = chord_indices(np.column_stack([poses[:, :2], profile]), tol)
    amsl = leg_lift_m(profile, s, keep)
    ring = corridor_ground_m(options.ground, _ring(centre, radius_m), options.corridor_m)
    amsl[-1] = max(float(amsl[-1]), float(np.max(ring)) + float(poses[-1, 2]))
    return keep, limit_gradient(amsl, arc_length_m(poses[keep]), options.climb_gradient)  # raising an end keeps its legs clear


def _ring(centre_en_m: np.ndarray, radius_m: float) -> np.ndarray:
    """Poses (N, 4) around a circle, heading along it, for its corridor's ground."""
    a = np.linspace(0.0, 2 * np.pi, 72, endpoint=False)
    return np.column_stack([centre_en_m[0] + radius_m * np.cos(a), centre_en_m[1] + radius_m * np.sin(a),
                            np.zeros_like(a), a + np.pi / 2])


def loiter_centre(plan: PlanFile, radius_m: float) -> tuple[np.ndarray, bool]:
    """Centre (east, north) of a final loiter tangent to the last ground course, on the side deeper
    inside the area, and whether it is flown clockwise. (The autopilot flies the loiter over the ground;
    in a plan made in wind the last yaw is the heading, and the course is the air velocity plus the wind.)"""
    east, north, _, yaw = plan.poses_enu[-1]
    if plan.wind_en_m_s != (0.0, 0.0):
        v = plan.airspeed_m_s
        yaw = math.atan2(v * math.sin(yaw) + plan.wind_en_m_s[1], v * math.cos(yaw) + plan.wind_en_m_s[0])
    left = np.array([-math.sin(yaw), math.cos(yaw)])
    end = np.array([east, north])
    candidates = np.stack([end + radius_m * left, end - radius_m * left])
    depth = signed_depth_m(plan.polygon_en_m, candidates[:, 0], candidates[:, 1])
    if depth[0] >= depth[1]:
        return candidates[0], False  # centre on the left: counter-clockwise
    return candidates[1], True


def plan_to_items(plan: PlanFile, options: MissionOptions = MissionOptions()) -> list[MissionItem]:
    """The mission for ``plan`` (see the module docstring)."""
    items: list[MissionItem] = []
    if dialect(options.kind).home_at_seq0:
        home_lat = plan.origin.lat_deg if options.home_lat_deg is None else options.home_lat_deg
        home_lon = plan.origin.lon_deg if options.home_lon_deg is None else options.home_lon_deg
        home_alt = plan.origin.alt_amsl_m if options.home_alt_amsl_m is None else options.home_alt_amsl_m
        items.append(_item(0, MavCmd.NAV_WAYPOINT, MavFrame.GLOBAL, home_lat, home_lon, home_alt))
    body, _ = mission_body(plan, options, first_seq=len(items))
    return items + body


def mission_body(plan: PlanFile, options: MissionOptions, first_seq: int) -> tuple[list[MissionItem], list[int]]:
    """The items after home, numbered from ``first_seq``: DO_CHANGE_SPEED, the chord waypoints and
    the final loiter; and for each waypoint, the index of its pose in ``plan.poses_enu``.

    Over ground (``options.ground``) the plan's heights are above it: the chords are cut from the
    terrain-following profile (terrain/profile.py), so they follow the ground within the same
    tolerance, and each end is raised until its legs clear the profile; the loiter's altitude
    clears the ground under its circle, and the last waypoint climbs to it; then the ends are raised
    where a chord would climb or descend steeper than ``climb_gradient``. Where that puts a waypoint
    above the altitude band (a slope steeper than the climb, climbed early; a loiter over a gully),
    the whole path is made again at the band's floor, the lowest it may fly (the upload check
    refuses what still does not fit).
    """
    poses = plan.poses_enu
    radius = float(round(options.loiter_radius_m or 1.2 * plan.min_turn_radius_m))
    centre, clockwise = loiter_centre(plan, radius)
    if options.ground is None:
        keep = chord_indices(poses[:, :3], effective_tolerance_m(options.max_deviation_m, plan.spacing_m,
                                                                 plan.min_turn_radius_m))
        amsl = plan.origin.alt_amsl_m + poses[keep, 2]
        above = poses[keep, 2]
        loiter_above = above[-1]
    else:
        keep, amsl = _over_ground(poses, plan, options, centre, radius)
        if np.max(amsl - options.ground.height_amsl_m(poses[keep, 0], poses[keep, 1])) > plan.alt_max_agl_m:
            low = poses.copy()
            low[:, 2] = np.minimum(low[:, 2], plan.alt_min_agl_m)
            keep, amsl = _over_ground(low, plan, options, centre, radius)
        above = amsl - options.ground.height_amsl_m(poses[keep, 0], poses[keep, 1])
        loiter_above = amsl[-1] - float(options.ground.height_amsl_m(*centre))
    frame = ALTITUDE_FRAMES[options.altitude_frame]
    lat, lon, _ = plan.origin.to_geodetic(poses[keep, 0], poses[keep, 1], poses[keep, 2])
    z = _z(amsl, above, plan, options)
    airspeed = plan.airspeed_m_s if options.airspeed_m_s is None else options.airspeed_m_s
    acceptance = waypoint_acceptance_m(options)
    items = [MissionItem(seq=first_seq, command=int(MavCmd.DO_CHANGE_SPEED), frame=int(MavFrame.MISSION),
                         param1=0.0, param2=float(airspeed), param3=-1.0)]
    for la, lo, zz in zip(lat, lon, z):
        items.append(_item(first_seq + len(items), MavCmd.NAV_WAYPOINT, frame, la, lo, zz, param2=acceptance))
    c_lat, c_lon, _ = plan.origin.to_geodetic(centre[0], centre[1], poses[-1, 2])
    loiter_z = _z(amsl[-1:], np.array([loiter_above]), plan, options)[0]
    items.append(_item(first_seq + len(items), MavCmd.NAV_LOITER_UNLIM, frame, float(c_lat), float(c_lon),
                       float(loiter_z), param3=float(radius if clockwise else -radius)))
    return items, list(keep)


def first_new_item(kind: str) -> int:
    """Index to make current after an upload: the first item after ArduPilot's home."""
    return dialect(kind).first_new_item
