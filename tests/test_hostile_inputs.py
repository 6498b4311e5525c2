"""Hostile and unlucky input (issue 15): every parser gives a clear ConfigError or a correct acceptance, nothing else.

Two kinds of evidence per parser (mission YAML, settings YAML, plan.json):
- the committed corpus under tests/data/hostile/ (written by make_corpus.py: one file per class of
  input in the issue's report, each named accept-* or reject-*);
- hypothesis fuzzing: arbitrary text / bytes, and the valid file with one value swapped for a
  nasty one. An accepted result is then checked to be valid (finite, in range, buildable).
Time per input is measured by tests/bench_hostile_inputs.py, not asserted here.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tigris_companion.autopilot.plan_file import PlanFile, load_plan, parse_plan_json, plan_from_dict
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.config import DEFAULT_MISSION, MAX_GRID_CELLS, Mission, load_mission, parse_mission
from tigris_companion.errors import ConfigError
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.service.settings import Settings, load_settings, parse_settings
from tigris_companion.testing.plan_builders import plan_dict
from tigris_companion.yaml_validation import MAX_FILE_BYTES

CORPUS = Path(__file__).parent / "data" / "hostile"
FUZZ = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

NASTY = st.sampled_from([
    math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-300, 0, -1, 0.0, -0.0, 10**40, -(10**40), 2**63, True, None,
    "", "x" * 5000, "1e3", [], {}, [math.nan, 1.0], [[1e308, 0], [0, 1e308], [0, 0]], {"a": [1, {"b": None}]},
])


def _leaves(node, path=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _leaves(v, path + (i,))
    yield path


def _swap(data, path, value):
    data = copy.deepcopy(data)
    if not path:
        return value
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


def _corpus(kind: str, suffix: str) -> list[Path]:
    files = sorted((CORPUS / kind).glob(f"*{suffix}"))
    assert len(files) >= 10, f"the {kind} corpus is missing: run tests/data/hostile/make_corpus.py"
    return files


def _assert_clear(err: ConfigError) -> None:
    assert err.problems and all(p.path and p.message for p in err.problems)
    assert "Traceback" not in str(err)


# --- the committed corpus ----------------------------------------------------------------

def _assert_settings(settings) -> None:
    assert isinstance(settings, Settings)


# kind -> (file suffix, loader, check of an accepted result)
CORPUS_KINDS = {
    "mission": (".yaml", load_mission, lambda m: _assert_valid_mission(m)),
    "settings": (".yaml", load_settings, _assert_settings),
    "plan": (".json", load_plan, lambda p: _assert_valid_plan(p)),
}


@pytest.mark.parametrize(("kind", "path"), [(kind, path) for kind, (suffix, _, _) in CORPUS_KINDS.items()
                                            for path in _corpus(kind, suffix)],
                         ids=lambda v: v if isinstance(v, str) else v.name)
def test_corpus(kind, path):
    """An ``accept-*`` file loads and is valid; every other file is a clear ConfigError."""
    _, load, check = CORPUS_KINDS[kind]
    if path.name.startswith("accept-"):
        check(load(path))
    else:
        with pytest.raises(ConfigError) as info:
            load(path)
        _assert_clear(info.value)


def test_files_over_the_size_limit_are_refused_before_parsing(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text("name: x\n" + "# padding\n" * (MAX_FILE_BYTES // 10 + 1))
    for load in (load_mission, load_settings):
        with pytest.raises(ConfigError, match="larger than the limit"):
            load(big)


def test_a_plan_of_100000_identical_poses_is_refused(tmp_path):
    """Issue 15: `mission` ran past a minute on it; now it is one clear problem (timed by the benchmark)."""
    doc = plan_dict()
    doc["path"].update(poses_enu=[[0.0, 0.0, 120.0, 0.0]] * 100_000, geodetic=None)
    path = tmp_path / "same.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match="fewer than 2 distinct positions"):
        load_plan(path)


# --- what an accepted input must satisfy --------------------------------------------------

def _assert_valid_mission(m: Mission) -> None:
    numbers = [v for v in _numbers(m.model_dump())]
    assert all(math.isfinite(v) for v in numbers)
    grid = BeliefGrid.from_mission(m)
    assert grid.geometry.size <= MAX_GRID_CELLS
    assert np.all((grid.prob >= 0) & (grid.prob <= 1)) and grid.inside.any()


def _numbers(node):
    if isinstance(node, dict):
        for v in node.values():
            yield from _numbers(v)
    elif isinstance(node, (list, tuple)):
        for v in node:
            yield from _numbers(v)
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        yield float(node)


def _assert_valid_plan(p: PlanFile) -> None:
    for arr in (p.polygon_en_m, p.poses_enu):
        assert np.all(np.isfinite(arr))
    assert len(p.poses_enu) >= 2 and p.airspeed_m_s > 0 and p.min_turn_radius_m > 0 and p.spacing_m > 0
    assert 0 <= p.alt_min_agl_m < p.alt_max_agl_m


# --- fuzzing ------------------------------------------------------------------------------

MISSION = yaml.safe_load(DEFAULT_MISSION.read_text())
MISSION_LEAVES = list(_leaves(MISSION))
SETTINGS_DOC = {"link": {"url": "udpin:0.0.0.0:14550", "mission_timeouts": {"item_s": 0.25}},
                "mission_file": "m.yaml", "data_dir": "data", "observations": {"url": "udp:127.0.0.1:14600"},
                "replanning": {"period_s": 60.0, "entropy_drop_bits": 25.0}, "limits": {"max_items": 700}}
SETTINGS_LEAVES = list(_leaves(SETTINGS_DOC))
PLAN = plan_dict()
PLAN_LEAVES = [p for p in _leaves(PLAN) if not (len(p) > 2 and p[1] in ("poses_enu", "geodetic") and p[2] > 3)]


def _parse_or_refuse(parse, *args):
    try:
        return parse(*args)
    except ConfigError as err:
        _assert_clear(err)
        return None


@pytest.mark.slow
@FUZZ
@given(st.text(max_size=400))
def test_any_text_is_a_mission_or_a_clear_error(text):
    m = _parse_or_refuse(parse_mission, text)
    assert m is None  # no short random text is a whole valid mission


@pytest.mark.slow
@FUZZ
@given(st.sampled_from(MISSION_LEAVES), NASTY)
def test_a_mission_with_one_nasty_value(path, value):
    text = yaml.safe_dump(_swap(MISSION, path, value), allow_unicode=True)
    m = _parse_or_refuse(parse_mission, text)
    if m is not None:
        _assert_valid_mission(m)


@pytest.mark.slow
@FUZZ
@given(st.sampled_from(MISSION_LEAVES), st.floats(allow_nan=True, allow_infinity=True))
def test_a_mission_with_one_arbitrary_float(path, value):
    m = _parse_or_refuse(parse_mission, yaml.safe_dump(_swap(MISSION, path, value)))
    if m is not None:
        _assert_valid_mission(m)


@pytest.mark.slow
@FUZZ
@given(st.text(max_size=400))
def test_any_text_is_settings_or_a_clear_error(text):
    s = _parse_or_refuse(parse_settings, text)
    assert s is None or isinstance(s, Settings)


@pytest.mark.slow
@FUZZ
@given(st.sampled_from(SETTINGS_LEAVES), NASTY)
def test_settings_with_one_nasty_value(path, value):
    s = _parse_or_refuse(parse_settings, yaml.safe_dump(_swap(SETTINGS_DOC, path, value)))
    if s is not None:
        assert all(math.isfinite(v) for v in _numbers(s.model_dump()))


@pytest.mark.slow
@FUZZ
@given(st.binary(max_size=400))
def test_any_bytes_are_plan_json_or_a_clear_error(raw):
    try:
        data = parse_plan_json(raw, "fuzz.json")
    except ConfigError as err:
        _assert_clear(err)
        return
    p = _parse_or_refuse(plan_from_dict, data)
    assert p is None  # no short random bytes are a whole valid plan


@pytest.mark.slow
@FUZZ
@given(st.sampled_from(PLAN_LEAVES), NASTY)
def test_a_plan_with_one_nasty_value(path, value):
    raw = json.dumps(_swap(PLAN, path, value)).encode()  # NaN/Infinity as Python writes them
    p = _parse_or_refuse(lambda: plan_from_dict(parse_plan_json(raw, "fuzz.json")))
    if p is not None:
        _assert_valid_plan(p)


@pytest.mark.slow
@pytest.mark.parametrize("camera", [
    {"hfov_deg": 36.9, "vfov_deg": 36.9, "pitch_from_nadir_deg": 0.0},  # a nadir camera: a rectangular footprint
    {"hfov_deg": 150.0, "vfov_deg": 1.0, "pitch_from_nadir_deg": 0.0},  # the extremes the ranges allow
    {"hfov_deg": 150.0, "vfov_deg": 1.0, "pitch_from_nadir_deg": 65.0},
    {"hfov_deg": 1.0, "vfov_deg": 150.0, "pitch_from_nadir_deg": 0.0},
])
def test_every_camera_the_ranges_allow_plans(camera):
    """Issue 15: accepted camera values crashed the planner with ZeroDivisionError (a footprint with
    parallel sides divided by far_w - near_w = 0 in belief/coverage.py)."""
    from tigris_companion.planning.plan import run_planner
    from tigris_companion.planning.problem import Problem

    m = parse_mission(yaml.safe_dump(_swap(MISSION, ("camera",), camera)))
    plan = run_planner(Problem.from_mission(m), "tigris", seed=0, limit=PlanningLimit(iterations=10))
    assert len(plan.poses_enu) >= 2 and np.all(np.isfinite(plan.poses_enu)) and plan.reward >= 0
