"""The `survey` planner: QGroundControl's survey pattern over the heaviest segment of the prior the budget covers.

The pattern follows mavlink/qgroundcontrol `src/MissionManager/SurveyComplexItem.cc`,
`_rebuildTransectsPhase1WorkerSinglePolygon`: parallel transects one adjusted footprint side
apart (`CameraCalc`: the side less the side overlap; here none, as for the lawnmower), every
other one reversed.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import yaml

from tigris_companion import geometry
from tigris_companion.bench import iros2022
from tigris_companion.cli import main
from tigris_companion.config import parse_mission
from tigris_companion.geometry import arc_length_m
from tigris_companion.planning.evaluate import evaluate_path
from tigris_companion.planning.lawnmower import lawnmower_path
from tigris_companion.planning.plan import min_turn_radius_m, run_planner
from tigris_companion.planning.problem import Problem
from tigris_companion.planning.survey import survey_path, survey_segment, view_extension_m
from tigris_companion.service.settings import ReplanSettings


def _peaked_problem(east_m: float, north_m: float) -> Problem:
    """An iros2022 square (5 km, centred on the origin, start at the centre) with one Gaussian peak."""
    doc = yaml.safe_load(iros2022.scenario(0).text)
    doc["prior"]["gaussians"] = [{"center_en_m": [east_m, north_m], "sigma_m": 350.0, "peak": 0.6}]
    return Problem.from_mission(parse_mission(yaml.safe_dump(doc), source="test"))


def _mass_inside(problem: Problem, corners_en_m: np.ndarray) -> float:
    """Prior mass of the cells whose centres lie in a polygon, counted directly (no prefix sums)."""
    b = problem.belief
    inside = geometry.contains(corners_en_m, b.centres_east_m, b.centres_north_m) & b.inside
    return float(b.prob[inside].sum())


def _sweep_spacing_from_camera(problem: Problem) -> float:
    """The footprint's mean width at the band's middle altitude, from the camera's own corners."""
    lo, hi = problem.altitude_band_m
    c = problem.camera.footprint_en_m(0.0, 0.0, 0.5 * (lo + hi), 0.0, problem.sensor.cutoff_m)
    return 0.5 * (abs(c[0, 1] - c[1, 1]) + abs(c[3, 1] - c[2, 1]))


@pytest.mark.parametrize("case", ["default", "iros2022-0", "iros2022-3", "short"])
def test_survey_stays_inside_the_area_and_within_the_budget(problem, case):
    if case == "default":
        p = problem
    elif case == "short":
        p = Problem.from_mission(problem.mission, budget_m=2500.0)
    else:
        p = Problem.from_mission(iros2022.scenario(int(case.split("-")[1])).mission())
    seg = survey_segment(p)
    assert seg is not None
    poses, _ = survey_path(p)
    np.testing.assert_allclose(poses[0], p.start, atol=1e-9)
    length = arc_length_m(poses)[-1]
    assert length <= p.budget_m + 1e-6
    assert length == pytest.approx(seg.length_m, rel=1e-3)  # transit + sweeps + turns (dense chords cut the arcs)
    assert length > 0.9 * p.budget_m  # the budget is used, not left on the ground
    assert p.within_area(poses)
    assert min_turn_radius_m(poses) >= p.mission.vehicle.min_turn_radius_m * (1 - 1e-3)
    assert np.all(poses[:, 2] == p.start[2])  # one altitude, the start's


def test_sweeps_are_parallel_and_one_footprint_width_apart(problem):
    seg = survey_segment(problem)
    ends = seg.waypoints(float(problem.start[2]))
    assert len(ends) >= 4  # at least two sweeps on the default mission
    starts, stops = ends[0::2, :2], ends[1::2, :2]
    direction = (stops - starts) / np.linalg.norm(stops - starts, axis=1)[:, None]
    along = np.array([math.cos(seg.angle_rad), math.sin(seg.angle_rad)])
    np.testing.assert_allclose(np.abs(direction @ along), 1.0, atol=1e-9)  # parallel
    np.testing.assert_allclose(direction[1:] @ along, -(direction[:-1] @ along), atol=1e-9)  # back and forth
    across = np.array([-along[1], along[0]])
    gaps = np.diff(starts @ across)
    np.testing.assert_allclose(np.abs(gaps), _sweep_spacing_from_camera(problem), rtol=1e-9)
    assert np.all(np.sign(gaps) == np.sign(gaps[0]))  # each sweep next to the last, never back over one
    # The flown path goes through every sweep end, in order.
    _, nodes = survey_path(problem)
    np.testing.assert_allclose(nodes[1:], ends, atol=1e-6)


def test_segment_mass_is_the_prior_in_its_rectangle(problem):
    seg = survey_segment(problem)
    assert seg.mass == pytest.approx(_mass_inside(problem, seg.corners_en_m), rel=1e-9)
    # The rectangle is the sweeps' strips and their viewed extent: the sweeps are its middle.
    a, b = seg.along_m
    along = np.array([math.cos(seg.angle_rad), math.sin(seg.angle_rad)])
    u = seg.corners_en_m @ along
    assert u.min() == pytest.approx(a - view_extension_m(problem) / 2) and u.max() == pytest.approx(b + view_extension_m(problem) / 2)


def test_rectangle_holds_more_prior_than_the_same_sweep_from_the_area_corner():
    p = _peaked_problem(1300.0, -900.0)
    seg = survey_segment(p)
    along = np.array([math.cos(seg.angle_rad), math.sin(seg.angle_rad)])
    across = np.array([-along[1], along[0]])
    rect_u, rect_v = seg.corners_en_m @ along, seg.corners_en_m @ across
    # The same rectangle (same direction, sweeps and lengths) moved to the area's low corner in that frame.
    shift = (p.area_en_m @ along).min() - rect_u.min(), (p.area_en_m @ across).min() - rect_v.min()
    corner = seg.corners_en_m + shift[0] * along + shift[1] * across
    corner_mass = _mass_inside(p, corner)
    assert seg.mass > 3 * corner_mass
    assert geometry.contains(seg.corners_en_m, np.array([1300.0]), np.array([-900.0]))[0]  # it holds the peak
    # The evaluator agrees: the survey earns more than the whole-area lawnmower from its corner.
    assert evaluate_path(p, survey_path(p)[0]) > 2 * evaluate_path(p, lawnmower_path(p)[0])


def test_the_segment_follows_the_prior(problem):
    """Moving the prior's peak moves the rectangle: the plan is a function of the belief it is given."""
    a = survey_segment(_peaked_problem(1300.0, -900.0))
    b = survey_segment(_peaked_problem(-1300.0, 1200.0))
    assert geometry.contains(b.corners_en_m, np.array([-1300.0]), np.array([1200.0]))[0]
    assert not geometry.contains(a.corners_en_m, np.array([-1300.0]), np.array([1200.0]))[0]


def test_survey_never_reads_the_ground_truth(tmp_path):
    """The hidden targets live only in the SITL's world (`sitl/world.py`) and the service's demo; a survey planned
    in a fresh interpreter never imports either, so it cannot read them. Its plan is the same whatever
    targets a world draws from the same prior."""
    code = (
        "import sys, json\n"
        "from tigris_companion.config import load_mission\n"
        "from tigris_companion.planning.plan import run_planner\n"
        "from tigris_companion.planning.problem import Problem\n"
        "plan = run_planner(Problem.from_mission(load_mission()), 'survey', seed=0)\n"
        "mods = sorted(m for m in sys.modules if m.startswith(('tigris_companion.sitl', 'tigris_companion.service')))\n"
        "print(json.dumps({'modules': mods, 'reward': plan.reward}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=tmp_path)
    doc = json.loads(out.stdout.strip().splitlines()[-1])
    assert doc["modules"] == []
    from tigris_companion.config import load_mission
    from tigris_companion.sitl.world import draw_targets

    problem = Problem.from_mission(load_mission())
    plans = []
    for seed in (1, 2):
        draw_targets(problem.belief, np.random.default_rng(seed), 1)
        plans.append(run_planner(problem, "survey", seed=0))
    assert np.array_equal(plans[0].poses_enu, plans[1].poses_enu)
    assert plans[0].reward == pytest.approx(doc["reward"], rel=1e-12)


def test_survey_beats_the_whole_area_lawnmower_on_the_default_mission(problem):
    survey = run_planner(problem, "survey", seed=0)
    lawnmower = run_planner(problem, "lawnmower", seed=0)
    assert survey.reward > 2 * lawnmower.reward
    assert survey.reward == evaluate_path(problem, survey.poses_enu) == survey.internal_reward
    assert survey.iterations == 0 and survey.tree_size == 0


def test_a_budget_shorter_than_any_sweep_flies_the_lawnmower(problem):
    """A sweep is at least one cell long (50 m here)."""
    short = Problem.from_mission(problem.mission, budget_m=40.0)
    assert survey_segment(short) is None
    poses, _ = survey_path(short)
    np.testing.assert_array_equal(poses, lawnmower_path(short)[0])
    assert arc_length_m(poses)[-1] <= 40.0 + 1e-6


def test_survey_is_a_planner_everywhere_one_is_chosen(tmp_path, capsys):
    out = tmp_path / "plan.json"
    assert main(["plan", "--planner", "survey", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["planner"] == "survey"
    assert main(["bench", "--protocol", "iros2022", "--trials", "1", "--planning-iterations", "1", "--planners", "survey,lawnmower",
                 "--seed", "3", "--out", str(tmp_path / "b")]) == 0
    table = (tmp_path / "b" / "table.md").read_text()
    assert "| Survey |" in table and "| Lawnmower |" in table
    assert ReplanSettings(planner="survey").planner == "survey"
    with pytest.raises(SystemExit):
        main(["demo", "--planner", "no-such-planner"])
    assert "survey" in capsys.readouterr().err  # the demo offers it among its choices
