"""Never half a mission: over a flying test vehicle, transfers cut at every stage, the aircraft in AUTO
only ever flies a stretch the service verified.

The independent test vehicle (tigris_companion/testing/fake_vehicle.py) advances through its
stored items in AUTO as it flies, reading each from storage as it starts it, as ArduPlane does
(AP_Mission::advance_current_nav_cmd -> read_cmd_from_storage), while ArduPilot writes an
upload into that storage item by item (MissionItemProtocol.cpp handle_mission_item ->
replace_item); PX4 switches to a completed upload only (mavlink_mission.cpp
update_active_mission); MAVSDK's server keeps an abandoned upload's items
(mission_raw_server_impl.cpp). Between them a radio with 20 % loss each way and blackouts of
0.3 to 5 s at a seeded random moment of every other transfer after the first (count,
items, read-back, jump). The service replans
every few seconds and writes the next stretch as each is flown. Whenever what the
vehicle would fly from its current item changes (``held_log``), in AUTO it must be the tail of a
stretch the service verified (every stretch is saved, verified, in the run store). And the loop
never waited for any of it: a real NOTIFY_SOCKET listener got WATCHDOG=1 on time throughout.
"""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from tests.service.fake_flight import WATCHDOG_USEC, FakeFlight
from tigris_companion.autopilot.dialect import VEHICLE_FLAVOURS
from tigris_companion.autopilot.messages import MissionItem
from tigris_companion.service.states import State
from tigris_companion.testing.fake_vehicle import Faults
from tigris_companion.testing.loopback import LossyUdpProxy

pytestmark = pytest.mark.slow
FLY_S = 30.0  # wall seconds of flight per case, at least
ENOUGH_STRETCHES = 3  # verified uploads and extensions, with a cut transfer among them, before the case may end


def _inside(mission) -> tuple[float, float]:
    area = mission.area_en_m
    return float(area[:, 0].mean()), float(area[:, 1].mean())


def _stretches(flight: FakeFlight, profile: str, verified: bool) -> list[tuple[MissionItem, ...]]:
    """The stretches the service verified (or, with `verified` False, those recorded unverified: accepted by a
    PX4-like vehicle, not read back), as the vehicle stores them (its storage model)."""
    read_back = VEHICLE_FLAVOURS[profile].read_back
    out = []
    for path in sorted((flight.sup.store.run_dir / "missions").glob("*.items.json")):
        doc = json.loads(path.read_text())
        if doc["verified"] is verified:
            out.append(tuple(read_back(MissionItem(**i)) for i in doc["items"]))
    return out


def _tail_of_a_verified_stretch(held: tuple[MissionItem, ...], stretches) -> bool:
    for stretch in stretches:
        seqs = [i.seq for i in stretch]
        if held and held[0].seq in seqs:
            k = seqs.index(held[0].seq)
            if tuple(i.with_seq(i.seq) for i in held) == stretch[k:k + len(held)] and len(held) == len(stretch) - k:
                return True
    return False


class Cutter:
    """Cuts the radio at a random moment 0 to 2.5 s (seeded) into every other transfer: at the count, amid
    the items, at the read-back or at the jump; by turns for 3.5 to 5 s (past link_timeout_s: the
    transfer fails) and for 0.3 to 2 s (the transfer goes on)."""

    def __init__(self, proxy: LossyUdpProxy, seed: int):
        self.proxy, self.rng = proxy, np.random.default_rng(seed)
        self.count = 0
        self._seen: set[int] = set()

    def watch(self, sup) -> None:
        job = sup.jobs.job
        if job is None or job.kind not in ("upload", "extend") or id(job) in self._seen:
            return
        self._seen.add(id(job))
        if len(self._seen) % 2:
            return
        long = self.count % 2 == 0
        delay_s = float(self.rng.uniform(0.0, 2.5))
        length_s = float(self.rng.uniform(3.5, 5.0) if long else self.rng.uniform(0.3, 2.0))
        threading.Timer(delay_s, self.proxy.blackout, (length_s,)).start()
        self.count += 1


@pytest.mark.parametrize("profile, seed", [("ardupilot", 1), ("px4", 3), ("mavsdk", 4)])
def test_the_aircraft_in_auto_flies_only_verified_stretches(tmp_path, default_mission, profile, seed):
    east, north = _inside(default_mission)
    cuts: list[Cutter] = []

    def radio(upstream):
        proxy = LossyUdpProxy(upstream, loss=0.2, seed=seed)
        cuts.append(Cutter(proxy, seed))
        return proxy

    flight = FakeFlight(tmp_path, east_m=east, north_m=north, profile=profile, fly_item_s=0.3, proxy=radio,
                        wall_limit_s=4 * FLY_S, replanning__period_s=3.0, replanning__min_interval_s=2.0,
                        uplink__horizon_m=600.0, uplink__extend_at_m=300.0, uplink__region_items=20,
                        uplink__loiter_during_transfer=profile == "mavsdk",
                        link__mission_timeouts={"retries": 10}, link__command_timeouts={"ack_s": 0.5},
                        start_mode=0 if profile != "ardupilot" else 10)
    first_transfer_s: list[float] = []

    def cut(sup) -> None:  # the transfers after the first (the search has begun) are cut
        if sup.state is State.UPLOADING and not first_transfer_s:
            first_transfer_s.append(time.monotonic())
        if sup.counters.uploads:
            cuts[0].watch(sup)

    def enough(sup) -> bool:  # the work to check, not a time: a busy machine transfers less per second
        return (time.monotonic() - flight.t0 >= FLY_S and sup.counters.upload_failures >= 1
                and sup.counters.uploads + sup.counters.extensions >= ENOUGH_STRETCHES)

    flight.fly(until=enough, hook=cut)
    stretches = _stretches(flight, profile, verified=True)
    if not VEHICLE_FLAVOURS[profile].store_incrementally:
        # PX4 makes a transfer's whole mission current as it completes, before it can be read back
        # (mavlink_mission.cpp update_active_mission): a stretch it accepted is whole, if not yet read back
        stretches += _stretches(flight, profile, verified=False)
    auto = VEHICLE_FLAVOURS[profile].auto_mode.custom_mode
    # from the first transfer on (before it, the vehicle flies whatever it had: not the service's)
    flown = [(t, held) for t, mode, held in flight.vehicle.held_log if mode == auto and held and t >= first_transfer_s[0]]
    events = [json.loads(line) for line in (flight.sup.store.run_dir / "events.jsonl").read_text().splitlines()]
    failures = [e for e in events if e["event"] == "upload_failed"]
    bad = [(round(t, 2), [i.seq for i in held]) for t, held in flown if not _tail_of_a_verified_stretch(held, stretches)]
    assert flown and not bad, (f"{profile} flew what was never verified: {bad[:5]} ({len(flown)} samples); "
                               f"transfers: {[(e['job'], e['stage'], e['error'][:80]) for e in failures]}; "
                               f"on record: {[[i.seq for i in s] for s in stretches]}")
    # the loop never waited for the vehicle: WATCHDOG=1 every quarter WATCHDOG_USEC, and never a gap
    # systemd would kill for (a transfer through this radio takes seconds). The design's bound, half of
    # WatchdogSec, is a timing figure: bench/watchdog_bench.py measures it (beside the suite's other
    # workers on 2 cores one loop pass here took 0.82 s)
    pings = flight.watchdog_s
    gaps = [b - a for a, b in zip(pings, pings[1:])]
    assert len(pings) > 2 * FLY_S and max(gaps) < WATCHDOG_USEC / 1e6, max(gaps)
    assert len(stretches) >= ENOUGH_STRETCHES and cuts[0].count >= 1, (len(stretches), cuts[0].count)
    assert failures, "no transfer was cut: the test would prove nothing"


def test_px4_stretch_sent_whole_without_an_ack_is_on_record(tmp_path, default_mission):
    """The radio goes out as PX4 takes the last item (its ACK lost too): PX4 has switched to the
    whole new stretch (mavlink_mission.cpp handle_mission_item_both -> update_active_mission), the
    service heard no ACK. It must not claim the stretch verified, and must keep on record that the
    vehicle may fly it: the run store holds it, unverified, as "sent whole, no ACK heard", and it is
    what the vehicle holds."""
    east, north = _inside(default_mission)
    flight = FakeFlight(tmp_path, east_m=east, north_m=north, profile="px4", faults=Faults(drop_final_ack=True),
                        proxy=lambda upstream: LossyUdpProxy(upstream, loss=0.0, seed=0), wall_limit_s=60.0,
                        start_mode=0)
    vehicle, finish = flight.vehicle, flight.vehicle._finish

    def finish_then_out_of_range(peer) -> None:
        finish(peer)
        if vehicle.uploads_accepted == 1:
            flight.proxy.blackout(4.0)  # past link_timeout_s: the service gives the transfer up

    vehicle._finish = finish_then_out_of_range
    flight.fly(until=lambda sup: sup.counters.upload_failures >= 1)
    assert flight.sup.counters.upload_failures == 1 and flight.sup.counters.uploads == 0
    [held] = _stretches(flight, "px4", verified=False)
    notes = [json.loads(p.read_text()).get("note", "") for p in (flight.sup.store.run_dir / "missions").glob("*.items.json")]
    assert any(n.startswith("sent whole, no ACK heard") for n in notes), notes
    assert tuple(vehicle.mission) == held


def test_a_stretch_verified_before_auto_failed_is_on_record_as_verified(tmp_path, default_mission):
    """The stretch is read back and made current, then the switch to AUTO fails (here refused; through
    a radio its ACK can be lost after the vehicle switched, and it flies the stretch). The stretch is
    on record as verified, with why the transfer still counts as failed."""
    east, north = _inside(default_mission)
    flight = FakeFlight(tmp_path, east_m=east, north_m=north, profile="px4", faults=Faults(deny_mode=True),
                        wall_limit_s=60.0, start_mode=0)
    flight.fly(until=lambda sup: sup.counters.upload_failures >= 1)
    docs = [json.loads(p.read_text()) for p in (flight.sup.store.run_dir / "missions").glob("*.items.json")]
    assert [d["verified"] for d in docs] == [True] and docs[0]["note"].startswith("verified; AUTO not confirmed")
    [held] = _stretches(flight, "px4", verified=True)
    assert tuple(flight.vehicle.mission) == held


def test_px4_stretch_sent_whole_when_the_service_stops_is_on_record(tmp_path, default_mission):
    """The service stops (a stop request, the end of a run) after PX4 took a stretch's last item and
    before its read-back is done: PX4 has switched to the whole new stretch (mavlink_mission.cpp
    handle_mission_item_both -> update_active_mission) and flies it in AUTO, the service never
    finished verifying it. Abandoning the transfer does not leave the vehicle on its verified
    stretch: the run store must hold the new one, unverified, as what the vehicle holds."""
    east, north = _inside(default_mission)
    flight = FakeFlight(tmp_path, east_m=east, north_m=north, profile="px4",
                        proxy=lambda upstream: LossyUdpProxy(upstream, loss=0.0, seed=0), wall_limit_s=60.0,
                        start_mode=0)
    vehicle, finish = flight.vehicle, flight.vehicle._finish

    def finish_then_out_of_range(peer) -> None:
        finish(peer)
        flight.proxy.blackout(1.0)  # the read-back cannot be done before the stop below

    vehicle._finish = finish_then_out_of_range
    flight.fly(until=lambda sup: vehicle.uploads_accepted >= 1)  # stops at the next loop pass
    assert flight.sup.counters.uploads == 0 and vehicle.uploads_accepted == 1
    held = _stretches(flight, "px4", verified=False)
    assert held == [tuple(vehicle.mission)], f"the vehicle holds a stretch on no record ({len(held)} unverified)"
    notes = [json.loads(p.read_text()).get("note", "") for p in (flight.sup.store.run_dir / "missions").glob("*.items.json")]
    assert any(n.startswith("sent whole, the service stopped") for n in notes), notes
