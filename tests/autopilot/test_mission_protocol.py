"""The pure mission-protocol machines against each other, in memory, on a simulated clock.

Messages pass through a seeded lossy "wire"; no sockets. The same machines are tested over
real loopback sockets in test_receiver_loopback.py.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tigris_companion.autopilot.dialect import ARDUPILOT, PX4
from tigris_companion.autopilot.errors import VehicleMission
from tigris_companion.autopilot.mavlink_ids import MavCmd, MavFrame, MavMissionResult
from tigris_companion.autopilot.messages import Message, MissionItem, msg
from tigris_companion.autopilot.mission_compare import differences
from tigris_companion.autopilot.mission_protocol import (
    MissionDownloader,
    MissionReceiver,
    MissionUploader,
    ReceiverOptions,
    Timeouts,
)

GCS = (1, 191)
VEHICLE = (1, 1)


def _items(n: int) -> list[MissionItem]:
    return [
        MissionItem(seq=i, command=int(MavCmd.NAV_WAYPOINT), frame=int(MavFrame.GLOBAL_RELATIVE_ALT_INT),
                    param2=10.0, x=473977420 + 1000 * i, y=85455940 - 700 * i, z=100.0 + i)
        for i in range(n)
    ]


def _stamp(message: Message, src: tuple[int, int]) -> Message:
    return Message(message.name, dict(message.fields), src[0], src[1])


def run_pair(gcs, vehicle: MissionReceiver, *, loss=0.0, seed=0, step_s=0.01, limit_s=120.0):
    """Drive a GCS machine and a receiver until the GCS machine is done; return sim time [s]."""
    rng = np.random.default_rng(seed)
    now = 0.0
    to_vehicle = [_stamp(m, GCS) for m in gcs.start(now)]
    to_gcs: list[Message] = []
    while not gcs.done and now < limit_s:
        for m in to_vehicle:
            if rng.random() >= loss:
                to_gcs += [_stamp(r, VEHICLE) for r in vehicle.handle(m, now)]
        to_vehicle = []
        for m in to_gcs:
            if rng.random() >= loss:
                to_vehicle += [_stamp(r, GCS) for r in gcs.handle(m, now)]
        to_gcs = []
        now += step_s
        to_vehicle += [_stamp(m, GCS) for m in gcs.tick(now)]
        to_gcs += [_stamp(m, VEHICLE) for m in vehicle.tick(now)]
    # deliver what is in flight (a final ACK of a download)
    for m in to_vehicle:
        vehicle.handle(m, now)
    return now


FLAVOURS = [ReceiverOptions.px4(), ReceiverOptions.ardupilot(), ReceiverOptions.mavsdk()]
FLAVOUR_IDS = ["px4", "ardupilot", "mavsdk"]


@pytest.mark.parametrize("options", FLAVOURS, ids=FLAVOUR_IDS)
def test_clean_upload_then_download_round_trips(options):
    items = _items(12)
    vehicle = MissionReceiver(options)
    up = MissionUploader(items, target_system=1, target_component=1, dialect=options.flavour)
    run_pair(up, vehicle)
    assert up.succeeded, up.error
    assert vehicle.generation == 1 and vehicle.mission == [options.flavour.read_back(i) for i in items]
    down = MissionDownloader(target_system=1, target_component=1)
    run_pair(down, vehicle)
    assert down.succeeded, down.error
    assert not differences(items, down.items, kind=options.flavour)
    assert [(i.x, i.y) for i in down.items] == [(i.x, i.y) for i in items]


@pytest.mark.parametrize("options", FLAVOURS, ids=FLAVOUR_IDS)
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_upload_and_download_survive_20_percent_loss(options, seed):
    """The uploader answers requests only, so even the MAVSDK rule (every received item appended,
    mavlink_mission_transfer_server.cpp process_mission_item_int) ends with the right items."""
    items = _items(25)
    vehicle = MissionReceiver(options)
    up = MissionUploader(items, target_system=1, target_component=1, timeouts=Timeouts(retries=20),
                         dialect=options.flavour)
    run_pair(up, vehicle, loss=0.2, seed=seed)
    expected = [options.flavour.read_back(i) for i in items]
    if up.error is not None and up.error.stage == "items":
        # MAVSDK's server gives up silently after 5 requests for one item (process_timeout,
        # retries = 5) and hands what arrived to its result callback, which keeps it as the mission
        # whatever the result (mavlink_mission_transfer_server.cpp callback_and_reset ->
        # _callback(result, _items); mission_raw_server_impl.cpp: _current_mission = items)
        assert options.flavour.requests_per_item == 5 and not vehicle.receiving
        assert vehicle.mission == expected[:len(vehicle.mission)] and len(vehicle.mission) < len(items)
        return
    # a lost final ACK is the one loss the upload cannot recover from on its own
    if up.error is not None:
        assert up.error.stage == "ack" and up.error.vehicle_mission is VehicleMission.UNKNOWN
    assert vehicle.mission == expected
    down = MissionDownloader(target_system=1, target_component=1, timeouts=Timeouts(retries=20))
    run_pair(down, vehicle, loss=0.2, seed=seed + 100)
    assert down.succeeded, down.error
    assert [(i.x, i.y) for i in down.items] == [(i.x, i.y) for i in items]


def test_receiver_answers_wrong_seq_with_invalid_sequence_and_stays_open():
    vehicle = MissionReceiver(ReceiverOptions.ardupilot())
    out = vehicle.handle(_stamp(msg("MISSION_COUNT", count=3, mission_type=0), GCS), 0.0)
    assert [m.name for m in out] == ["MISSION_REQUEST"] and out[0]["seq"] == 0
    item1 = msg("MISSION_ITEM_INT", **_items(3)[1].to_int_fields(1, 1))
    out = vehicle.handle(_stamp(item1, GCS), 0.1)
    assert out[0].name == "MISSION_ACK" and out[0]["type"] == MavMissionResult.INVALID_SEQUENCE
    assert vehicle.receiving
    item0 = msg("MISSION_ITEM_INT", **_items(3)[0].to_int_fields(1, 1))
    out = vehicle.handle(_stamp(item0, GCS), 0.2)
    assert out[0].name == "MISSION_REQUEST" and out[0]["seq"] == 1


def test_receiver_rerequests_then_cancels_after_silence():
    opts = ReceiverOptions.ardupilot()
    vehicle = MissionReceiver(opts)
    vehicle.handle(_stamp(msg("MISSION_COUNT", count=3), GCS), 0.0)
    assert [m["seq"] for m in vehicle.tick(1.01)] == [0]
    assert vehicle.tick(1.5) == []
    out = vehicle.tick(opts.upload_timeout_s + 0.01)
    assert out[0].name == "MISSION_ACK" and out[0]["type"] == MavMissionResult.OPERATION_CANCELLED
    assert not vehicle.receiving


def test_receiver_refuses_second_uploader_and_too_many_items():
    vehicle = MissionReceiver(ReceiverOptions(max_items=5))
    assert vehicle.handle(_stamp(msg("MISSION_COUNT", count=6), GCS), 0.0)[0]["type"] == MavMissionResult.NO_SPACE
    vehicle.handle(_stamp(msg("MISSION_COUNT", count=2), GCS), 0.0)
    other = vehicle.handle(_stamp(msg("MISSION_COUNT", count=2), (255, 190)), 0.1)
    assert other[0]["type"] == MavMissionResult.DENIED and other[0]["target_system"] == 255
    listing = vehicle.handle(_stamp(msg("MISSION_REQUEST_LIST"), (255, 190)), 0.1)
    assert listing[0]["type"] == MavMissionResult.DENIED


def test_incremental_store_leaves_a_mix_atomic_store_keeps_old():
    old = _items(4)
    new = [i.__class__(**{**i.__dict__, "z": 300.0}) for i in _items(4)]
    for options, expect_mix in [(ReceiverOptions.ardupilot(), True), (ReceiverOptions.px4(), False)]:
        vehicle = MissionReceiver(options, mission=old)
        vehicle.handle(_stamp(msg("MISSION_COUNT", count=4), GCS), 0.0)
        vehicle.handle(_stamp(msg("MISSION_ITEM_INT", **new[0].to_int_fields(1, 1)), GCS), 0.1)
        vehicle.tick(100.0)  # upload times out
        assert not vehicle.receiving
        assert vehicle.mission[0].z == (300.0 if expect_mix else old[0].z)
        assert vehicle.mission[1:] == old[1:]


def test_ardupilot_download_returns_home_at_seq0_and_clear_all_255_unsupported():
    vehicle = MissionReceiver(ReceiverOptions.ardupilot(), mission=_items(3))
    vehicle.set_home(47.39, 8.54, 488.0)
    out = vehicle.handle(_stamp(msg("MISSION_REQUEST_INT", seq=0), GCS), 0.0)
    assert out[0].name == "MISSION_ITEM_INT" and out[0]["frame"] == MavFrame.GLOBAL and out[0]["z"] == 488.0
    out = vehicle.handle(_stamp(msg("MISSION_REQUEST", seq=1), GCS), 0.0)
    assert out[0].name == "MISSION_ITEM" and out[0]["x"] == pytest.approx(_items(3)[1].lat_deg)
    out = vehicle.handle(_stamp(msg("MISSION_CLEAR_ALL", mission_type=255), GCS), 0.0)
    assert out[0]["type"] == MavMissionResult.UNSUPPORTED and len(vehicle.mission) == 3
    out = vehicle.handle(_stamp(msg("MISSION_CLEAR_ALL", mission_type=0), GCS), 0.0)
    assert out[0]["type"] == MavMissionResult.ACCEPTED and len(vehicle.mission) == 1


def test_uploader_error_ack_on_count_means_old_mission():
    up = MissionUploader(_items(3), target_system=1, target_component=1)
    up.start(0.0)
    up.handle(_stamp(msg("MISSION_ACK", type=int(MavMissionResult.DENIED)), VEHICLE), 0.1)
    assert up.done and up.error.stage == "count" and up.error.result == "MAV_MISSION_DENIED"
    assert up.error.vehicle_mission is VehicleMission.OLD


def test_uploader_error_ack_mid_upload_is_unknown_with_seq():
    up = MissionUploader(_items(5), target_system=1, target_component=1)
    up.start(0.0)
    for seq in range(3):
        out = up.handle(_stamp(msg("MISSION_REQUEST_INT", seq=seq), VEHICLE), 0.1)
        assert out[0]["seq"] == seq
    up.handle(_stamp(msg("MISSION_ACK", type=int(MavMissionResult.INVALID_SEQUENCE)), VEHICLE), 0.2)
    assert not up.done
    up.handle(_stamp(msg("MISSION_ACK", type=int(MavMissionResult.NO_SPACE)), VEHICLE), 0.2)
    assert up.error.stage == "items" and up.error.seq == 2
    assert up.error.vehicle_mission is VehicleMission.UNKNOWN
    # stopped: nothing more is ever sent
    assert up.tick(100.0) == [] and up.handle(_stamp(msg("MISSION_REQUEST_INT", seq=3), VEHICLE), 100.0) == []


def test_uploader_times_out_after_retries_without_progress():
    up = MissionUploader(_items(2), target_system=1, target_component=1, timeouts=Timeouts(retries=2))
    sent = [m.name for m in up.start(0.0)]
    now = 0.0
    while not up.done:
        now += 0.05
        sent += [m.name for m in up.tick(now)]
    assert sent == ["MISSION_COUNT"] * 3
    assert up.error.stage == "count" and "timeout" in up.error.reason
    assert now == pytest.approx(3 * 1.5, abs=0.2)


def test_uploader_serves_out_of_order_and_legacy_requests():
    items = _items(4)
    up = MissionUploader(items, target_system=1, target_component=1)
    up.start(0.0)
    for seq, name in [(0, "MISSION_REQUEST"), (2, "MISSION_REQUEST_INT"), (1, "MISSION_REQUEST"), (3, "MISSION_REQUEST_INT")]:
        out = up.handle(_stamp(msg(name, seq=seq), VEHICLE), 0.1)
        assert out[0].name == "MISSION_ITEM_INT" and MissionItem.from_message(out[0]) == items[seq]
    up.handle(_stamp(msg("MISSION_ACK", type=0), VEHICLE), 0.2)
    assert up.succeeded


@pytest.mark.parametrize("model", [ARDUPILOT, PX4], ids=["ardupilot", "px4"])
def test_uploader_times_out_on_the_vehicle_cadence_and_never_sends_the_last_item_unasked(model):
    """ArduPilot re-requests after 1 s (GCS_MAVLink/MissionItemProtocol.cpp update()), PX4 after
    250 ms (mavlink_mission.h MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT): the uploader waits retries + 1
    of those periods plus item_s, then gives up. PX4 ignores an item it did not ask for, MAVSDK
    appends it (handle_mission_item_both; process_mission_item_int): nothing unasked is sent. ArduPilot
    stores any item whose seq is its request_i, asked for or not, and answers another seq with
    INVALID_SEQUENCE, the transfer open (MissionItemProtocol.cpp handle_mission_item): after
    ahead_s of silence the uploader sends the last item it sent and the next, up to the one
    before the last (a duplicate of the last, after the transfer ended, is answered with
    MAV_MISSION_ERROR: GCS_Common.cpp handle_mission_item)."""
    timeouts = Timeouts(retries=3)
    up = MissionUploader(_items(3), target_system=1, target_component=1, timeouts=timeouts, dialect=model)
    up.start(0.0)
    assert [m.name for m in up.handle(_stamp(msg("MISSION_REQUEST_INT", seq=0), VEHICLE), 0.0)] == ["MISSION_ITEM_INT"]
    sent, now = [], 0.0
    while not up.done:
        now = round(now + 0.01, 2)
        sent += [(now, m["seq"]) for m in up.tick(now)]
    if model.takes_next_unasked:
        assert sent == [(timeouts.ahead_s, 0), (timeouts.ahead_s, 1)] and up.ahead_sends == 1
    else:
        assert sent == [] and up.ahead_sends == 0
    assert up.resends == 0
    assert now == pytest.approx(4 * (model.rerequest_s + timeouts.item_s), abs=0.02)
    assert up.error.stage == "items" and "the vehicle stopped requesting items" in up.error.reason


def test_a_dialect_that_needs_unsolicited_resends_gets_them():
    up = MissionUploader(_items(3), target_system=1, target_component=1, timeouts=Timeouts(retries=2),
                         dialect=replace(PX4, unsolicited_resends=True))
    up.start(0.0)
    up.handle(_stamp(msg("MISSION_REQUEST_INT", seq=0), VEHICLE), 0.0)
    up.handle(_stamp(msg("MISSION_REQUEST_INT", seq=1), VEHICLE), 0.0)
    assert [m["seq"] for m in up.tick(0.51)] == [1] and up.resends == 1


def test_uploader_leaves_an_earlier_transfers_requests_unanswered():
    """Before the vehicle asks for the first item, a request for another is an earlier transfer's, still
    open on the vehicle (PX4 for 5 s after the last message of it, mavlink_mission.cpp send()): our
    items would complete it as a mission of both. It goes unanswered, and COUNT is resent."""
    up = MissionUploader(_items(4), target_system=1, target_component=1, dialect=PX4)
    up.start(0.0)
    assert up.handle(_stamp(msg("MISSION_REQUEST_INT", seq=2), VEHICLE), 0.1) == []
    assert up.stage == "count" and up.foreign_requests == 1
    assert [m.name for m in up.tick(1.6)] == ["MISSION_COUNT"]
    assert up.handle(_stamp(msg("MISSION_REQUEST_INT", seq=0), VEHICLE), 1.7)[0]["seq"] == 0


def test_mavsdk_rule_appends_a_duplicate_and_ends_with_a_wrong_mission():
    """mavlink/MAVSDK mavlink_mission_transfer_server.cpp ReceiveIncomingMission::process_mission_item_int
    pushes every MISSION_ITEM_INT and sets the next seq to seq + 1: one unsolicited duplicate of
    item 0 leaves four items for a COUNT of 3 (why the uploader never sends one)."""
    items = _items(3)
    vehicle = MissionReceiver(ReceiverOptions.mavsdk())
    vehicle.handle(_stamp(msg("MISSION_COUNT", count=3), GCS), 0.0)
    out = []
    for item in (items[0], items[0], items[1], items[2]):
        out = vehicle.handle(_stamp(msg("MISSION_ITEM_INT", **item.to_int_fields(1, 1)), GCS), 0.1)
    assert out[0].name == "MISSION_ACK" and out[0]["type"] == MavMissionResult.ACCEPTED
    assert [i.x for i in vehicle.mission] == [items[0].x, items[0].x, items[1].x, items[2].x]
    assert differences(items, vehicle.mission, kind="px4")[0] == "count: uploaded 3 items, vehicle holds 4"


def test_mavsdk_rule_gives_up_silently_after_five_requests():
    """process_timeout: re-request every timeout_s (0.5 s) until retries (5) requests were sent,
    then Result::Timeout without any MISSION_ACK to the ground station."""
    vehicle = MissionReceiver(ReceiverOptions.mavsdk())
    requests = vehicle.handle(_stamp(msg("MISSION_COUNT", count=3), GCS), 0.0)
    now = 0.0
    while vehicle.receiving:
        now = round(now + 0.01, 2)
        requests += vehicle.tick(now)
    assert [m.name for m in requests] == ["MISSION_REQUEST_INT"] * 5
    assert now == pytest.approx(2.5, abs=0.02)
