"""The service reads the autopilot's wind over real sockets, each autopilot's convention (ArduPilot's WIND:
where it comes from; PX4's WIND_COV: where it blows to), and says which wind it would plan with."""

from __future__ import annotations

import json

import pytest

from tests.service.fake_flight import FakeFlight


@pytest.mark.slow
@pytest.mark.parametrize("profile, source", [("ardupilot", "WIND"), ("px4", "WIND_COV")])
def test_the_wind_estimate_is_read_in_the_autopilots_convention(tmp_path, default_mission, profile, source):
    area = default_mission.area_en_m
    flight = FakeFlight(tmp_path, east_m=float(area[:, 0].mean()), north_m=float(area[:, 1].mean()), profile=profile,
                        start_mode=0 if profile == "px4" else 10)
    flight.vehicle.wind_ne_m_s = (2.0, 6.0)  # blowing to the east-north-east: 6.3 m/s from 252 degrees

    def said_wind(sup) -> bool:
        return any(e.get("source") == source for e in _wind_events(flight))

    flight.fly(until=said_wind)
    first, *rest = _wind_events(flight)
    assert first["source"] == "calm" and "missing" in first["why"]  # before the first estimate: calm (no forecast)
    (estimate,) = [e for e in rest if e["source"] == source]
    assert (estimate["north_m_s"], estimate["east_m_s"]) == pytest.approx((2.0, 6.0), abs=0.01)
    assert "6.3 m/s from 252" in estimate["why"]


def _wind_events(flight: FakeFlight) -> list[dict]:
    path = flight.store.run_dir / "events.jsonl"
    return [e for e in map(json.loads, path.read_text().splitlines()) if e["event"] == "wind"] if path.exists() else []
