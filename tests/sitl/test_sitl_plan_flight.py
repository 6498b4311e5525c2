"""The SITL flies a real TIGRIS plan: the mission items the companion would upload.

Golden data (tests/sitl/data/default_tigris_plan.json, its "source" says how it was made): the
70 ArduPilot items of a TIGRIS plan over the default mission (chords within 5 m of the Dubins
curve, acceptance radius 0 as plan_to_items sends it to ArduPilot, arcs at exactly the 100 m minimum radius) and the plan's dense
path. Flown with ``bench/flight_check.py``'s helpers (in-process, lock-step); the figures are in
docs/sitl.md.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tigris_companion.bench.flight_check import (DEFAULT_PLAN, distance_to_path, fly_plan, load_plan,
                                                 with_acceptance)
from tigris_companion.config import load_mission
from tigris_companion.sitl.runner import autopilot_params

ITEMS, PATH = load_plan(DEFAULT_PLAN)


def _fly(items):
    mission = load_mission()
    params = autopilot_params(mission)
    track = fly_plan(mission, params, (0.0, 0.0), items)
    horiz, vert = distance_to_path(np.c_[track.east, track.north, track.up][::10], PATH)
    return params, track, horiz, vert


@pytest.fixture(scope="module")
def as_uploaded():
    return _fly(ITEMS)


@pytest.fixture(scope="module")
def fixed_radius():
    return _fly(with_acceptance(ITEMS, 10.0))


def test_the_whole_plan_is_flown_in_about_its_length(as_uploaded):
    _, track, _, _ = as_uploaded
    assert track.seq[-1] == len(ITEMS) - 1
    length = np.hypot(*np.diff(PATH[:, :2], axis=0).T).sum()
    assert length / 20.0 < track.t[-1] < 1.15 * length / 20.0


def test_a_fixed_acceptance_radius_runs_outside_the_arcs(fixed_radius):
    """With param2 = 10 m (what the companion sent before 2026-12-17) ArduPlane takes the acceptance radius as given and skips its turn
    anticipation (ArduPilot/ardupilot ArduPlane/commands_logic.cpp ``Plane::verify_nav_wp``:
    ``if (cmd_acceptance_distance > 0) acceptance_distance_m = cmd_acceptance_distance``), so
    each 63 m chord of a 100 m arc is switched 10 m before its end and L1, 81 m ahead, runs
    some 20 m outside the arc (measured: median 6.9 m, 95 % 20.7 m). Height within 3 m."""
    _, _, horiz, vert = fixed_radius
    assert np.median(horiz) < 10.0
    assert np.quantile(horiz, 0.95) < 25.0
    assert horiz.max() < 40.0
    assert np.quantile(np.abs(vert), 0.95) < 3.0


def test_plan_as_uploaded_follows_the_dubins_path(as_uploaded):
    """param2 = 0 (ArduPilot's dialect default): the next chord starts ``AP_L1_Control::turn_distance(WP_RADIUS,
    next_turn_angle)`` before each waypoint (min(WP_RADIUS, L1) scaled by turn angle / 90 deg),
    and the track stays within a few metres of the Dubins path (measured: 3.6 m, 95 % 9.9 m)."""
    _, track, horiz, _ = as_uploaded
    assert track.seq[-1] == len(ITEMS) - 1
    assert np.median(horiz) < 5.0
    assert np.quantile(horiz, 0.95) < 15.0


def test_plan_turns_are_limited_by_the_roll_limit_only(as_uploaded):
    """The SITL does not enforce the planner's minimum radius (that is the planner's business):
    sustained turns (3 s of track) are no tighter than ROLL_LIMIT_DEG allows at the ground speed
    flown, V^2 / (g tan(limit)), less 5 % for roll overshoot."""
    params, track, _, _ = as_uploaded
    vg = np.hypot(track.v_north, track.v_east)
    tightest = float(np.min(vg)) ** 2 / (9.80665 * math.tan(params.bank_limit_rad))
    assert track.turn_radius_m(window_s=3.0).min() >= 0.95 * tightest
