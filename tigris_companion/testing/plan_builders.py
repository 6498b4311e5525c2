"""Build plan.json dicts directly (no planner): a straight leg, then a turn, then a straight.

Geometry is exact: the arc is a circle of radius ``turn_radius_m``; poses are spaced at most
``spacing_m`` along the curve; yaw is ENU (0 = east, counter-clockwise).
"""

from __future__ import annotations

import math

import numpy as np

from tigris_companion.geo import Origin

ORIGIN = Origin(47.397742, 8.545594, 488.0)


def straight_arc_poses(*, straight_m=600.0, turn_rad=math.pi, turn_radius_m=100.0, tail_m=400.0,
                       up_m=120.0, spacing_m=10.0, start=(-300.0, -200.0), yaw0=0.0, left=True):
    """(N, 4) poses: straight, then an arc turning ``turn_rad`` left (or right), then a straight."""
    poses = []
    x, y, yaw = start[0], start[1], yaw0
    n = max(1, math.ceil(straight_m / spacing_m))
    for i in range(n):
        s = straight_m * i / n
        poses.append((x + s * math.cos(yaw), y + s * math.sin(yaw), up_m, yaw))
    x, y = x + straight_m * math.cos(yaw), y + straight_m * math.sin(yaw)
    sign = 1.0 if left else -1.0
    cx, cy = x - sign * turn_radius_m * math.sin(yaw), y + sign * turn_radius_m * math.cos(yaw)
    arc_len = turn_radius_m * turn_rad
    n = max(1, math.ceil(arc_len / spacing_m))
    for i in range(n):
        a = yaw + sign * turn_rad * i / n
        poses.append((cx + sign * turn_radius_m * math.sin(a), cy - sign * turn_radius_m * math.cos(a), up_m, a))
    yaw = yaw + sign * turn_rad
    x, y = cx + sign * turn_radius_m * math.sin(yaw), cy - sign * turn_radius_m * math.cos(yaw)
    n = max(1, math.ceil(tail_m / spacing_m))
    for i in range(n + 1):
        s = tail_m * i / n
        poses.append((x + s * math.cos(yaw), y + s * math.sin(yaw), up_m, yaw))
    return np.array(poses)


def plan_dict(poses: np.ndarray | None = None, *, origin: Origin = ORIGIN, half_size_m: float = 1500.0,
              alt_band=(60.0, 200.0), airspeed_m_s=20.0, turn_radius_m=100.0, spacing_m=10.0) -> dict:
    """A complete, valid plan.json dict around ``poses`` (default: straight + half turn + straight)."""
    if poses is None:
        poses = straight_arc_poses(turn_radius_m=turn_radius_m, spacing_m=spacing_m)
    lat, lon, alt = origin.to_geodetic(poses[:, 0], poses[:, 1], poses[:, 2])
    h = half_size_m
    return {
        "format": "tigris-companion/plan",
        "version": 1,
        "mission_name": "test-straight-arc",
        "mission_file": None,
        "planner": "lawnmower",
        "seed": 0,
        "origin": {"lat_deg": origin.lat_deg, "lon_deg": origin.lon_deg, "alt_amsl_m": origin.alt_amsl_m},
        "area": {"polygon_en_m": [[-h, -h], [h, -h], [h, h], [-h, h]]},
        "vehicle": {"airspeed_m_s": airspeed_m_s, "min_turn_radius_m": turn_radius_m,
                    "altitude_agl_m": {"min": alt_band[0], "max": alt_band[1]}, "max_climb_angle_deg": 10.0},
        "start": {"east_m": float(poses[0, 0]), "north_m": float(poses[0, 1]), "up_m": float(poses[0, 2]),
                  "yaw_rad": float(poses[0, 3])},
        "path": {
            "spacing_m": spacing_m,
            "poses_enu": poses.tolist(),
            "geodetic": np.column_stack([lat, lon, alt]).tolist(),
            "nodes_enu": [poses[0].tolist(), poses[-1].tolist()],
        },
    }


def long_plan_dict(n_turns: int, *, turn_radius_m=100.0, spacing_m=10.0) -> dict:
    """A serpentine of ``n_turns`` half turns (roughly 6-7 mission items per turn at 5 m)."""
    poses = []
    x, y = -1200.0, -1200.0
    for k in range(n_turns):
        left = k % 2 == 0
        seg = straight_arc_poses(straight_m=200.0, turn_rad=math.pi, turn_radius_m=turn_radius_m, tail_m=0.0,
                                 spacing_m=spacing_m, start=(x, y), yaw0=0.0 if left else math.pi, left=left)
        poses.extend(seg[:-1])
        x, y = seg[-1, 0], seg[-1, 1]
    poses.append((x, y, 120.0, 0.0))
    arr = np.array(poses)
    return plan_dict(arr, half_size_m=max(3000.0, float(np.abs(arr[:, :2]).max()) + 500.0))


def mission_yaml_for(plan: dict, *, alt_band=None, margin_m: float = 150.0) -> str:
    """A valid mission file matching ``plan`` (origin, area, vehicle), the operator's file behind it."""
    import yaml

    from tigris_companion.config import DEFAULT_MISSION

    data = yaml.safe_load(DEFAULT_MISSION.read_text())
    v = plan["vehicle"]
    band = alt_band or (v["altitude_agl_m"]["min"], v["altitude_agl_m"]["max"])
    data["name"] = plan["mission_name"]
    data["origin"] = dict(plan["origin"])
    data["area"] = {"polygon_en_m": plan["area"]["polygon_en_m"], "margin_m": margin_m}
    data["prior"] = {"background_probability": 0.05,
                     "gaussians": [{"center_en_m": [0.0, 0.0], "sigma_m": 300.0, "peak": 0.5}]}
    data["vehicle"].update(airspeed_m_s=v["airspeed_m_s"], min_turn_radius_m=v["min_turn_radius_m"],
                           altitude_agl_m={"min_m": band[0], "max_m": band[1]})
    data["vehicle"]["start"] = {"east_m": 0.0, "north_m": 0.0, "alt_agl_m": band[0], "heading_deg": 90.0}
    return yaml.safe_dump(data, sort_keys=False)


def write_plan_and_mission(directory, plan: dict, *, name: str = "plan.json", **mission_kw):
    """Write ``plan`` and its mission file (recorded in the plan with its SHA-256) into ``directory``; the plan's path."""
    import hashlib
    import json
    from pathlib import Path

    directory = Path(directory)
    text = mission_yaml_for(plan, **mission_kw)
    mission_path = directory / (Path(name).stem + ".mission.yaml")
    mission_path.write_text(text, encoding="utf-8")
    plan = {**plan, "mission_file": str(mission_path), "mission_sha256": hashlib.sha256(text.encode()).hexdigest()}
    path = directory / name
    path.write_text(json.dumps(plan))
    return path
