"""The service over a mission whose DEM says the ground is higher than the plan: every upload is
refused by the clearance check, the journal says where and why, nothing reaches the vehicle, and the
service carries on (it never exits because of what the planner made)."""

from __future__ import annotations

import json

import pytest

from tests.service.fake_flight import FakeFlight
from tests.terrain.dems import write_hgt


@pytest.mark.slow
def test_a_plan_into_a_plateau_is_refused_and_the_service_carries_on(tmp_path, default_mission):
    """The default mission is planned at 100-150 m above its origin (20 m AMSL); the DEM puts the
    ground at 200 m AMSL everywhere."""
    write_hgt(tmp_path, 39, -75, lambda lat, lon: 200.0 + 0 * lat)
    area = default_mission.area_en_m
    flight = FakeFlight(tmp_path, east_m=float(area[:, 0].mean()), north_m=float(area[:, 1].mean()),
                        terrain={"dem": str(tmp_path / "N39W075.hgt"), "step_m": 60.0})
    assert flight.mission.ground is not None

    def refused_twice(sup):
        return sup.counters.upload_failures >= 2

    flight.fly(until=refused_twice)
    events = [json.loads(line) for line in (flight.store.run_dir / "events.jsonl").read_text().splitlines()]
    refused = [e for e in events if e["event"] == "upload_refused"]
    assert len(refused) >= 2, [e["event"] for e in events]
    assert "m above the ground at" in refused[0]["error"] and "the clearance is 50 m" in refused[0]["error"]
    assert flight.sup.counters.uploads == 0
    assert not any(item.command != 16 or item.seq > 0 for item in flight.vehicle.mission)  # at most home
