"""The service over a mission whose DEM says the ground is higher than the plan: an RTL below the
hills makes the mission not flyable; with the RTL raised, every upload is refused by the clearance
check; the journal says where and why, nothing reaches the vehicle, and the service carries on (it
never exits because of what the planner or the vehicle's parameters made)."""

from __future__ import annotations

import json

import pytest

from tests.service.fake_flight import FakeFlight
from tests.terrain.dems import write_hgt
from tigris_companion.autopilot.limits import default_params


@pytest.mark.slow
def test_a_mission_into_a_plateau_is_refused_and_the_service_carries_on(tmp_path, default_mission):
    """The default mission is planned at 100-150 m above its origin (20 m AMSL); the DEM puts the
    ground at 200 m AMSL everywhere (the clearance 50 m)."""
    write_hgt(tmp_path, 39, -75, lambda lat, lon: 200.0 + 0 * lat)
    area = default_mission.area_en_m
    centre = {"east_m": float(area[:, 0].mean()), "north_m": float(area[:, 1].mean())}
    terrain = {"dem": str(tmp_path / "N39W075.hgt"), "step_m": 60.0}

    (tmp_path / "low").mkdir()
    (tmp_path / "high").mkdir()
    low = FakeFlight(tmp_path / "low", **centre, terrain=terrain)  # RTL_ALTITUDE 100 m: 120 m AMSL
    assert low.mission.ground is not None
    low.fly(until=lambda sup: any(e["event"] == "mission_not_flyable" for e in _events(low)))
    (refusal,) = [e for e in _events(low) if e["event"] == "mission_not_flyable"][0]["refusals"]
    assert "RTL at 100 m above home flies at 120 m AMSL" in refusal and "at least 230 m above home" in refusal
    assert low.sup.counters.uploads == 0 and _at_most_home(low)

    high = FakeFlight(tmp_path / "high", **centre, terrain=terrain,
                      params={**default_params("ardupilot"), "RTL_ALTITUDE": 300.0})
    high.fly(until=lambda sup: sup.counters.upload_failures >= 2)
    refused = [e for e in _events(high) if e["event"] == "upload_refused"]
    assert len(refused) >= 2, [e["event"] for e in _events(high)]
    assert "m above the ground at" in refused[0]["error"] and "the clearance is 50 m" in refused[0]["error"]
    assert high.sup.counters.uploads == 0 and _at_most_home(high)


def _at_most_home(flight: FakeFlight) -> bool:
    """The vehicle holds no mission of ours: at most its home item at seq 0."""
    return not any(item.command != 16 or item.seq > 0 for item in flight.vehicle.mission)


def _events(flight: FakeFlight) -> list[dict]:
    path = flight.store.run_dir / "events.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []
