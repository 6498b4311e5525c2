"""A polygon that makes no shape is a mission-file error with its key and line (issue 24, section 4).

Repeated vertices, every vertex on one line, and an area thinner than a grid cell used to reach
the grid (`ValueError: zero-size array`, a ZeroDivisionError in the sampler) and exit 1, which
systemd restarts; they are now exit 3, whether in the search area or in a prior polygon.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from tigris_companion import geometry
from tigris_companion.errors import ExitCode
from tests.planning.test_config import _problems, _text

SQUARE = [[-1000.0, -1000.0], [1000.0, -1000.0], [1000.0, 1000.0], [-1000.0, 1000.0]]
START = {"east_m": 0.0, "north_m": 0.0, "alt_agl_m": 120.0, "heading_deg": 45.0}
LATLON = [[39.6820, -74.6240], [39.6800, -74.5770], [39.7000, -74.5740], [39.7180, -74.5800]]


def _line(text: str, key: str, after: str = "") -> int:
    """The 1-based line a problem with the list under the first ``key:`` after ``after`` names: the
    list's own first line, below its key."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if after in line) if after else 0
    return next(i for i, line in enumerate(lines) if i >= start and line.strip().lstrip("- ").startswith(f"{key}:")) + 2


def _area(polygon, key="polygon_en_m", start=START, polygons=()) -> str:
    """The default mission with this search area and these prior polygons (no lat/lon prior shapes)."""
    return _text(area={key: polygon}, prior__gaussians=[], prior__polygons=list(polygons), vehicle__start=start)


@pytest.mark.parametrize("polygon, why", [
    ([[0.0, 0.0]] * 4, "vertex 1 repeats vertex 0 (0, 0)"),  # the file
    (SQUARE[:2] + [SQUARE[1]] + SQUARE[2:], "vertex 2 repeats vertex 1 (1000, -1000)"),
    (SQUARE + [SQUARE[0]], "the last vertex repeats the first (-1000, -1000)"),
    (SQUARE[:2] + [SQUARE[2], SQUARE[1], SQUARE[3]], "vertex 3 repeats vertex 1"),  # touches itself
    ([[0.0, 0.0], [1000.0, 0.0], [2000.0, 0.0]], "every vertex lies on one line"),
    ([[0.0, 0.0], [1000.0, 1000.0], [2000.0, 2000.0], [500.0, 500.0]], "every vertex lies on one line"),
])
def test_a_degenerate_area_is_named_with_its_key_and_line(polygon, why):
    text = _area(polygon)
    problems = _problems(text)
    assert len(problems) == 1, problems
    assert problems[0].startswith(f"line {_line(text, 'polygon_en_m')}: area.polygon_en_m: ") and why in problems[0]


def test_a_degenerate_lat_lon_area_names_the_lat_lon_key():
    text = _area([LATLON[0]] * 4, key="polygon_latlon_deg")
    assert _problems(text) == [f"line {_line(text, 'polygon_latlon_deg')}: area.polygon_latlon_deg: vertex 1 repeats "
                               "vertex 0 (39.682, -74.624): every vertex must be a distinct point"]
    on_a_meridian = [[39.68, -74.6], [39.69, -74.6], [39.70, -74.6]]
    assert "every vertex lies on one line" in _problems(_area(on_a_meridian, key="polygon_latlon_deg"))[0]


def test_a_degenerate_prior_polygon_is_named_with_its_index():
    text = _text(prior__polygons__0__polygon_latlon_deg=[[39.6850, -74.6020]] * 3)
    line = _line(text, "polygon_latlon_deg", after="polygons:")
    assert _problems(text) == [f"line {line}: prior.polygons[0].polygon_latlon_deg: vertex 1 repeats vertex 0 "
                               "(39.685, -74.602): every vertex must be a distinct point"]
    flat = {"polygon_en_m": [[0.0, 0.0], [100.0, 0.0], [50.0, 0.0]], "probability": 0.1}
    text = _area(SQUARE, polygons=[flat])
    line = _line(text, "polygon_en_m", after="polygons:")
    assert _problems(text) == [f"line {line}: prior.polygons[0].polygon_en_m: every vertex lies on one line: "
                               "the polygon has no area"]


def test_an_area_thinner_than_a_cell_is_refused_not_a_crash():
    """Larger than one cell, but no cell's centre inside: the sampler divided by zero."""
    sliver = [[-2000.0, 0.0], [2000.0, 0.0], [2000.0, 3.0]]  # 6,000 m2, 3 m thin, 50 m cells
    text = _area(sliver, start={**START, "east_m": 1990.0, "north_m": 1.0})
    assert _problems(text) == [f"line {_line(text, 'polygon_en_m')}: area.polygon_en_m: no 50 m grid cell has its centre inside the polygon "
                        "(it is thinner than a cell): use smaller cells"]


def test_a_real_but_thin_shape_is_not_degenerate():
    assert geometry.degeneracy(np.array([[0.0, 0.0], [10_000.0, 0.0], [10_000.0, 0.01]])) is None
    assert geometry.degeneracy(np.array(LATLON)) is None
    bow_tie = np.array([[0.0, 0.0], [100.0, 100.0], [100.0, 0.0], [0.0, 100.0]])  # signed area 0: self_intersection's
    assert geometry.signed_area_m2(bow_tie) == 0 and geometry.degeneracy(bow_tie) is None


@pytest.mark.parametrize("polygon, why", [
    ([[0.0, 0.0]] * 4, "vertex 1 repeats vertex 0"),
    ([[0.0, 0.0], [1000.0, 0.0], [2000.0, 0.0]], "every vertex lies on one line"),
])
def test_plan_exits_3_naming_the_file_the_key_and_the_line(tmp_path, polygon, why):
    mission = tmp_path / "flat.yaml"
    text = _area(polygon)
    mission.write_text(text)
    proc = subprocess.run([sys.executable, "-m", "tigris_companion.cli", "plan", str(mission),
                           "--out", str(tmp_path / "plan.json")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == ExitCode.CONFIG, proc.stderr
    assert "Traceback" not in proc.stderr
    assert f"{mission}: 1 problem" in proc.stderr and f"line {_line(text, 'polygon_en_m')}: area.polygon_en_m: " in proc.stderr and why in proc.stderr
    assert not (tmp_path / "plan.json").exists()
