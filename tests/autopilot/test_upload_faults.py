"""Upload, verify, set current against the independent test vehicle, with faults injected.

Every failure must be a named error with stage, seq and MAVLink result, and must say what the
vehicle now holds.
"""

from __future__ import annotations

import dataclasses

import pytest

from tigris_companion.autopilot.dialect import VEHICLE_FLAVOURS, dialect, dialect_for_heartbeat
from tigris_companion.autopilot.errors import MissionTransferError, VehicleMission
from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.mission_protocol import Timeouts
from tigris_companion.autopilot.mission_upload import UploadConfig, upload_mission
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.errors import ExitCode
from tigris_companion.testing import vehicle_contract
from tigris_companion.testing.fake_vehicle import FakeVehicle, Faults
from tigris_companion.testing.loopback import LossyUdpProxy

RADIO = Timeouts(retries=10)  # spec timeouts, more retries: the radio-link setting


def _upload(url, profile, **config):
    session = vehicle_contract.connect(url)
    try:
        items = vehicle_contract.contract_items(profile)
        report = upload_mission(session, items, kind=profile, config=UploadConfig(**config))
        return items, report, session.link.counters
    finally:
        session.link.close()


def _flown(kind, stored):
    return dialect(kind).flown(stored)


@pytest.mark.slow
@pytest.mark.parametrize("profile,seed", [("ardupilot", 11), ("px4", 12), ("mavsdk", 13)])
def test_20_percent_loss_each_way_still_uploads_and_verifies(profile, seed):
    """Through a lossy UDP proxy the uploader only answers requests, so the MAVSDK rule (every
    item appended, mavlink_mission_transfer_server.cpp process_mission_item_int) holds the right
    items too; the vehicle's own re-requests (1 s ArduPilot, 0.25 s PX4, 0.5 s MAVSDK) drive it."""
    kind = dialect_for_heartbeat(VEHICLE_FLAVOURS[profile].autopilot).name  # a MAVSDK vehicle says PX4
    with FakeVehicle(profile=profile, heartbeat_hz=4.0) as vehicle:
        with LossyUdpProxy(("127.0.0.1", vehicle.port), loss=0.2, seed=seed) as proxy:
            items, report, _ = _upload(proxy.url, kind, timeouts=RADIO, set_current=dialect(kind).first_new_item)
            assert proxy.dropped > 0
        assert report.verified and report.current_seq is not None
        stored = vehicle.snapshot()
        assert len(stored) == len(items)
        assert [(s.x, s.y) for s in _flown(kind, stored)] == [(i.x, i.y) for i in _flown(kind, items)]


@pytest.mark.slow
@pytest.mark.parametrize("profile,period_s", [("ardupilot", 1.25), ("px4", 0.5)])
def test_stall_mid_upload_is_a_clear_timeout_after_a_second_transfer(profile, period_s):
    """A vehicle that stops re-requesting (ArduPilot every 1 s, MissionItemProtocol.cpp update();
    PX4 every 250 ms, mavlink_mission.cpp send()) is given retries + 1 of its periods (+ item_s),
    then the transfer is started again with MISSION_COUNT; the second one stalls too."""
    lines = []
    with FakeVehicle(profile=profile, faults=Faults(stall_at_seq=4)) as vehicle:
        session = vehicle_contract.connect(vehicle.url)
        try:
            with pytest.raises(MissionTransferError) as info:
                upload_mission(session, vehicle_contract.contract_items(profile), kind=profile,
                               config=UploadConfig(timeout_s=60.0, transfer_attempts=2), progress=lines.append)
        finally:
            session.link.close()
        counts = vehicle.received.count("MISSION_COUNT")
    err = info.value
    assert err.stage == "items" and err.seq == 3 and err.result is None
    # the protocol's own timeout fired (the vehicle's cadence, 6 periods), not the operation deadline
    assert f"timeout: the vehicle stopped requesting items (no request for {6 * period_s:.2f} s" in err.reason
    assert counts == 2 and any("starting the transfer again (2 of 2)" in line for line in lines)
    assert err.vehicle_mission is VehicleMission.UNKNOWN and "MIX" in str(err)
    assert err.exit_code == ExitCode.MISSION


def test_a_cancelled_transfer_is_started_again():
    """ArduPilot answers OPERATION_CANCELLED when it gives an upload up (8 s without an item,
    MissionItemProtocol.cpp update()): the upload starts a new transfer, up to transfer_attempts."""
    faults = Faults(error_ack_at_seq=5, error_ack_result=15)
    lines = []
    with FakeVehicle(profile="ardupilot", faults=faults) as vehicle:
        session = vehicle_contract.connect(vehicle.url)
        try:
            with pytest.raises(MissionTransferError) as info:
                upload_mission(session, vehicle_contract.contract_items("ardupilot"), kind="ardupilot",
                               config=UploadConfig(transfer_attempts=3), progress=lines.append)
        finally:
            session.link.close()
        counts = vehicle.received.count("MISSION_COUNT")
    assert (info.value.stage, info.value.seq, info.value.result) == ("items", 5, "MAV_MISSION_OPERATION_CANCELLED")
    assert counts == 3 and sum("starting the transfer again" in line for line in lines) == 2


@pytest.mark.parametrize("profile,result,name", [("ardupilot", 4, "MAV_MISSION_NO_SPACE"),
                                                  ("px4", 1, "MAV_MISSION_ERROR")])
def test_error_ack_mid_upload_stops_with_seq_and_result(profile, result, name):
    with FakeVehicle(profile=profile, faults=Faults(error_ack_at_seq=5, error_ack_result=result)) as vehicle:
        with pytest.raises(MissionTransferError) as info:
            _upload(vehicle.url, profile)
        assert vehicle.uploads_accepted == 0
        sent = list(vehicle.received)
    err = info.value
    assert (err.stage, err.seq, err.result) == ("items", 5, name)
    assert err.vehicle_mission is VehicleMission.UNKNOWN
    # stopped cleanly: item 5 was the last item sent, no retries after the error ACK
    assert sent.count("MISSION_ITEM_INT") == 6


def test_denied_upload_leaves_the_old_mission():
    with FakeVehicle(profile="ardupilot", faults=Faults(deny_upload=True)) as vehicle:
        before = vehicle.snapshot()
        with pytest.raises(MissionTransferError) as info:
            _upload(vehicle.url, "ardupilot")
        assert vehicle.snapshot() == before
    err = info.value
    assert (err.stage, err.result, err.vehicle_mission) == ("count", "MAV_MISSION_DENIED", VehicleMission.OLD)
    assert "previous mission" in str(err)


@pytest.mark.parametrize("profile", ["ardupilot", "px4"])
def test_download_that_differs_is_detected(profile):
    with FakeVehicle(profile=profile, faults=Faults(corrupt_download_seq=4)) as vehicle:
        with pytest.raises(MissionTransferError) as info:
            _upload(vehicle.url, profile, set_current=1, set_auto=True)
        assert vehicle.custom_mode not in (10, (4 << 16) | (4 << 24)), "no mode change after a failed verify"
    err = info.value
    assert err.stage == "verify" and "seq 4: z is" in err.reason
    assert err.vehicle_mission is VehicleMission.UNKNOWN


def test_lost_final_ack_is_settled_by_the_read_back():
    with FakeVehicle(profile="ardupilot", faults=Faults(drop_final_ack=True)) as vehicle:
        _, report, _ = _upload(vehicle.url, "ardupilot")
    assert not report.ack_received and report.verified
    assert "read-back proves" in report.notes[0]


@pytest.mark.parametrize("given_up, verified", [(1, True), (5, False)])
def test_a_read_back_the_vehicle_gave_up_is_asked_for_again(given_up, verified):
    """A MAVSDK server gives a download up after 5 requests for one item, our re-requests counted,
    and answers no more of that transfer (mavlink_mission_transfer_server.cpp); in the replan bench
    through 20 % loss that failed about one verify in six. The verify sends a new
    MISSION_REQUEST_LIST, a transfer of its own, up to `transfer_attempts` (5)."""
    with FakeVehicle(profile="mavsdk", faults=Faults(give_up_downloads=given_up)) as vehicle:
        if verified:
            _, report, _ = _upload(vehicle.url, "px4")
            assert report.verified
        else:
            with pytest.raises(MissionTransferError) as info:
                _upload(vehicle.url, "px4")
            assert info.value.stage == "download" and "item not received" in info.value.reason
        assert vehicle.downloads_started == given_up + verified


def test_garbage_bytes_on_the_link_are_counted_not_fatal():
    with FakeVehicle(profile="ardupilot", faults=Faults(garbage_every_s=0.01)) as vehicle:
        items, report, counters = _upload(vehicle.url, "ardupilot", set_current=1)
    assert report.verified and report.current_seq == 1
    assert counters.garbage_bytes + counters.bad_crc > 0


def test_set_current_falls_back_to_mission_set_current():
    with FakeVehicle(profile="px4", faults=Faults(no_set_current_command=True)) as vehicle:
        _, report, _ = _upload(vehicle.url, "px4", set_current=2)
        assert vehicle.current_seq == 2
    assert report.current_seq == 2


@pytest.mark.parametrize("scheme", ["udpin", "tcpin"])
def test_vehicle_restart_mid_session_link_recovers(scheme):
    with FakeVehicle(f"{scheme}:127.0.0.1:0", profile="ardupilot") as vehicle:
        link = Link.open(vehicle.url, source_system=1, source_component=191, accept=(1, 1))
        session = VehicleSession(link, link_timeout_s=1.0)
        try:
            session.wait_heartbeat(5.0)
            vehicle.restart(down_s=1.5)
            # the link notices the silence ...
            lost = session.wait_for(lambda m: False, 0.0) is None and _wait_until(session, session.link_lost, 5.0)
            assert lost
            # ... and recovers on its own once the vehicle is back
            session.wait_heartbeat(10.0)
            assert not session.link_lost()
            items = vehicle_contract.contract_items("ardupilot")
            report = upload_mission(session, items, kind="ardupilot", config=UploadConfig(set_current=1))
            assert report.verified
            if scheme == "tcpin":
                assert link.counters.reconnects >= 1
        finally:
            link.close()


def _wait_until(session, predicate, timeout_s) -> bool:
    deadline = session.clock() + timeout_s
    while session.clock() < deadline:
        if predicate():
            return True
        session.pump(0.05)
    return predicate()


def test_reupload_in_auto_confirms_set_current_on_the_next_nav_item():
    """ArduPlane in AUTO executes the DO_CHANGE_SPEED at once and reports the NAV item after it
    in MISSION_CURRENT; a re-upload in flight must still confirm its set-current."""
    with FakeVehicle(profile="ardupilot") as vehicle:
        _upload(vehicle.url, "ardupilot", set_current=1, set_auto=True)
        assert vehicle.custom_mode == 10
        _, report, _ = _upload(vehicle.url, "ardupilot", set_current=1)
        assert report.current_seq == 1 and vehicle.current_seq == 2
        assert vehicle.uploads_accepted == 2


@pytest.mark.parametrize("profile,loiter", [("ardupilot", 12), ("px4", (4 << 16) | (3 << 24))])
def test_a_mode_change_during_the_upload_is_not_overridden_by_auto(profile, loiter):
    """Another ground station switches to LOITER mid-upload: the upload ends without DO_SET_MODE."""
    with FakeVehicle(profile=profile, heartbeat_hz=10.0) as vehicle:
        session = vehicle_contract.connect(vehicle.url)

        def operator_switches(line):
            if line.startswith("verify:"):
                vehicle.custom_mode = loiter
                assert session.wait_for(lambda m: m.name == "HEARTBEAT" and m["custom_mode"] == loiter, 5.0)

        try:
            report = upload_mission(session, vehicle_contract.contract_items(profile), kind=profile,
                                    config=UploadConfig(set_current=dialect(profile).first_new_item, set_auto=True),
                                    progress=operator_switches)
        finally:
            session.link.close()
        assert vehicle.custom_mode == loiter and 176 not in vehicle.commands  # MAV_CMD_DO_SET_MODE
    assert report.verified and report.mode is None
    assert "AUTO not set" in report.notes[-1] and "LOITER" in report.notes[-1]


def test_auto_is_still_set_when_the_mode_did_not_change():
    with FakeVehicle(profile="ardupilot", heartbeat_hz=10.0) as vehicle:
        _, report, _ = _upload(vehicle.url, "ardupilot", set_current=1, set_auto=True)
        assert vehicle.custom_mode == 10
    assert report.mode == "AUTO" and not report.notes


def test_px4_a_new_upload_never_completes_a_transfer_given_up_earlier():
    """PX4 keeps an upload open for 5 s after the last message of it (mavlink_mission.cpp send():
    MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT), re-requesting the item it waits for every 250 ms. The
    companion gives a transfer up sooner (link_timeout_s, here 3 s): the next upload must not answer
    those requests with its own items (here its MISSION_COUNT is lost), or the vehicle completes a
    mission of both transfers and switches to it."""
    first = vehicle_contract.contract_items("px4")
    second = [dataclasses.replace(i, z=i.z + 10.0) for i in first]
    switched: list[list] = []
    with FakeVehicle(profile="px4", heartbeat_hz=4.0) as vehicle, \
            LossyUdpProxy(("127.0.0.1", vehicle.port), loss=0.0) as proxy:
        on_item, handle, finish = vehicle._on_item, vehicle._handle, vehicle._finish
        counts = []

        def on_item_then_out_of_range(m, peer, now):
            on_item(m, peer, now)
            if len(counts) == 1 and vehicle._expected == 3:
                proxy.blackout(3.5)  # the companion gives up at 3 s; the vehicle waits for seq 3 until 5 s

        def handle_losing_the_second_count(m, now):
            if m.get_type() == "MISSION_COUNT":
                counts.append(now)
                if len(counts) == 2:
                    return  # lost on the radio
            handle(m, now)

        def finish_and_log(peer):
            finish(peer)
            switched.append(list(vehicle.mission))

        vehicle._on_item, vehicle._handle, vehicle._finish = (on_item_then_out_of_range, handle_losing_the_second_count,
                                                              finish_and_log)
        session = vehicle_contract.connect(proxy.url)
        session.link_timeout_s = 3.0
        try:
            with pytest.raises(MissionTransferError) as cut:
                upload_mission(session, first, kind="px4", config=UploadConfig(timeouts=RADIO))
            assert cut.value.stage == "items"
            session.wait_heartbeat(5.0)  # the radio is back; the vehicle still waits for seq 3
            report = upload_mission(session, second, kind="px4", config=UploadConfig(timeouts=RADIO))
        finally:
            session.link.close()
    stored = VEHICLE_FLAVOURS["px4"].read_back
    assert all(m in ([stored(i) for i in first], [stored(i) for i in second]) for m in switched), \
        f"the vehicle switched to a mission of both transfers: z = {[[i.z for i in m] for m in switched]}"
    assert report.verified and vehicle.mission == [stored(i) for i in second]
