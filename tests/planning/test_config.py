"""Mission-file loading: the default loads; every kind of mistake is reported with its key and line."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from tigris_companion.config import DEFAULT_MISSION, load_mission, parse_mission
from tigris_companion.errors import ConfigError, ExitCode


def _text(**changes) -> str:
    data = yaml.safe_load(DEFAULT_MISSION.read_text())
    for dotted, value in changes.items():
        *parents, leaf = dotted.split("__")
        node = data
        for key in parents:
            node = node[int(key)] if key.isdigit() else node[key]
        if value is ...:
            del node[leaf]
        else:
            node[leaf] = value
    return yaml.safe_dump(data, sort_keys=False)


def _problems(text: str) -> list[str]:
    with pytest.raises(ConfigError) as info:
        parse_mission(text, "m.yaml")
    assert info.value.exit_code == ExitCode.CONFIG
    return [str(p) for p in info.value.problems]


def test_default_mission_loads_in_local_metres(default_mission):
    m = default_mission
    assert m.area.polygon_latlon_deg is None and len(m.area.polygon_en_m) == 6
    assert all(g.center_en_m is not None and g.center_latlon_deg is None for g in m.prior.gaussians)
    # 0.0180 deg of latitude north of the origin is about 2 km.
    assert m.area_en_m[:, 1].max() == pytest.approx(2110, abs=15)
    assert m.vehicle.start.yaw_rad == pytest.approx(math.pi / 4)


def test_the_second_campaign_mission_is_another_prior_shape_over_one_angler(default_mission):
    """mission/river-clues.yaml: three clue areas and a river corridor, one expected target, the default
    mission's camera, sensor and budget (the campaign compares planners on both shapes)."""
    from tigris_companion.belief.grid import BeliefGrid
    from tigris_companion.package_data import MISSION_DIR

    river = load_mission(MISSION_DIR / "river-clues.yaml")
    assert len(river.prior.gaussians) == 3 and len(river.prior.polygons) == 1 and river.prior.expected_targets == 1
    assert (river.camera, river.sensor, river.vehicle.budget_m) == (default_mission.camera, default_mission.sensor,
                                                                    default_mission.vehicle.budget_m)
    grid = BeliefGrid.from_mission(river)
    assert grid.prob[grid.inside].sum() == pytest.approx(1.0, rel=1e-9)


def test_every_problem_is_reported_at_once_with_path_and_line():
    text = _text(vehicle__airspeed_m_s=-3, camera__hfov_deg="wide", grid__colour="red", planner__seed=...)
    problems = _problems(text)
    joined = "\n".join(problems)
    assert "vehicle.airspeed_m_s" in joined and "(got -3)" in joined
    assert "camera.hfov_deg" in joined and "'wide'" in joined
    assert "grid.colour: unknown key" in joined
    assert len(problems) == 3, problems  # a missing seed takes its default, so it is no problem
    line_of_airspeed = next(i for i, l in enumerate(text.splitlines(), 1) if "airspeed_m_s" in l)
    assert f"line {line_of_airspeed}: vehicle.airspeed_m_s" in joined


def test_self_intersecting_area_is_rejected():
    text = _text(area__polygon_latlon_deg=[[39.68, -74.62], [39.72, -74.58], [39.68, -74.58], [39.72, -74.62]])
    assert any("intersects itself" in p for p in _problems(text))


def test_prior_outside_area_is_rejected():
    text = _text(prior__gaussians__0__center_latlon_deg=[39.80, -74.60])
    assert any("prior.gaussians[0]" in p and "outside the search area" in p for p in _problems(text))


def test_expected_targets_that_the_map_cannot_hold_are_refused_with_the_limit():
    # The default map: background 0.02, peak 0.45 over ~7,000 cells sums to ~400; 0.45 of 400 is ~890 targets.
    problems = _problems(_text(prior__expected_targets=950))
    assert len(problems) == 1 and problems[0].startswith("line ")
    assert "prior.expected_targets: 950 targets would give the map's highest cell P = 1.0" in problems[0]
    assert problems[0].endswith("this map's shape holds at most 889")
    assert "prior.expected_targets" in _problems(_text(prior__expected_targets=0))[0]
    zero_map = _text(prior__background_probability=0.0, prior__gaussians=[], prior__polygons=[])
    assert "zero in every cell" in _problems(zero_map)[0]
    assert parse_mission(_text(prior__expected_targets=3)).prior.expected_targets == 3


def test_altitude_band_and_start_are_checked():
    text = _text(vehicle__altitude_agl_m={"min_m": 200.0, "max_m": 150.0})
    assert any("min_m (200.0) is above max_m" in p for p in _problems(text))
    text = _text(vehicle__start={"east_m": 0.0, "north_m": 0.0, "alt_agl_m": 300.0, "heading_deg": 0.0})
    assert any("vehicle.start.alt_agl_m" in p for p in _problems(text))


def test_sensor_union_reports_the_right_branch():
    text = _text(sensor={"model": "table", "range_m": [0.0, 100.0, 200.0], "tpr": [0.9, 0.8], "cutoff_m": 500.0})
    assert any("sensor" in p and "range_m has 3 entries but tpr has 2" in p for p in _problems(text))
    text = _text(sensor={"model": "sonar"})
    assert any(p.startswith("line") and "sensor: Input tag 'sonar'" in p for p in _problems(text))


def test_both_forms_of_a_shape_are_refused():
    text = _text(area__polygon_en_m=[[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    assert any("exactly one of polygon_en_m, polygon_latlon_deg" in p for p in _problems(text))


def test_yaml_syntax_error_names_the_line():
    problems = _problems("name: x\norigin: {lat_deg: 1\n")
    assert problems[0].startswith("line ") and "not valid YAML" in problems[0]


def test_duplicate_key_is_a_problem():
    text = DEFAULT_MISSION.read_text().replace("grid:\n  cell_size_m: 50.0\n", "grid:\n  cell_size_m: 50.0\n  cell_size_m: 25.0\n")
    assert any("grid.cell_size_m: duplicate key" in p for p in _problems(text))


def test_missing_file_is_a_config_error(tmp_path: Path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_mission(tmp_path / "nope.yaml")


def test_renamed_planner_keys_name_their_new_names_and_lines():
    """planner.time_limit_s and planner.iterations were renamed: each is reported with its line and new name."""
    text = DEFAULT_MISSION.read_text().replace("  planning_time_s: 5.0\n", "  time_limit_s: 5.0\n  iterations: 60\n")
    line = text.splitlines().index("  time_limit_s: 5.0") + 1
    with pytest.raises(ConfigError) as info:
        parse_mission(text, "m.yaml")
    found = {p.path: (p.line, p.message) for p in info.value.problems}
    assert found == {"planner.time_limit_s": (line, "unknown key: renamed to planner.planning_time_s"),
                     "planner.iterations": (line + 1, "unknown key: renamed to planner.planning_iterations")}


def test_the_planning_limit_is_a_time_an_iteration_count_or_both():
    both = parse_mission(_text(planner__planning_iterations=60))
    assert (both.planner.planning_time_s, both.planner.planning_iterations) == (5.0, 60)  # whichever first
    count = parse_mission(_text(planner__planning_time_s=None, planner__planning_iterations=60))
    assert (count.planner.planning_time_s, count.planner.planning_iterations) == (None, 60)
    assert any("a plan needs a limit" in p for p in _problems(_text(planner__planning_time_s=None)))


def test_a_forecast_wind_the_aircraft_cannot_fly_against_is_refused():
    """`wind:` (the forecast until the autopilot's estimate arrives): at or above the airspeed, or not a
    direction, is a clear error; a plausible one is read."""
    text = yaml.safe_load(DEFAULT_MISSION.read_text())
    airspeed = text["vehicle"]["airspeed_m_s"]
    for wind, needle in (({"from_deg": 270, "speed_m_s": airspeed}, "at or above vehicle.airspeed_m_s"),
                         ({"from_deg": 360, "speed_m_s": 5}, "wind.from_deg"),
                         ({"from_deg": 90, "speed_m_s": "breezy"}, "wind.speed_m_s")):
        problems = _problems(yaml.safe_dump({**text, "wind": wind}, sort_keys=False))
        assert any(needle in p for p in problems), problems
    m = parse_mission(yaml.safe_dump({**text, "wind": {"from_deg": 270, "speed_m_s": 8}}, sort_keys=False))
    assert (m.wind.from_deg, m.wind.speed_m_s) == (270, 8)


def test_a_budget_in_flight_time_is_air_metres_at_the_airspeed():
    """`vehicle.budget_s` (what runs out in wind): read as budget_s x airspeed air metres, counted as flight
    time; given beside budget_m it is refused, as is one out of range."""
    m = parse_mission(_text(vehicle__budget_m=..., vehicle__budget_s=400.0))
    assert m.vehicle.counts_flight_time and m.vehicle.budget_m == pytest.approx(400.0 * m.vehicle.airspeed_m_s)
    assert not parse_mission(_text()).vehicle.counts_flight_time
    assert any("not both" in p for p in _problems(_text(vehicle__budget_s=400.0)))
    assert any("vehicle.budget_s" in p for p in _problems(_text(vehicle__budget_m=..., vehicle__budget_s=-5.0)))
