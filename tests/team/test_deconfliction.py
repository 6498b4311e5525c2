"""A plan that crosses another aircraft's plan is refused (team.separation): the service against the test
vehicle, with a second aircraft's real team link circling where the aircraft is, in its height band. Once
that aircraft moves its plan 100 m higher, the next plan is uploaded."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from tests.service.fake_flight import FakeFlight
from tests.service.sitl_flight import free_udp_port
from tigris_companion.team.link import TeamLink
from tigris_companion.team.wire import PeerPlan

pytestmark = pytest.mark.slow


def _circling(east_m: float, north_m: float, up_m: float, start_unix_s: float, plan_id: int) -> PeerPlan:
    """Twenty laps of radius 100 m about a point (about ten minutes at 20 m/s)."""
    a = np.linspace(0.0, 20 * 2 * math.pi, 20 * 64)
    poses = np.column_stack([east_m + 100 * np.cos(a), north_m + 100 * np.sin(a), np.full(len(a), up_m)])
    return PeerPlan.along("a2", plan_id, poses, start_unix_s, 20.0, (up_m - 10, up_m + 10), step_m=10.0)


def test_a_plan_crossing_another_aircrafts_is_refused_until_it_moves_to_another_band(tmp_path, default_mission):
    area = default_mission.area_en_m
    east, north = float(area[:, 0].mean()), float(area[:, 1].mean())
    own_port, peer_port = free_udp_port(), free_udp_port()
    flight = FakeFlight(tmp_path, east_m=east, north_m=north, wall_limit_s=90.0, start_mode=10,
                        team__aircraft_id="a1", team__url=f"udp:127.0.0.1:{own_port}",
                        team__peers=[f"127.0.0.1:{peer_port}"], team__digest_period_s=0.5)
    peer = TeamLink("a2", ("127.0.0.1", peer_port), [("127.0.0.1", own_port)], None, time.monotonic,
                    digest_period_s=0.5)
    moved: list[float] = []
    sent_s = [-math.inf]

    def hook(sup) -> None:
        peer.poll()
        now = sup.history.newest_unix_s
        if now is None or time.monotonic() < sent_s[0] + 0.5:
            return
        sent_s[0] = time.monotonic()
        if sup.counters.plan_conflicts >= 2 and not moved:
            moved.append(now)
        up = 220.0 if moved else 120.0  # the aircraft flies at 120 m; its band is the mission's 100-150 m
        peer.publish_plan(_circling(east, north, up, now, 1 + len(moved)))

    try:
        flight.fly(until=lambda sup: sup.counters.uploads >= 1, hook=hook)
    finally:
        peer.close()
    sup = flight.sup
    events = [json.loads(line) for line in (sup.store.run_dir / "events.jsonl").read_text().splitlines()]
    conflicts = [e for e in events if e["event"] == "plan_conflict"]
    uploads = [e for e in events if e["event"] == "uploaded"]
    assert sup.counters.plan_conflicts >= 2 and len(conflicts) == sup.counters.plan_conflicts
    assert all(c["origin"] == "a2" and c["horizontal_m"] < 150.0 and c["vertical_m"] < 30.0 for c in conflicts)
    assert conflicts[0]["after_s"] < 30.0  # where the aircraft is now
    assert moved and uploads, "the plan after the other aircraft climbed away was uploaded"
    assert max(c["n"] for c in conflicts) < uploads[0]["n"]  # nothing uploaded while the plans crossed
