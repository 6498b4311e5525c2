"""The vehicle contract: what any vehicle endpoint must do for the companion (reusable).

Every check takes the companion-side connection URL of a running vehicle endpoint (the test
vehicle in fake_vehicle.py, the JSBSim SITL, a real ArduPlane) and raises AssertionError or a
TigrisError when the endpoint breaks the contract::

    from tigris_companion.testing import vehicle_contract
    vehicle_contract.check_all("udpout:127.0.0.1:14550")
"""

from __future__ import annotations

import math

from tigris_companion.autopilot.dialect import DIALECTS
from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.mavlink_ids import COMP_ID_ONBOARD_COMPUTER, MavMissionResult
from tigris_companion.autopilot.messages import MissionItem, msg
from tigris_companion.autopilot.mission_items import MissionOptions, first_new_item, plan_to_items
from tigris_companion.autopilot.mission_upload import UploadConfig, download_mission, upload_mission
from tigris_companion.autopilot.plan_file import plan_from_dict
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.testing.plan_builders import plan_dict

if not __debug__:  # the checks are assert statements: under `python -O` every one would pass
    raise ImportError("the vehicle contract's checks are assert statements: run it without python -O")


def connect(url: str, *, sysid: int = 1, compid: int = 1, heartbeat_timeout_s: float = 10.0) -> VehicleSession:
    """A companion session (sysid = vehicle's, compid 191) that has heard the HEARTBEAT."""
    link = Link.open(url, source_system=sysid, source_component=COMP_ID_ONBOARD_COMPUTER, accept=(sysid, compid))
    session = VehicleSession(link, target_system=sysid, target_component=compid)
    try:
        session.wait_heartbeat(heartbeat_timeout_s)
    except Exception:
        link.close()
        raise
    return session


def contract_items(kind: str) -> list[MissionItem]:
    """The contract's mission: a straight, a half turn and a straight (~12 items)."""
    return plan_to_items(plan_from_dict(plan_dict()), MissionOptions(kind=kind))


def check_heartbeat(url: str) -> str:
    """The vehicle says which autopilot it is, and is a fixed wing. Returns the kind."""
    session = connect(url)
    try:
        state = session.state
        assert state.kind in DIALECTS, f"HEARTBEAT.autopilot not ArduPilot/PX4: {state.kind}"
        assert state.vehicle_type == 1, f"HEARTBEAT.type {state.vehicle_type} is not MAV_TYPE_FIXED_WING"
        assert state.mode is not None
        return state.kind
    finally:
        session.link.close()


def check_streams(url: str, timeout_s: float = 5.0) -> None:
    """After asking for rates, position, attitude and VFR_HUD arrive, with finite values."""
    session = connect(url)
    try:
        session.request_streams()
        clock = session.clock
        deadline = clock() + timeout_s
        groups = ("position", "attitude", "vfr_hud")
        while clock() < deadline and any(session.state.age_s(g, clock()) > 1.0 for g in groups):
            session.pump(0.05)
        now = clock()
        stale = [g for g in groups if session.state.age_s(g, now) > 1.0]
        assert not stale, f"no fresh {stale} within {timeout_s} s"
        s = session.state
        assert math.isfinite(s.lat_deg) and math.isfinite(s.lon_deg) and math.isfinite(s.airspeed_m_s)
    finally:
        session.link.close()


def check_upload_verify_current_auto(url: str, *, set_auto: bool = True) -> None:
    """Upload, download-compare (through the autopilot's storage model), set the first new item
    current, switch to AUTO."""
    session = connect(url)
    try:
        kind = session.state.kind
        items = contract_items(kind)
        seq = first_new_item(kind)
        report = upload_mission(session, items, kind=kind,
                                config=UploadConfig(set_current=seq, set_auto=set_auto, timeout_s=60.0))
        assert report.verified and report.current_seq == seq
        if set_auto:
            assert session.state.mode in ("AUTO", "AUTO.MISSION"), session.state.mode
        back = download_mission(session)
        assert len(back) == len(items)
    finally:
        session.link.close()


def check_rerequests_drive_the_upload(url: str, timeout_s: float = 3.0) -> None:
    """The vehicle drives an upload: an unanswered request is asked again on its own, every item
    sent in answer to a request is taken, and the last one is acknowledged ACCEPTED. (The
    companion never sends an item nobody asked for, so this is all it relies on.)"""
    session = connect(url)
    try:
        items = contract_items(session.state.kind)[:3]
        ids = {"target_system": session.target_system, "target_component": session.target_component}
        session.link.send("MISSION_COUNT", **ids, count=len(items), mission_type=0)
        first = session.wait_for(lambda m: m.name.startswith("MISSION_REQUEST") and m["seq"] == 0, timeout_s)
        assert first is not None, "no request for item 0"
        again = session.wait_for(lambda m: m.name.startswith("MISSION_REQUEST") and m["seq"] == 0, timeout_s)
        assert again is not None, "the vehicle did not ask again for an unanswered item 0"
        for item in items:
            session.link.send_message(msg("MISSION_ITEM_INT", **item.to_int_fields(**_targets(ids))))
            if item.seq < len(items) - 1:
                req = session.wait_for(lambda m, s=item.seq + 1: m.name.startswith("MISSION_REQUEST") and m["seq"] == s,
                                       timeout_s)
                assert req is not None, f"no request for item {item.seq + 1}"
        ack = session.wait_for(lambda m: m.name == "MISSION_ACK", timeout_s)
        assert ack is not None and ack["type"] == MavMissionResult.ACCEPTED, f"final ACK {ack}"
    finally:
        session.link.close()


def check_wrong_sequence_is_recoverable(url: str) -> None:
    """A wrong-seq item does not end the transfer: the vehicle still takes the right one.
    (ArduPilot and PX4 meet this; a MAVSDK mission server does not, so it is not in check_all.)"""
    session = connect(url)
    try:
        kind = session.state.kind
        items = contract_items(kind)[:3]
        ids = {"target_system": session.target_system, "target_component": session.target_component}
        session.link.send("MISSION_COUNT", **ids, count=len(items), mission_type=0)
        first = session.wait_for(lambda m: m.name in ("MISSION_REQUEST", "MISSION_REQUEST_INT"), 3.0)
        assert first is not None and first["seq"] == 0, "no request for item 0"
        session.link.send_message(msg("MISSION_ITEM_INT", **items[1].to_int_fields(**_targets(ids))))
        reply = session.wait_for(lambda m: m.name in ("MISSION_ACK", "MISSION_REQUEST", "MISSION_REQUEST_INT"), 3.0)
        assert reply is not None, "no answer to a wrong-seq item"
        if reply.name == "MISSION_ACK":
            assert reply["type"] == MavMissionResult.INVALID_SEQUENCE, f"wrong-seq item ended the upload: {reply}"
        for item in items:
            session.link.send_message(msg("MISSION_ITEM_INT", **item.to_int_fields(**_targets(ids))))
            if item.seq < len(items) - 1:
                req = session.wait_for(lambda m, s=item.seq + 1: m.name.startswith("MISSION_REQUEST") and m["seq"] == s, 3.0)
                assert req is not None, f"no request for item {item.seq + 1}"
        ack = session.wait_for(lambda m: m.name == "MISSION_ACK" and m["type"] != MavMissionResult.INVALID_SEQUENCE, 3.0)
        assert ack is not None and ack["type"] == MavMissionResult.ACCEPTED, f"final ACK {ack}"
    finally:
        session.link.close()


def _targets(ids: dict) -> dict:
    return {"target_system": ids["target_system"], "target_component": ids["target_component"]}


def check_all(url: str) -> None:
    check_heartbeat(url)
    check_streams(url)
    check_rerequests_drive_the_upload(url)
    check_upload_verify_current_auto(url)
