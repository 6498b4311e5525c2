"""Mission files: YAML -> validated, frozen value objects in the local ENU frame.

`load_mission(path)` reads a mission file, checks every key (unknown keys, types, ranges,
polygon shape, priors inside the area) and raises one `ConfigError` listing every problem
with its key path and YAML line. The returned `Mission` holds only local-frame geometry:
vertices given as latitude/longitude are converted to east/north metres about `origin`.
The schema is documented key by key in docs/mission-file.md, with the limits below
(docs/mission-file.md, "Limits"): every number finite and within a range that makes sense
geometrically, bounded list lengths and a bounded grid, so that no file, however hostile,
makes loading or planning allocate without bound, divide by zero or run for minutes.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path
from typing import Annotated, Any, Literal, Union
from pydantic import AfterValidator  # (its own line: the polygon shape check)

import numpy as np
from pydantic import Field, PrivateAttr, model_validator

from tigris_companion.angles import wrap_pi
from tigris_companion import geometry
from tigris_companion.errors import ConfigError, InputProblem
from tigris_companion.geo import Origin as GeoOrigin
from tigris_companion.package_data import MISSION_DIR
from tigris_companion.yaml_validation import StrictModel, parse_yaml_model, read_config_text, text_key_line

DEFAULT_MISSION = MISSION_DIR / "default.yaml"

MAX_COORD_M = 1_000_000.0  # |east|, |north| of any local point [m]
MAX_POLYGON_VERTICES = 2_000  # per polygon (the self-intersection check is bounded by it)
MAX_PRIOR_SHAPES = 100  # Gaussians
MAX_TABLE_ROWS = 1_000  # sensor table
MAX_LATLON_DROP_M = 2_000.0  # a lat/lon point this far below the origin's tangent plane (~160 km away) is refused
MAX_GRID_CELLS = 1_000_000  # belief cells over the area's bounding box (8 MB per float64 layer)
MAX_PRIOR_POLYGONS = 20  # each is rasterised over the whole grid
MAX_EXPECTED_TARGETS = 1_000.0  # prior.expected_targets: the belief is an occupancy grid, not a crowd model
RENAMED_KEYS = {"planner.time_limit_s": "planner.planning_time_s", "planner.iterations": "planner.planning_iterations"}

Metres = Annotated[float, Field(ge=-MAX_COORD_M, le=MAX_COORD_M)]
Point = tuple[Metres, Metres]
LatLon = tuple[Annotated[float, Field(ge=-90, le=90)], Annotated[float, Field(ge=-180, le=180)]]


def _a_shape(vertices: list) -> list:
    """A polygon's vertices must make a shape: none repeated, not all on one line (geometry.degeneracy)."""
    why = geometry.degeneracy(np.asarray(vertices, dtype=float))
    if why is not None:
        raise ValueError(why)
    return vertices


Polygon = Annotated[list[Point], Field(min_length=3, max_length=MAX_POLYGON_VERTICES), AfterValidator(_a_shape)]
LatLonPolygon = Annotated[list[LatLon], Field(min_length=3, max_length=MAX_POLYGON_VERTICES), AfterValidator(_a_shape)]


class OriginConfig(StrictModel):
    """The local frame's origin; the ground is taken as flat at its altitude."""

    lat_deg: float = Field(ge=-90, le=90)
    lon_deg: float = Field(ge=-180, le=180)
    alt_amsl_m: float = Field(ge=-500, le=9000)

    def geo(self) -> GeoOrigin:
        return GeoOrigin(self.lat_deg, self.lon_deg, self.alt_amsl_m)


class _Placed(StrictModel):
    """A shape given either in local metres or in latitude/longitude (exactly one)."""

    @model_validator(mode="after")
    def _exactly_one_form(self):
        forms = [name for name in self._forms() if getattr(self, name) is not None]
        if len(forms) != 1:
            raise ValueError(f"give exactly one of {', '.join(self._forms())} (got {len(forms)})")
        return self

    @classmethod
    def _forms(cls) -> tuple[str, ...]:
        raise NotImplementedError


class AreaConfig(_Placed):
    polygon_en_m: Polygon | None = None
    polygon_latlon_deg: LatLonPolygon | None = None
    margin_m: float = Field(default=150.0, ge=0, le=5000)  # how far outside the polygon the path may turn

    @classmethod
    def _forms(cls):
        return ("polygon_en_m", "polygon_latlon_deg")


class GridConfig(StrictModel):
    cell_size_m: float = Field(ge=1, le=1000)


class GaussianPrior(_Placed):
    """A Gaussian bump of belief: `peak` at the centre, falling off with `sigma_m`."""

    center_en_m: Point | None = None
    center_latlon_deg: LatLon | None = None
    sigma_m: float = Field(ge=1, le=MAX_COORD_M)
    peak: float = Field(gt=0, le=1)

    @classmethod
    def _forms(cls):
        return ("center_en_m", "center_latlon_deg")


class PolygonPrior(_Placed):
    """A region of uniform belief (e.g. a trail corridor or a lake shore)."""

    polygon_en_m: Polygon | None = None
    polygon_latlon_deg: LatLonPolygon | None = None
    probability: float = Field(ge=0, le=1)

    @classmethod
    def _forms(cls):
        return ("polygon_en_m", "polygon_latlon_deg")


class PriorConfig(StrictModel):
    """The prior map; with `expected_targets` it is a shape, scaled so that its cells sum to that count."""

    background_probability: float = Field(ge=0, lt=1)
    gaussians: list[GaussianPrior] = Field(default_factory=list, max_length=MAX_PRIOR_SHAPES)
    polygons: list[PolygonPrior] = Field(default_factory=list, max_length=MAX_PRIOR_POLYGONS)
    expected_targets: float | None = Field(default=None, gt=0, le=MAX_EXPECTED_TARGETS)


class AltitudeBand(StrictModel):
    min_m: float = Field(gt=0, le=5000)
    max_m: float = Field(gt=0, le=5000)

    @model_validator(mode="after")
    def _ordered(self):
        if self.min_m > self.max_m:
            raise ValueError(f"min_m ({self.min_m}) is above max_m ({self.max_m})")
        return self


class StartPose(StrictModel):
    """Where planning starts when no vehicle position is known; heading is a compass heading."""

    east_m: Metres
    north_m: Metres
    alt_agl_m: float = Field(gt=0, le=5000)
    heading_deg: float = Field(ge=0, lt=360)

    @property
    def yaw_rad(self) -> float:
        """ENU yaw [rad]: 0 = east, counter-clockwise."""
        return wrap_pi(math.radians(90.0 - self.heading_deg))


class VehicleConfig(StrictModel):
    airspeed_m_s: float = Field(ge=1, le=100)
    min_turn_radius_m: float = Field(ge=1, le=5000)
    altitude_agl_m: AltitudeBand
    max_climb_angle_deg: float = Field(gt=0, le=45)
    # The budget: budget_m metres flown over the ground, or budget_s seconds of flight (what runs out in wind).
    # With budget_s, budget_m is read as the air distance budget_s x airspeed_m_s, and the service counts
    # flight time (service/telemetry.py's Odometer).
    budget_m: float = Field(gt=0, le=1_000_000)
    budget_s: float | None = Field(default=None, gt=0, le=36_000)
    start: StartPose

    @model_validator(mode="before")
    @classmethod
    def _budget_from_flight_time(cls, data):
        if isinstance(data, dict) and data.get("budget_s") is not None:
            if data.get("budget_m") is not None:
                raise ValueError("give the budget as budget_m (metres over the ground) or budget_s (seconds of "
                                 "flight), not both")
            if isinstance(data.get("budget_s"), (int, float)) and isinstance(data.get("airspeed_m_s"), (int, float)):
                data = {**data, "budget_m": float(data["budget_s"]) * float(data["airspeed_m_s"])}
        return data

    @property
    def counts_flight_time(self) -> bool:
        """True when the budget is flight time (budget_s): plans and the odometer count air metres."""
        return self.budget_s is not None


class CameraConfig(StrictModel):
    """A forward-facing camera at a fixed pitch, measured from straight down (nadir)."""

    hfov_deg: float = Field(ge=1, le=150)  # a pinhole model: wider lenses need another model
    vfov_deg: float = Field(ge=1, le=150)
    pitch_from_nadir_deg: float = Field(ge=0, lt=90)

    @model_validator(mode="after")
    def _top_below_horizon(self):
        if self.pitch_from_nadir_deg + self.vfov_deg / 2 >= 90:
            raise ValueError(
                f"pitch_from_nadir_deg + vfov_deg/2 = {self.pitch_from_nadir_deg + self.vfov_deg / 2:g} "
                "reaches the horizon: the footprint would be unbounded"
            )
        return self


MAX_FALSE_ALARMS_PER_FRAME = 100.0


class _FalsePositives(StrictModel):
    """How the detector errs when nothing is there (both sensor models).

    `paper`: FPR = 1 - TPR(range) in every cell in view (the paper's form; the iros2022 protocol);
    `per_frame`: a detector with `false_alarms_per_frame` false detections per frame (Poisson, at
    uniform points of the footprint), so each of the n cells a frame covers holds one with
    probability rate / n (capped at 0.5).
    """

    false_positive: Literal["paper", "per_frame"] = "paper"
    false_alarms_per_frame: float = Field(default=0.05, ge=0, le=MAX_FALSE_ALARMS_PER_FRAME, allow_inf_nan=False)


class LogisticSensor(_FalsePositives):
    """The paper's equation (1): TPR(r) = 1 / (a + exp(b (r - c))) up to `cutoff_m`, 0.5 beyond."""

    model: Literal["logistic"]
    a: float = Field(ge=1, le=1e6)
    b_per_m: float = Field(gt=0, le=10)
    c_m: float = Field(ge=-MAX_COORD_M, le=MAX_COORD_M)
    cutoff_m: float = Field(gt=0, le=MAX_COORD_M)


class TableSensor(_FalsePositives):
    """TPR by range, linearly interpolated; 0.5 beyond `cutoff_m`."""

    model: Literal["table"]
    range_m: list[float] = Field(min_length=2, max_length=MAX_TABLE_ROWS)
    tpr: list[float] = Field(min_length=2, max_length=MAX_TABLE_ROWS)
    cutoff_m: float = Field(gt=0, le=MAX_COORD_M)

    @model_validator(mode="after")
    def _table_shape(self):
        if len(self.range_m) != len(self.tpr):
            raise ValueError(f"range_m has {len(self.range_m)} entries but tpr has {len(self.tpr)}")
        if any(b <= a for a, b in zip(self.range_m, self.range_m[1:])) or self.range_m[0] < 0:
            raise ValueError(f"range_m must be non-negative and strictly increasing: {self.range_m}")
        bad = [t for t in self.tpr if not 0.5 <= t <= 1]
        if bad:
            raise ValueError(f"tpr values must lie in [0.5, 1] (a sensor no better than chance at worst): {bad}")
        return self


SensorConfig = Annotated[Union[LogisticSensor, TableSensor], Field(discriminator="model")]


class RewardConfig(StrictModel):
    """What a look is worth to the tree (belief/reward.py): the paper's entropy drop with its R_p (positive,
    belief >= 0.5) and R_n (negative, belief < 0.5) weights, or the probability of confirming a target."""

    positive_weight: float = Field(ge=0, le=1e6)
    negative_weight: float = Field(ge=0, le=1e6)
    objective: Literal["entropy", "find_probability"] = "entropy"  # find_probability ignores the weights


class PlannerConfig(StrictModel):
    extend_distance_m: float = Field(ge=1, le=100_000)
    near_radius_m: float = Field(gt=0, le=MAX_COORD_M)
    prune_radius_m: float = Field(ge=0, le=MAX_COORD_M)
    planning_time_s: float | None = Field(default=5.0, gt=0, le=3600)  # null: no time limit (give planning_iterations)
    planning_iterations: int | None = Field(default=None, gt=0, le=10_000_000)  # with a time: whichever comes first
    seed: int = Field(default=0, ge=0, le=2**63 - 1)
    eval_piece_m: float | None = Field(default=None, ge=1, le=100_000)
    sample_spacing_m: float = Field(default=10.0, ge=1, le=50)  # pose spacing of sampled paths: budget_m / it poses
    viewpoint_v: float = Field(default=0.6, ge=-1, le=1)  # image row informed samples aim at (1 = bottom edge)
    near_loop: Literal["paper", "fast"] = "paper"  # when the Near loop runs (planning/tigris.py, docs/planning.md)

    @model_validator(mode="after")
    def _a_planning_limit(self):
        if self.planning_time_s is None and self.planning_iterations is None:
            raise ValueError("give planning_time_s, planning_iterations or both: a plan needs a limit")
        return self


class TerrainConfig(StrictModel):
    """The ground under the search (terrain/): a DEM and how it is sampled."""

    dem: str = Field(min_length=1, max_length=4096)  # an SRTM .hgt tile or a GeoTIFF; relative to the mission file
    margin_m: float = Field(default=500.0, ge=0, le=20_000)  # the DEM must cover the area plus this [m]
    step_m: float = Field(default=30.0, ge=1, le=1000)  # the ground is sampled this often [m]


class SafetyConfig(StrictModel):
    min_clearance_m: float = Field(default=50.0, ge=0, le=5000)  # every leg and the loiter this high above the DEM [m]


class WindConfig(StrictModel):
    """The forecast wind, planned with until the autopilot's estimate arrives (autopilot/wind.py)."""

    from_deg: float = Field(ge=0, lt=360, allow_inf_nan=False)  # where it comes from, clockwise from north
    speed_m_s: float = Field(ge=0, le=100, allow_inf_nan=False)


class Mission(StrictModel):
    """A whole mission file, with every shape resolved to local east/north metres."""

    name: str = Field(min_length=1, max_length=200)
    origin: OriginConfig
    area: AreaConfig
    grid: GridConfig
    prior: PriorConfig
    vehicle: VehicleConfig
    camera: CameraConfig
    sensor: SensorConfig
    reward: RewardConfig
    planner: PlannerConfig
    terrain: TerrainConfig | None = None  # None: flat ground at the origin's altitude
    safety: SafetyConfig = Field(default_factory=SafetyConfig)
    wind: WindConfig | None = None  # the forecast; None: calm until the autopilot says otherwise
    _source_sha256: str | None = PrivateAttr(default=None)
    _ground: Any = PrivateAttr(default=None)

    @property
    def ground(self):
        """The `terrain.ground.Terrain` under the area (read when the mission was parsed), or None on flat ground."""
        return self._ground

    @property
    def source_sha256(self) -> str | None:
        """SHA-256 (hex) of the UTF-8 text this mission was parsed from (recorded in plan.json)."""
        return self._source_sha256

    @model_validator(mode="after")
    def _wind_below_airspeed(self):
        if self.wind is not None and self.wind.speed_m_s >= self.vehicle.airspeed_m_s:
            raise ValueError(f"wind.speed_m_s ({self.wind.speed_m_s:g}) is at or above vehicle.airspeed_m_s "
                             f"({self.vehicle.airspeed_m_s:g}): the aircraft could not make headway")
        return self

    @model_validator(mode="after")
    def _resolve_latlon(self):
        """Convert every latitude/longitude form to local metres, so later code reads one form."""
        origin = self.origin.geo()

        def en(points, key: str):
            lat, lon = np.asarray(points, dtype=float).T
            east, north, up = origin.to_enu(lat, lon, np.full_like(lat, origin.alt_amsl_m))
            if np.any(np.abs(up) > MAX_LATLON_DROP_M):  # far away (or beyond the horizon): not flat ground
                raise ValueError(f"{key} lies too far from the origin for a flat local frame (the Earth curves "
                                 f"{float(np.max(np.abs(up))):.0f} m away from its tangent plane; at most {MAX_LATLON_DROP_M:g} m)")
            return [(float(e), float(n)) for e, n in zip(np.atleast_1d(east), np.atleast_1d(north))]

        updates: dict[str, Any] = {}
        if self.area.polygon_latlon_deg is not None:
            updates["area"] = AreaConfig(polygon_en_m=en(self.area.polygon_latlon_deg, "area.polygon_latlon_deg"), margin_m=self.area.margin_m)
        gaussians = [
            g if g.center_latlon_deg is None
            else g.model_copy(update={"center_en_m": en([g.center_latlon_deg], f"prior.gaussians[{k}].center_latlon_deg")[0], "center_latlon_deg": None})
            for k, g in enumerate(self.prior.gaussians)
        ]
        polygons = [
            p if p.polygon_latlon_deg is None
            else p.model_copy(update={"polygon_en_m": en(p.polygon_latlon_deg, f"prior.polygons[{k}].polygon_latlon_deg"), "polygon_latlon_deg": None})
            for k, p in enumerate(self.prior.polygons)
        ]
        updates["prior"] = self.prior.model_copy(update={"gaussians": gaussians, "polygons": polygons})
        self.__dict__.update(updates)  # frozen to users; this validator is the one writer
        return self

    @property
    def area_en_m(self) -> np.ndarray:
        """The search polygon as an (N, 2) array of [east_m, north_m], counter-clockwise."""
        poly = np.asarray(self.area.polygon_en_m, dtype=float)
        return poly if geometry.signed_area_m2(poly) > 0 else poly[::-1].copy()

    @property
    def eval_piece_m(self) -> float:
        """Length of the pieces the common evaluator cuts every path into [m]."""
        return self.planner.eval_piece_m or self.planner.extend_distance_m


def _extent_problems(m: Mission) -> list[InputProblem]:
    """Shapes given as latitude/longitude far from the origin, and grids too large to allocate."""
    problems: list[InputProblem] = []
    shapes = [("area", np.asarray(m.area.polygon_en_m, dtype=float))]
    shapes += [(f"prior.gaussians[{k}]", np.asarray([g.center_en_m], dtype=float)) for k, g in enumerate(m.prior.gaussians)]
    shapes += [(f"prior.polygons[{k}]", np.asarray(p.polygon_en_m, dtype=float)) for k, p in enumerate(m.prior.polygons)]
    for key, points in shapes:
        if not np.all(np.abs(points) <= MAX_COORD_M):
            problems.append(InputProblem(key, f"lies more than {MAX_COORD_M / 1000:g} km from the origin"))
    if problems:
        return problems
    area = shapes[0][1]
    width_m, height_m = area.max(axis=0) - area.min(axis=0)
    cells = math.ceil(width_m / m.grid.cell_size_m) * math.ceil(height_m / m.grid.cell_size_m)
    if cells > MAX_GRID_CELLS:
        problems.append(InputProblem("grid.cell_size_m", f"{m.grid.cell_size_m:g} m cells over the area's "
                                f"{width_m:.0f} x {height_m:.0f} m make {cells:.3g} cells, more than {MAX_GRID_CELLS:,}; "
                                "use larger cells"))
    return problems


def _semantic_problems(m: Mission) -> list[InputProblem]:
    """Checks that need the whole file: polygon shape, shapes inside the area, start pose."""
    problems = _extent_problems(m)
    if problems:
        return problems  # the shapes below would be meaningless (or too costly to test)
    area = np.asarray(m.area.polygon_en_m, dtype=float)
    area_key = "area.polygon_en_m"
    cross = geometry.self_intersection(area)
    if cross is not None:
        problems.append(InputProblem(area_key, f"the polygon intersects itself (edges {cross[0]} and {cross[1]})"))
    elif abs(geometry.signed_area_m2(area)) < m.grid.cell_size_m**2:
        problems.append(InputProblem(area_key, "the polygon's area is smaller than one grid cell"))
    elif empty := _empty_grid_problems(m, area):
        return empty  # nothing to search: the checks below would say it again
    for k, g in enumerate(m.prior.gaussians):
        e, n = g.center_en_m
        if not geometry.contains(area, e, n):
            problems.append(InputProblem(f"prior.gaussians[{k}]", f"centre ({e:.0f} E, {n:.0f} N) m lies outside the search area"))
    for k, p in enumerate(m.prior.polygons):
        poly = np.asarray(p.polygon_en_m, dtype=float)
        if geometry.self_intersection(poly) is not None:
            problems.append(InputProblem(f"prior.polygons[{k}]", "the polygon intersects itself"))
        if not np.any(geometry.contains(area, poly[:, 0], poly[:, 1])):
            problems.append(InputProblem(f"prior.polygons[{k}]", "no vertex lies inside the search area"))
    problems += _expected_targets_problems(m)
    s = m.vehicle.start
    band = m.vehicle.altitude_agl_m
    if not band.min_m <= s.alt_agl_m <= band.max_m:
        problems.append(InputProblem("vehicle.start.alt_agl_m", f"{s.alt_agl_m} is outside the altitude band [{band.min_m}, {band.max_m}]"))
    if not geometry.contains(area, s.east_m, s.north_m):
        problems.append(InputProblem("vehicle.start", f"({s.east_m:.0f} E, {s.north_m:.0f} N) m lies outside the search area"))
    if m.planner.near_radius_m < m.planner.extend_distance_m:
        problems.append(InputProblem("planner.near_radius_m", f"{m.planner.near_radius_m} is smaller than extend_distance_m ({m.planner.extend_distance_m})"))
    return problems


def _empty_grid_problems(m: Mission, area: np.ndarray) -> list[InputProblem]:
    """A sliver of an area, thinner than a cell, holds no cell's centre: there would be nothing to search."""
    from tigris_companion.belief.grid import grid_geometry  # the grid module imports this one

    east, north = grid_geometry(m).centres_en_m()
    if np.any(geometry.contains(area, east, north)):
        return []
    return [InputProblem("area.polygon_en_m", f"no {m.grid.cell_size_m:g} m grid cell has its centre inside the "
                                              "polygon (it is thinner than a cell): use smaller cells")]


def _expected_targets_problems(m: Mission) -> list[InputProblem]:
    """`prior.expected_targets` must leave every scaled cell a probability: below 1 and above 0 somewhere."""
    wanted = m.prior.expected_targets
    if wanted is None:
        return []
    from tigris_companion.belief.grid import prior_map  # the grid module imports this one

    prob = prior_map(m)[1]
    total, highest = float(prob.sum()), float(prob.max())
    key = "prior.expected_targets"
    if total <= 0:
        return [InputProblem(key, "the prior map is zero in every cell, so there is nothing to scale")]
    peak = highest * wanted / total
    if peak >= 1:
        limit = total / highest
        return [InputProblem(key, f"{wanted:g} targets would give the map's highest cell P = {peak:.2f}; "
                                  f"this map's shape holds at most {limit:.3g}")]
    return []


def parse_mission(text: str, source: str = "<mission>") -> Mission:
    """Validate mission YAML text; raise ConfigError with every problem found."""
    mission = parse_yaml_model(
        text, Mission, source,
        semantic_check=_semantic_problems,
        union_tags={"sensor": ("logistic", "table")},  # pydantic puts the sensor's tag into locations
        renamed=RENAMED_KEYS,
        top_level_hint="a mission file is a mapping of keys (name, origin, area, ...)",
    )
    mission._source_sha256 = text_sha256(text)
    if mission.terrain is not None:
        mission._ground = _read_ground(mission, text, source)
    return mission


def _read_ground(mission: Mission, text: str, source: str):
    """The mission's `Terrain`, its DEM resolved against the mission file's folder; a ConfigError naming terrain.dem."""
    from tigris_companion.terrain.dem import TerrainError, read_dem  # pyproj loads only for a mission with terrain
    from tigris_companion.terrain.ground import terrain_for

    t = mission.terrain
    path = Path(t.dem).expanduser()
    if not path.is_absolute():
        path = Path(source).parent / path
    try:
        return terrain_for(read_dem(path), mission.origin.geo(), mission.area_en_m, t.margin_m, t.step_m)
    except TerrainError as err:
        line = text_key_line(text, source, ("terrain", "dem"))
        raise ConfigError(source, [InputProblem("terrain.dem", str(err), line)]) from None


def text_sha256(text: str) -> str:
    """SHA-256 (hex) of `text` as UTF-8: the same as of the file it was read from."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def load_mission(path: str | Path | None = None) -> Mission:
    """Load and validate a mission file (the embedded default when `path` is None)."""
    path = Path(path) if path is not None else DEFAULT_MISSION
    return parse_mission(read_config_text(path), source=str(path))
