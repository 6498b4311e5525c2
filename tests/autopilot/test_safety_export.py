"""Safety checks (nothing unsafe passes) and the QGC .plan / WPL 110 exports."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from tigris_companion.autopilot.dialect import dialect
from tigris_companion.autopilot.errors import SafetyError
from tigris_companion.autopilot.export import parse_wpl, qgc_plan_text, wpl_text
from tigris_companion.autopilot.mavlink_ids import FRAME_TO_NON_INT
from tigris_companion.autopilot.mission_items import MissionOptions, plan_to_items
from tigris_companion.autopilot.plan_file import plan_from_dict
from tigris_companion.autopilot.safety import SafetyLimits, enforce, violations
from tigris_companion.errors import ExitCode
from tigris_companion.testing.plan_builders import ORIGIN, plan_dict


def _setup(kind="ardupilot", **plan_kw):
    plan = plan_from_dict(plan_dict(**plan_kw))
    items = plan_to_items(plan, MissionOptions(kind=kind))
    limits = SafetyLimits(polygon_en_m=plan.polygon_en_m, origin=plan.origin, alt_min_agl_m=plan.alt_min_agl_m,
                          alt_max_agl_m=plan.alt_max_agl_m, margin_m=50.0, skip_seq0=dialect(kind).home_at_seq0)
    return plan, items, limits


def test_a_good_mission_passes():
    _, items, limits = _setup()
    assert violations(items, limits) == []


def test_outside_area_altitude_and_count_violations_are_all_reported():
    plan, items, limits = _setup()
    far_lat, far_lon, _ = ORIGIN.to_geodetic(1700.0, 0.0, 0.0)  # 200 m outside a 1500 m half-size box
    items[3] = replace(items[3], x=round(float(far_lat) * 1e7), y=round(float(far_lon) * 1e7))
    items[4] = replace(items[4], z=250.0)
    limits = replace(limits, max_items=len(items) - 1)
    with pytest.raises(SafetyError) as info:
        enforce(items, limits)
    text = "\n".join(info.value.violations)
    assert "seq 3" in text and "outside the search area" in text
    assert "seq 4" in text and "altitude 250.0" in text
    assert "exceed the autopilot's limit" in text
    assert info.value.exit_code == ExitCode.SAFETY


def test_point_inside_the_margin_is_allowed():
    _, items, limits = _setup()
    lat, lon, _ = ORIGIN.to_geodetic(1530.0, 0.0, 0.0)  # 30 m outside, margin 50 m
    items[3] = replace(items[3], x=round(float(lat) * 1e7), y=round(float(lon) * 1e7))
    assert violations(items, limits) == []


def test_loiter_circle_poking_out_is_caught():
    _, items, limits = _setup(half_size_m=600.0)
    loiter = items[-1]
    items[-1] = replace(loiter, param3=900.0)
    assert any("loiter circle" in v for v in violations(items, limits))


def test_wpl_round_trips_and_has_home_first():
    plan, items, _ = _setup()
    text = wpl_text(items, kind="ardupilot", home=(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_amsl_m))
    lines = text.splitlines()
    assert lines[0] == "QGC WPL 110"
    assert lines[1].split("\t")[:4] == ["0", "1", "0", "16"]
    assert all(len(line.split("\t")) == 12 for line in lines[1:])
    back = parse_wpl(text)
    assert len(back) == len(items)
    # the file keeps every value; frames are written with their non-INT numbers (6 -> 3)
    for sent, read in zip(items[1:], back[1:]):
        assert read == replace(sent, frame=int(FRAME_TO_NON_INT.get(sent.frame, sent.frame)), x=read.x, y=read.y)
        assert abs(read.x - sent.x) <= 1 and abs(read.y - sent.y) <= 1  # 8 decimals of a degree


def test_qgc_plan_structure():
    _, items, _ = _setup(kind="px4")
    doc = json.loads(qgc_plan_text(items, kind="px4", home=(ORIGIN.lat_deg, ORIGIN.lon_deg, 488.0), cruise_speed_m_s=20.0))
    assert doc["fileType"] == "Plan" and doc["mission"]["version"] == 2 and doc["mission"]["firmwareType"] == 12
    mitems = doc["mission"]["items"]
    assert len(mitems) == len(items)  # PX4: no home among the items
    assert mitems[0]["command"] == 178 and mitems[0]["params"][1] == 20.0
    wp = mitems[1]
    assert wp["frame"] == 3 and wp["AltitudeMode"] == 1 and len(wp["params"]) == 7
    assert wp["params"][4] == pytest.approx(items[1].lat_deg) and wp["Altitude"] == pytest.approx(120.0)
    assert doc["mission"]["plannedHomePosition"] == [ORIGIN.lat_deg, ORIGIN.lon_deg, 488.0]
    assert [m["doJumpId"] for m in mitems] == list(range(1, len(items) + 1))
