"""Load and validate the parts of ``plan.json`` the autopilot stage reads (docs/plan-file.md).

``load_plan(path)`` / ``plan_from_dict(data)`` return a ``PlanFile``; every problem found is
reported at once in one ``ConfigError(source, [InputProblem(key_path, message), ...])``.

Hostile files are bounded (docs/plan-file.md, "Limits"): at most ``MAX_PLAN_BYTES``, UTF-8, no
nesting beyond what the JSON decoder can take, finite coordinates within ``MAX_COORD_M`` of the
origin, at most ``MAX_POSES`` poses. Consecutive poses at the same position are merged (they
carry no path), so a plan of 100,000 identical poses is a clear error, not minutes of work.
"""

from __future__ import annotations

import json
import math
import reprlib
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tigris_companion.errors import ConfigError, InputProblem
from tigris_companion.geo import Origin
from tigris_companion.geometry import signed_area_m2
from tigris_companion.plan_format import PLAN_FORMAT, PLAN_VERSION

MAX_PLAN_BYTES = 64 << 20  # 64 MiB: a 100 km path at 1 m spacing is about 20 MB
MAX_POSES = 500_000
MAX_POLYGON_VERTICES = 2_000  # as config.MAX_POLYGON_VERTICES
MAX_COORD_M = 1_000_000.0  # |east|, |north| [m], as config.MAX_COORD_M
MAX_UP_M = 10_000.0  # |up| [m]


@dataclass(frozen=True)
class PlanFile:
    """The plan as the autopilot stage needs it. Arrays are float64, ENU about ``origin``."""

    source: str
    mission_name: str
    planner: str
    origin: Origin
    polygon_en_m: np.ndarray  # (K, 2) [east_m, north_m], counter-clockwise, not closed
    airspeed_m_s: float
    min_turn_radius_m: float
    alt_min_agl_m: float
    alt_max_agl_m: float
    poses_enu: np.ndarray  # (N, 4) [east_m, north_m, up_m, yaw_rad]
    spacing_m: float
    raw: dict
    mission_file: str | None = None  # the mission file the plan was made from, as written in plan.json
    mission_sha256: str | None = None  # SHA-256 (hex) of that file's bytes when the plan was made
    wind_en_m_s: tuple[float, float] = (0.0, 0.0)  # the wind it was planned in (its yaws are headings)


def _is_number(value: Any) -> bool:
    """A finite JSON number (an integer too large for a float is not)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


class _Checker:
    def __init__(self, data: Any):
        self.data = data
        self.problems: list[InputProblem] = []

    def problem(self, path: str, message: str) -> None:
        self.problems.append(InputProblem(path, message))

    def get(self, path: str, kind: str = "any") -> Any:
        """The value at dotted ``path`` (None, with a problem recorded, if absent or wrong)."""
        node = self.data
        walked = []
        for key in path.split("."):
            walked.append(key)
            if not isinstance(node, dict):
                self.problem(".".join(walked[:-1]) or "(top level)", "must be an object")
                return None
            if key not in node:
                self.problem(path, "missing")
                return None
            node = node[key]
        if kind == "number" and not _is_number(node):
            self.problem(path, f"must be a finite number, got {_short(node)}")
            return None
        if kind == "string" and not isinstance(node, str):
            self.problem(path, f"must be a string, got {_short(node)}")
            return None
        return node

    def positive(self, path: str) -> float | None:
        value = self.get(path, "number")
        if value is not None and value <= 0:
            self.problem(path, f"must be > 0, got {value!r}")
            return None
        return value

    def rows(self, path: str, width: int, min_rows: int, max_rows: int, bounds: tuple[float, ...]) -> np.ndarray | None:
        """An (N, width) array; column k must lie within +-bounds[k]."""
        value = self.get(path)
        if value is None:
            return None
        if not isinstance(value, list) or not min_rows <= len(value) <= max_rows:
            self.problem(path, f"must be a list of {min_rows} to {max_rows} [{width} numbers] rows"
                               + (f", got {len(value)}" if isinstance(value, list) else ""))
            return None
        for i, row in enumerate(value):
            if not (isinstance(row, list) and len(row) == width and all(_is_number(v) for v in row)):
                self.problem(f"{path}[{i}]", f"must be {width} finite numbers, got {_short(row)}")
                return None
        arr = np.asarray(value, dtype=float)
        bad = np.flatnonzero(np.any(np.abs(arr) > np.asarray(bounds), axis=1))
        if bad.size:
            self.problem(f"{path}[{int(bad[0])}]", f"out of range (limits +-{', +-'.join(f'{b:g}' for b in bounds)}), "
                                                   f"got {_short(value[int(bad[0])])}")
            return None
        return arr


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxdict, _REPR.maxstring, _REPR.maxother, _REPR.maxlong = 3, 6, 6, 60, 60, 40


def _short(value: Any) -> str:
    """A bounded repr of a bad value (any size, any depth)."""
    return _REPR.repr(value)


def distinct_positions(poses: np.ndarray) -> np.ndarray:
    """``poses`` without the consecutive repeats of a position (the last of each run is kept, for its yaw)."""
    if len(poses) < 2:
        return poses
    moved = np.any(poses[1:, :3] != poses[:-1, :3], axis=1)
    return poses[np.append(moved, True)]


def plan_from_dict(data: Any, source: str = "<plan>") -> PlanFile:
    """Validate a decoded plan.json; ConfigError listing every problem."""
    c = _Checker(data)
    if not isinstance(data, dict):
        raise ConfigError(source, [InputProblem("(top level)", "must be a JSON object")])
    fmt = c.get("format", "string")
    if fmt is not None and fmt != PLAN_FORMAT:
        c.problem("format", f"must be {PLAN_FORMAT!r}, got {_short(fmt)}")
    version = c.get("version")
    if version is not None and version != PLAN_VERSION:
        c.problem("version", f"unsupported version {_short(version)} (this reader knows {PLAN_VERSION})")
    name = c.get("mission_name", "string")
    planner = data.get("planner", "unknown")
    if not isinstance(planner, str) or len(planner) > 100:
        c.problem("planner", f"must be a name, got {_short(planner)}")
    lat = c.get("origin.lat_deg", "number")
    lon = c.get("origin.lon_deg", "number")
    alt = c.get("origin.alt_amsl_m", "number")
    if lat is not None and not -90 <= lat <= 90:
        c.problem("origin.lat_deg", f"must be in [-90, 90], got {lat!r}")
        lat = None
    if lon is not None and not -180 <= lon <= 180:
        c.problem("origin.lon_deg", f"must be in [-180, 180], got {lon!r}")
        lon = None
    if alt is not None and not -500 <= alt <= 9000:  # as the mission file's origin.alt_amsl_m
        c.problem("origin.alt_amsl_m", f"must be in [-500, 9000], got {alt!r}")
    polygon = c.rows("area.polygon_en_m", 2, 3, MAX_POLYGON_VERTICES, (MAX_COORD_M, MAX_COORD_M))
    if polygon is not None and signed_area_m2(polygon) == 0:
        c.problem("area.polygon_en_m", "has zero area")
    airspeed = c.positive("vehicle.airspeed_m_s")
    radius = c.positive("vehicle.min_turn_radius_m")
    alt_min = c.get("vehicle.altitude_agl_m.min", "number")
    alt_max = c.get("vehicle.altitude_agl_m.max", "number")
    if alt_min is not None and alt_max is not None and not 0 <= alt_min < alt_max:
        c.problem("vehicle.altitude_agl_m", f"needs 0 <= min < max, got min={alt_min!r} max={alt_max!r}")
    poses = c.rows("path.poses_enu", 4, 2, MAX_POSES, (MAX_COORD_M, MAX_COORD_M, MAX_UP_M, 4 * math.pi))
    if poses is not None:
        poses = distinct_positions(poses)
        if len(poses) < 2:
            c.problem("path.poses_enu", "has fewer than 2 distinct positions")
    spacing = c.positive("path.spacing_m")
    wind = data.get("wind_en_m_s", [0.0, 0.0])
    if not (isinstance(wind, list) and len(wind) == 2 and all(_is_number(w) for w in wind)
            and math.hypot(*wind) < (airspeed or math.inf)):
        c.problem("wind_en_m_s", f"must be [east_m_s, north_m_s], slower than the airspeed, got {_short(wind)}")
        wind = [0.0, 0.0]
    raw_poses = data.get("path", {}).get("poses_enu") if isinstance(data.get("path"), dict) else None
    geodetic = data.get("path", {}).get("geodetic") if isinstance(data.get("path"), dict) else None
    if poses is not None and geodetic is not None and (not isinstance(geodetic, list) or len(geodetic) != len(raw_poses)):
        c.problem("path.geodetic", f"must have one point per pose ({len(raw_poses)})")
    mission_file = data.get("mission_file")
    if mission_file is not None and not (isinstance(mission_file, str) and 0 < len(mission_file) <= 4096 and "\0" not in mission_file):
        c.problem("mission_file", f"must be null or a path, got {_short(mission_file)}")
    digest = data.get("mission_sha256")
    if digest is not None and not (isinstance(digest, str) and len(digest) == 64 and all(ch in "0123456789abcdef" for ch in digest)):
        c.problem("mission_sha256", f"must be null or 64 lowercase hex digits, got {_short(digest)}")
    if c.problems:
        raise ConfigError(source, c.problems)
    return PlanFile(
        source=source,
        mission_name=name,
        planner=str(planner),
        origin=Origin(float(lat), float(lon), float(alt)),
        polygon_en_m=polygon,
        airspeed_m_s=float(airspeed),
        min_turn_radius_m=float(radius),
        alt_min_agl_m=float(alt_min),
        alt_max_agl_m=float(alt_max),
        poses_enu=poses,
        spacing_m=float(spacing),
        raw=data,
        mission_file=mission_file,
        mission_sha256=digest,
        wind_en_m_s=(float(wind[0]), float(wind[1])),
    )


def load_plan(path: str | Path) -> PlanFile:
    """Read and validate a plan.json file."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_PLAN_BYTES + 1)
    except OSError as err:
        raise ConfigError(str(path), [InputProblem("(file)", f"cannot read: {err.strerror or err}")]) from None
    if len(raw) > MAX_PLAN_BYTES:
        raise ConfigError(str(path), [InputProblem("(file)", f"larger than the limit of {MAX_PLAN_BYTES} bytes")])
    return plan_from_dict(parse_plan_json(raw, str(path)), str(path))


def parse_plan_json(raw: bytes, source: str) -> Any:
    """Decode plan.json bytes; ConfigError (never another exception) if they are not UTF-8 JSON within limits."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(source, [InputProblem("(file)", f"not UTF-8 text (byte {err.start})")]) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise ConfigError(source, [InputProblem("(json)", err.msg, line=err.lineno)]) from None
    except RecursionError:
        raise ConfigError(source, [InputProblem("(json)", "nested too deeply")]) from None
    except ValueError as err:  # an integer beyond sys.get_int_max_str_digits()
        raise ConfigError(source, [InputProblem("(json)", f"a number too long to read ({sys.get_int_max_str_digits()} "
                                                     f"digits at most): {str(err)[:80]}")]) from None
