"""The service reads the autopilot's wind over real sockets, each autopilot's convention (ArduPilot's WIND:
where it comes from; PX4's WIND_COV: where it blows to), says which wind it plans with, and replans in it
when it has moved `replanning.wind_change_m_s` from the wind of the plan it flies."""

from __future__ import annotations

import json

import pytest

from tests.service.fake_flight import FakeFlight
from tigris_companion.service.supervisor import State


@pytest.mark.slow
@pytest.mark.parametrize("profile, source", [("ardupilot", "WIND"), ("px4", "WIND_COV")])
def test_the_wind_estimate_is_read_in_the_autopilots_convention(tmp_path, default_mission, profile, source):
    area = default_mission.area_en_m
    flight = FakeFlight(tmp_path, east_m=float(area[:, 0].mean()), north_m=float(area[:, 1].mean()), profile=profile,
                        start_mode=0 if profile == "px4" else 10, replanning__min_interval_s=0.0)

    def wind_once_searching(sup) -> None:  # the first plan in calm air, then a wind
        if sup.state is State.SEARCHING:
            flight.vehicle.wind_ne_m_s = (2.0, 6.0)  # blowing to the east-north-east: 6.3 m/s from 252 degrees

    def replanned_in_wind(sup) -> bool:
        return sup.planner.mark.wind_en_m_s != (0.0, 0.0)

    flight.fly(until=replanned_in_wind, hook=wind_once_searching)
    assert flight.sup.planner.mark.wind_en_m_s == pytest.approx((6.0, 2.0), abs=0.01)  # east, north
    request = flight.sup.planner.job.request  # the plan in the new wind grows a new tree: the old one's edges were calm
    assert request.wind_en_m_s == flight.sup.planner.mark.wind_en_m_s and flight.settings.replanning.reuse_tree
    assert request.reuse_tree is False
    assert any("the wind changed by 6.3 m/s" in (e.get("why") or "") for e in _events(flight, "state"))
    first, *rest = _events(flight, "wind")
    assert first["source"] == "calm" and "missing" in first["why"]  # before the first estimate: calm (no forecast)
    (estimate,) = [e for e in rest if e["source"] == source]
    assert (estimate["north_m_s"], estimate["east_m_s"]) == pytest.approx((2.0, 6.0), abs=0.01)
    assert "6.3 m/s from 252" in estimate["why"]


def _events(flight: FakeFlight, name: str) -> list[dict]:
    path = flight.store.run_dir / "events.jsonl"
    return [e for e in map(json.loads, path.read_text().splitlines()) if e["event"] == name] if path.exists() else []
