"""Against MAVSDK's own mission server (the ``mavsdk`` wheel, MAVSDK 4.x), not our model of it.

`testing/mavsdk_peer.py` runs MAVSDK's MissionRawServer in this process on loopback; a seeded lossy
proxy sits between it and the companion. Pinned here, against the real thing:
- a stretch written as the service writes it to a PX4-dialect vehicle (a whole upload, read back,
  made current) arrives whole through 20 % loss each way;
- DO_SET_MISSION_CURRENT goes unanswered (mission_raw_server_impl.cpp registers MISSION_COUNT,
  MISSION_SET_CURRENT and MISSION_CLEAR_ALL only): the message is used, and learned;
- a transfer cut half-way leaves MAVSDK's incoming-mission callback with fewer items than were
  sent (mission_raw_server_impl.cpp: ``_current_mission = items`` whatever the result): why
  `uplink.loiter_during_transfer` exists, and what ``Dialect.keeps_partial_upload`` models.
"""

from __future__ import annotations

import threading
import time

import pytest

from tigris_companion.autopilot.dialect import PX4
from tigris_companion.autopilot.errors import MissionTransferError
from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.mavlink_ids import COMP_ID_ONBOARD_COMPUTER
from tigris_companion.autopilot.mission_items import MissionOptions
from tigris_companion.autopilot.mission_protocol import Timeouts
from tigris_companion.autopilot.mission_slots import cut_stretch
from tigris_companion.autopilot.mission_upload import UploadConfig, upload_mission
from tigris_companion.autopilot.procedure import run
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.autopilot.stretch_upload import StretchConfig, write_stretch
from tigris_companion.autopilot.plan_file import plan_from_dict
from tigris_companion.testing.loopback import LossyUdpProxy
from tigris_companion.testing.mavsdk_peer import MavsdkMissionServer
from tigris_companion.testing.plan_builders import long_plan_dict

pytestmark = pytest.mark.slow


def _session(url: str) -> tuple[Link, VehicleSession]:
    link = Link.open(url, source_system=1, source_component=COMP_ID_ONBOARD_COMPUTER, accept=(1, 1))
    session = VehicleSession(link)
    session.wait_heartbeat(10.0)
    return link, session


def _wait(predicate, timeout_s: float = 5.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)  # MAVSDK's callback thread reports on its own time; nothing to wait on
    return predicate()


def test_stretches_reach_the_real_mavsdk_server_whole_through_loss():
    plan = plan_from_dict(long_plan_dict(4))
    stretch = cut_stretch(plan, MissionOptions(kind="px4"), 0, 2000.0, 699)
    with MavsdkMissionServer() as server, LossyUdpProxy(("127.0.0.1", server.port), loss=0.2, seed=1) as proxy:
        link, session = _session(proxy.url)
        try:
            reports = [run(session, write_stretch(session, stretch, model=PX4, slots=None, known=None, region=0,
                                                  home=[], config=StretchConfig(), choose_current=min),
                           deadline_s=session.clock() + 120.0) for _ in range(2)]
        finally:
            link.close()
        assert _wait(lambda: len(server.missions) >= 2)
    assert all(r.current_seq is not None for r in reports) and session.set_current_by_message
    # MAVSDK gives up on a transfer after 5 requests for one item; the uploader starts it again; every
    # give-up reports fewer items, every success all of them
    successes = [n for result, n in server.missions if result == "SUCCESS"]
    assert successes == [len(stretch.items)] * 2 and server.missions[-1][0] == "SUCCESS"
    assert all(n < len(stretch.items) for result, n in server.missions if result != "SUCCESS")


def test_a_cut_transfer_leaves_mavsdk_with_the_items_that_arrived():
    plan = plan_from_dict(long_plan_dict(12))
    stretch = cut_stretch(plan, MissionOptions(kind="px4", max_deviation_m=0.5), 0, 100_000.0, 699)
    items = stretch.numbered_from(0)
    with MavsdkMissionServer() as server, LossyUdpProxy(("127.0.0.1", server.port)) as proxy:
        link, session = _session(proxy.url)
        cut = threading.Timer(0.05, proxy.blackout, (8.0,))
        try:
            cut.start()
            with pytest.raises(MissionTransferError):
                upload_mission(session, items, kind=PX4, config=UploadConfig(timeouts=Timeouts(retries=2), timeout_s=6.0))
        finally:
            cut.cancel()
            link.close()
        assert _wait(lambda: server.missions, timeout_s=10.0)
    result, n = server.missions[-1]
    assert result != "SUCCESS" and n < len(items)
