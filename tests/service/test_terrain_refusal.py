"""The service over a mission whose DEM puts the ground far above the origin: an RTL below the hills
makes the mission not flyable (the journal says where and why, nothing reaches the vehicle, and the
service carries on: it never exits because of the vehicle's parameters); with the RTL raised, the
plan's heights are above the DEM and the uploaded mission clears it."""

from __future__ import annotations

import json

import pytest

from tests.service.fake_flight import FakeFlight
from tests.terrain.dems import write_hgt
from tigris_companion.autopilot.limits import default_params


@pytest.mark.slow
def test_over_a_plateau_a_low_rtl_is_refused_and_the_mission_flies_above_the_dem(tmp_path, default_mission):
    """The default mission (origin 20 m AMSL, heights 100-150 m above ground); the DEM puts the ground at
    200 m AMSL everywhere (the clearance 50 m)."""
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
    high.fly(until=lambda sup: sup.counters.uploads >= 1)
    assert not [e for e in _events(high) if e["event"] == "upload_refused"]
    home_amsl_m = high.mission.origin.alt_amsl_m  # the test vehicle's home is at the origin
    flown = [i for i in high.vehicle.mission if i.command in (16, 17) and i.seq > 0]
    assert flown and all(i.frame == 3 for i in flown)  # relative altitudes, computed over the DEM
    assert min(i.z for i in flown) + home_amsl_m >= 200.0 + 100.0 - 0.5  # the band's floor above the plateau


def _at_most_home(flight: FakeFlight) -> bool:
    """The vehicle holds no mission of ours: at most its home item at seq 0."""
    return not any(item.command != 16 or item.seq > 0 for item in flight.vehicle.mission)


def _events(flight: FakeFlight) -> list[dict]:
    path = flight.store.run_dir / "events.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


@pytest.mark.slow
@pytest.mark.parametrize("profile, spacing, frame, why", [
    ("ardupilot", 100, 10, ""),
    ("ardupilot", 0, 3, "the autopilot reports no terrain data here (TERRAIN_REPORT)"),
    ("px4", 100, 6, "px4 refuses it"),
])
def test_the_terrain_frame_goes_to_arduplane_with_terrain_data_only(tmp_path, default_mission, profile, spacing, frame,
                                                                     why):
    """`uplink.altitude_frame: terrain` over the plateau: ArduPilot reporting terrain data (TERRAIN_REPORT
    spacing nonzero, none pending: AP_Terrain::send_terrain_report) gets heights above the terrain (frame 11,
    returned as 10 by AP_Mission), within the band; without data, relative altitudes over our DEM (3 as
    ArduPilot returns them); PX4, which refuses frames 10 and 11 (mavlink_mission.cpp
    parse_mavlink_mission_item: MAV_MISSION_UNSUPPORTED_FRAME), relative altitudes (6 as PX4 returns
    them). The journal says which and why."""
    write_hgt(tmp_path, 39, -75, lambda lat, lon: 200.0 + 0 * lat)
    area = default_mission.area_en_m
    flight = FakeFlight(tmp_path, east_m=float(area[:, 0].mean()), north_m=float(area[:, 1].mean()), profile=profile,
                        terrain={"dem": str(tmp_path / "N39W075.hgt"), "step_m": 60.0}, uplink__altitude_frame="terrain",
                        params={**default_params(profile), "RTL_ALTITUDE": 300.0, "RTL_RETURN_ALT": 300.0},
                        start_mode=0 if profile == "px4" else 10)
    flight.vehicle.terrain_spacing_m = spacing
    flight.fly(until=lambda sup: sup.counters.uploads >= 1)
    flown = [i for i in flight.vehicle.mission if i.command in (16, 17) and i.seq > 0]
    assert flown and all(i.frame == frame for i in flown)
    if frame == 10:
        assert all(100.0 - 0.5 <= i.z <= 150.0 + 0.5 for i in flown)  # the band, above the plateau
    assert [e["why"] for e in _events(flight) if e["event"] == "altitude_frame"] == ([why] if why else [])
