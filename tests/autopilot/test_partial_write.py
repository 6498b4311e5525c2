"""Partial writes, item reads and the marked current item: the machines against the receiver models.

Each receiver rule is ArduPilot's or PX4's, cited where it is pinned; the same wire as
test_mission_protocol.py (in memory, a seeded lossy link, a simulated clock).
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from tests.autopilot.test_mission_protocol import GCS, _items, _stamp, run_pair
from tigris_companion.autopilot.dialect import ARDUPILOT, PX4
from tigris_companion.autopilot.mavlink_ids import MavMissionResult
from tigris_companion.autopilot.messages import msg
from tigris_companion.autopilot.mission_protocol import (
    MissionReader,
    MissionReceiver,
    MissionUploader,
    ReceiverOptions,
    Timeouts,
)


def _holding(options: ReceiverOptions, n: int) -> MissionReceiver:
    items = _items(n)
    return MissionReceiver(options, mission=[options.flavour.read_back(i) for i in items])


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_a_partial_write_through_20_percent_loss_changes_only_its_items(seed):
    """MissionItemProtocol.cpp handle_mission_write_partial_list -> init_send_requests(start, end):
    items start..end requested and written in place (replace_item), the count kept."""
    vehicle = _holding(ReceiverOptions.ardupilot(), 30)
    before = list(vehicle.mission)
    new = [replace(i, z=200.0 + i.seq) for i in _items(8)]
    up = MissionUploader(new, target_system=1, target_component=1, dialect=ARDUPILOT, first_seq=12,
                         timeouts=Timeouts(retries=20))
    run_pair(up, vehicle, loss=0.2, seed=seed)
    written = [ARDUPILOT.read_back(i.with_seq(12 + k)) for k, i in enumerate(new)]
    if up.error is not None:  # only a lost final ACK is not settled by the machine itself
        assert up.error.stage == "ack"
    assert vehicle.mission[12:20] == written
    assert vehicle.mission[:12] == before[:12] and vehicle.mission[20:] == before[20:] and len(vehicle.mission) == 30


def test_ardupilot_refuses_a_partial_write_beyond_its_count_and_px4_ignores_one():
    """ArduPilot: start or end above item_count(), or end < start -> MISSION_ACK ERROR
    (handle_mission_write_partial_list). PX4's MavlinkMissionManager::handle_message has no case
    for MISSION_WRITE_PARTIAL_LIST: no answer."""
    ardupilot = _holding(ReceiverOptions.ardupilot(), 10)
    for start, end in ((11, 11), (5, 11), (6, 5)):
        out = ardupilot.handle(_stamp(msg("MISSION_WRITE_PARTIAL_LIST", start_index=start, end_index=end,
                                          mission_type=0), GCS), 0.0)
        assert [(m.name, m["type"]) for m in out] == [("MISSION_ACK", MavMissionResult.ERROR)]
    out = ardupilot.handle(_stamp(msg("MISSION_WRITE_PARTIAL_LIST", start_index=10, end_index=10,
                                      mission_type=0), GCS), 0.0)
    assert [(m.name, m["seq"]) for m in out] == [("MISSION_REQUEST", 10)]  # end == count appends one
    px4 = _holding(ReceiverOptions.px4(), 10)
    assert px4.handle(_stamp(msg("MISSION_WRITE_PARTIAL_LIST", start_index=2, end_index=4, mission_type=0), GCS),
                      0.0) == []
    with pytest.raises(ValueError, match="no partial writes"):
        MissionUploader(_items(2), target_system=1, target_component=1, dialect=PX4, first_seq=3)


def test_an_item_after_the_transfer_ended_is_an_error_ack_on_ardupilot():
    """GCS_Common.cpp GCS_MAVLINK::handle_mission_item: `if (!prot->receiving)` -> MISSION_ACK
    MAV_MISSION_ERROR. Why the uploader never sends the last item unasked."""
    vehicle = _holding(ReceiverOptions.ardupilot(), 4)
    out = vehicle.handle(_stamp(msg("MISSION_ITEM_INT", **_items(4)[3].to_int_fields(1, 1)), GCS), 0.0)
    assert [(m.name, m["type"]) for m in out] == [("MISSION_ACK", MavMissionResult.ERROR)]


@pytest.mark.parametrize("seed", [5, 6, 7])
def test_ahead_sends_make_a_lossy_ardupilot_upload_faster_and_still_exact(seed):
    """The same 25 items through 20 % loss each way, with and without the sends ahead: the same
    mission stored, in less simulated time (a lost request costs ahead_s, not ArduPilot's 1 s)."""
    items = _items(25)
    times = {}
    for ahead in (True, False):
        vehicle = MissionReceiver(ReceiverOptions.ardupilot())
        model = ARDUPILOT if ahead else replace(ARDUPILOT, takes_next_unasked=False)
        up = MissionUploader(items, target_system=1, target_component=1, dialect=model, timeouts=Timeouts(retries=20))
        times[ahead] = run_pair(up, vehicle, loss=0.2, seed=seed)
        if up.error is not None:
            assert up.error.stage == "ack"
        assert vehicle.mission == [ARDUPILOT.read_back(i) for i in items]
    assert times[True] < 0.7 * times[False], times


@pytest.mark.parametrize("seed", [1, 2])
def test_the_reader_reads_only_the_items_asked_for(seed):
    """ArduPilot answers MISSION_REQUEST_INT for any seq while no upload is being received
    (MissionItemProtocol.cpp handle_mission_request_int)."""
    vehicle = _holding(ReceiverOptions.ardupilot(), 30)
    reader = MissionReader(range(12, 20), target_system=1, target_component=1, timeouts=Timeouts(retries=20))
    run_pair(reader, vehicle, loss=0.2, seed=seed)
    assert reader.error is None and reader.items == vehicle.mission[12:20]


def test_px4_switches_to_the_marked_current_item_with_the_new_mission():
    """mavlink_mission.cpp handle_mission_item_both: an item with current=1 sets
    _transfer_current_seq, passed to update_active_mission as the new mission completes; with none
    marked, navigator/mission_base.cpp updateMavlinkMission keeps the old index, constrained to the
    new count."""
    for marked, expected in ((3, 3), (None, 4)):
        vehicle = _holding(ReceiverOptions.px4(), 10)
        vehicle.current_seq = 8
        items = [replace(i, current=int(i.seq == marked)) for i in _items(5)]
        up = MissionUploader(items, target_system=1, target_component=1, dialect=PX4)
        run_pair(up, vehicle)
        assert up.succeeded and vehicle.current_seq == expected


def test_a_partial_write_waits_out_an_earlier_transfer_the_vehicle_still_receives():
    """Newer ArduPilot answers a partial write DENIED while it still receives another transfer
    (handle_mission_write_partial_list: `if (receiving)`), until upload_timeout_ms ends it: the
    uploader resends on its timer instead of giving up."""
    vehicle = _holding(ReceiverOptions.ardupilot(), 30)
    vehicle.handle(_stamp(msg("MISSION_WRITE_PARTIAL_LIST", start_index=12, end_index=13, mission_type=0), GCS), 0.0)
    assert vehicle.receiving  # a write this GCS left unfinished
    new = [replace(i, z=300.0) for i in _items(3)]
    up = MissionUploader(new, target_system=1, target_component=1, dialect=ARDUPILOT, first_seq=20,
                         timeouts=Timeouts(retries=8))
    elapsed = run_pair(up, vehicle)
    assert up.succeeded, up.error
    assert elapsed > ARDUPILOT.upload_timeout_s  # it waited for the vehicle to give the old one up
    assert vehicle.mission[20:23] == [ARDUPILOT.read_back(i.with_seq(20 + k)) for k, i in enumerate(new)]
