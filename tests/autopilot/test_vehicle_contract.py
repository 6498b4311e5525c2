"""The vehicle contract against the independent test vehicle, as ArduPilot, PX4 and a MAVSDK mission
server, over UDP and TCP."""

from __future__ import annotations

import time

import pytest

from tigris_companion.testing import vehicle_contract
from tigris_companion.testing.fake_vehicle import FakeVehicle, Faults

CASES = [("ardupilot", "udpin"), ("ardupilot", "tcpin"), ("px4", "udpin"), ("px4", "tcpin"),
         ("mavsdk", "udpin"), ("mavsdk", "tcpin")]
KIND = {"ardupilot": "ardupilot", "px4": "px4", "mavsdk": "px4"}  # a MAVSDK vehicle reports PX4 here


@pytest.mark.parametrize("profile,scheme", CASES, ids=[f"{p}-{s}" for p, s in CASES])
def test_heartbeat_and_streams(profile, scheme):
    with FakeVehicle(f"{scheme}:127.0.0.1:0", profile=profile) as vehicle:
        assert vehicle_contract.check_heartbeat(vehicle.url) == KIND[profile]
        vehicle_contract.check_streams(vehicle.url)
        assert vehicle.message_intervals, "the companion asked for rates with SET_MESSAGE_INTERVAL"
        # the companion identified itself: vehicle's sysid, compid 191, ONBOARD_CONTROLLER / AUTOPILOT_INVALID
        assert (1, 191, 18, 8) in vehicle.peer_heartbeats


@pytest.mark.parametrize("profile,scheme", CASES, ids=[f"{p}-{s}" for p, s in CASES])
def test_upload_verify_set_current_and_auto(profile, scheme):
    with FakeVehicle(f"{scheme}:127.0.0.1:0", profile=profile) as vehicle:
        vehicle_contract.check_upload_verify_current_auto(vehicle.url)
        assert vehicle.uploads_accepted == 1
        assert vehicle.current_seq == (1 if profile == "ardupilot" else 0)
        assert len(vehicle.snapshot()) == len(vehicle_contract.contract_items(KIND[profile]))
        assert vehicle.custom_mode == (10 if profile == "ardupilot" else (4 << 16) | (4 << 24))


@pytest.mark.parametrize("profile", ["ardupilot", "px4", "mavsdk"])
def test_rerequests_drive_the_upload(profile):
    with FakeVehicle(profile=profile) as vehicle:
        vehicle_contract.check_rerequests_drive_the_upload(vehicle.url)


@pytest.mark.parametrize("profile", ["ardupilot", "px4"])
def test_wrong_sequence_is_recoverable(profile):
    """ArduPilot answers a wrong-seq item with INVALID_SEQUENCE and keeps the transfer open
    (MissionItemProtocol.cpp handle_mission_item); PX4 ignores it (mavlink_mission.cpp
    handle_mission_item_both, "Item sequence not expected, ignore item")."""
    with FakeVehicle(profile=profile) as vehicle:
        vehicle_contract.check_wrong_sequence_is_recoverable(vehicle.url)


def test_a_mavsdk_server_appends_an_unasked_item():
    """MAVSDK's ReceiveIncomingMission::process_mission_item_int appends every item and asks for
    seq + 1: an item nobody asked for corrupts the transfer (why the uploader never sends one)."""
    with FakeVehicle(profile="mavsdk") as vehicle:
        with pytest.raises(AssertionError, match="no request for item 1"):
            vehicle_contract.check_wrong_sequence_is_recoverable(vehicle.url)


def test_stream_rates_fall_back_to_request_data_stream():
    with FakeVehicle(profile="ardupilot", faults=Faults(no_message_interval=True)) as vehicle:
        vehicle_contract.check_streams(vehicle.url)
        deadline = time.monotonic() + 3.0
        while not vehicle.data_streams and time.monotonic() < deadline:
            time.sleep(0.01)  # the vehicle thread handles the request; poll for it with a deadline
        assert not vehicle.message_intervals and vehicle.data_streams


def test_the_udp_vehicle_shares_its_port_with_no_later_socket():
    """mavutil binds udpin with SO_REUSEADDR, which lets a later socket with it bind the same port
    (port 0 may even pick it); the test vehicle clears it, so a second bind is refused."""
    import socket

    vehicle = FakeVehicle()
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other:
            other.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            with pytest.raises(OSError):
                other.bind(("127.0.0.1", vehicle.port))
    finally:
        vehicle.stop()
