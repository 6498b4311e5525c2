"""The vehicle-side MissionReceiver against the companion's uploader over real UDP and TCP."""

from __future__ import annotations

import threading

import pytest

from tigris_companion.autopilot.dialect import dialect
from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.mavlink_ids import MavCmd, MavFrame
from tigris_companion.autopilot.messages import MissionItem
from tigris_companion.autopilot.mission_compare import differences
from tigris_companion.autopilot.mission_protocol import MissionDownloader, MissionUploader, ReceiverOptions, Timeouts
from tigris_companion.autopilot.mission_upload import UploadConfig, upload_mission
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.testing.loopback import LossyUdpProxy, ReceiverEndpoint


def _items(n):
    return [MissionItem(seq=i, command=int(MavCmd.NAV_WAYPOINT), frame=int(MavFrame.GLOBAL_RELATIVE_ALT_INT),
                        param2=8.0, x=473977420 + 900 * i, y=85455940 + 500 * i, z=120.0) for i in range(n)]


def _session(url):
    link = Link.open(url, source_system=1, source_component=191, accept=(1, 1))
    return VehicleSession(link)


FLAVOURS = [ReceiverOptions.px4(), ReceiverOptions.ardupilot(), ReceiverOptions.mavsdk()]
FLAVOUR_IDS = ["px4", "ardupilot", "mavsdk"]


@pytest.mark.parametrize("scheme", ["udpin", "tcpin"])
@pytest.mark.parametrize("options", FLAVOURS, ids=FLAVOUR_IDS)
def test_receiver_takes_an_upload_and_serves_it_back(scheme, options):
    items = _items(30)
    with ReceiverEndpoint(f"{scheme}:127.0.0.1:0", options) as vehicle:
        session = _session(vehicle.url)
        try:
            session.wait_heartbeat(5.0)
            assert dialect(session.state.kind).home_at_seq0 == options.home_at_seq0
            up = session.run(MissionUploader(items, target_system=1, target_component=1, dialect=options.flavour))
            assert up.succeeded, up.error
            down = session.run(MissionDownloader(target_system=1, target_component=1))
            assert down.succeeded, down.error
        finally:
            session.link.close()
        assert vehicle.receiver.mission == [options.flavour.read_back(i) for i in items]
        assert not differences(items, down.items, kind=options.flavour)
        if options.home_at_seq0:  # ArduPilot: seq 0 comes back as the current home
            assert down.items[0].frame == MavFrame.GLOBAL and down.items[0].z == 488.0


@pytest.mark.slow
@pytest.mark.parametrize("options", FLAVOURS, ids=FLAVOUR_IDS)
def test_receiver_upload_through_20_percent_loss(options):
    """upload_mission through a lossy UDP proxy against each flavour, MAVSDK's append-every-item
    rule included (mavlink_mission_transfer_server.cpp, process_mission_item_int)."""
    items = _items(12)
    with ReceiverEndpoint("udpin:127.0.0.1:0", options) as vehicle:
        host, port = vehicle.link.local_address
        with LossyUdpProxy((host, port), loss=0.2, seed=7) as proxy:
            session = _session(proxy.url)
            try:
                session.wait_heartbeat(5.0)
                report = upload_mission(session, items, kind=options.flavour,
                                        config=UploadConfig(timeouts=Timeouts(retries=10), timeout_s=300.0))
            finally:
                session.link.close()
            assert proxy.dropped > 0
        assert report.verified
        assert vehicle.receiver.mission == [options.flavour.read_back(i) for i in items]



def test_answers_to_another_ground_station_are_ignored():
    """A second GCS (255/190) keeps asking for the mission list during our upload; the vehicle
    answers it (DENIED while receiving, MISSION_COUNT otherwise) on the same link. Those answers
    are addressed to 255/190 and must not end or confuse our upload and download."""
    items = _items(30)
    with ReceiverEndpoint("udpin:127.0.0.1:0", ReceiverOptions.px4()) as vehicle:
        other = Link.open(vehicle.url, source_system=255, source_component=190)
        stop = threading.Event()

        def pester():
            while not stop.is_set():
                other.send("MISSION_REQUEST_LIST", target_system=1, target_component=1)
                other.recv(0.005)

        thread = threading.Thread(target=pester, daemon=True)
        session = _session(vehicle.url)
        try:
            session.wait_heartbeat(5.0)
            thread.start()
            up = session.run(MissionUploader(items, target_system=1, target_component=1))
            down = session.run(MissionDownloader(target_system=1, target_component=1))
        finally:
            stop.set()
            thread.join(timeout=2.0)
            session.link.close()
            other.close()
        assert up.succeeded, up.error
        assert down.succeeded and len(down.items) == len(items)
