"""Vehicle state (freshness, NaN, modes) and the COMMAND_LONG machine, pure, on a simulated clock."""

from __future__ import annotations

import math

import pytest

from tigris_companion.autopilot.command_protocol import CommandTimeouts, CommandTransaction
from tigris_companion.autopilot.mavlink_ids import MavCmd, MavResult
from tigris_companion.autopilot.messages import Message
from tigris_companion.autopilot.dialect import dialect, px4_custom_mode
from tigris_companion.autopilot.vehicle_state import VehicleState, mode_name


def _m(name, **fields):
    return Message(name, fields, 1, 1)


def test_state_tracks_groups_with_ages_and_ignores_nan():
    s = VehicleState()
    s.update(_m("HEARTBEAT", type=1, autopilot=3, base_mode=129, custom_mode=10, system_status=4), 1.0)
    s.update(_m("GLOBAL_POSITION_INT", lat=473977420, lon=85455940, alt=608000, relative_alt=120000,
                vx=1800, vy=0, vz=-50, hdg=9000), 2.0)
    s.update(_m("ATTITUDE", roll=0.1, pitch=0.0, yaw=1.5), 2.0)
    s.update(_m("ATTITUDE", roll=math.nan, pitch=0.0, yaw=1.6), 3.0)
    s.update(_m("STATUSTEXT", severity=6, text="Mission: 2 WP"), 3.5)
    assert (s.kind, s.mode, s.armed) == ("ardupilot", "AUTO", True)
    assert s.lat_deg == pytest.approx(47.397742) and s.alt_rel_m == 120.0 and s.velocity_ned_m_s[2] == -0.5
    assert s.roll_rad == 0.1 and s.yaw_rad == 1.5 and s.nan_values == 1  # the NaN message left it alone
    assert s.age_s("heartbeat", 5.0) == 4.0 and s.age_s("attitude", 5.0) == 3.0
    assert math.isinf(s.age_s("home", 5.0))
    assert s.statustexts[-1][2] == "Mission: 2 WP"
    assert not s.update(_m("SYS_STATUS"), 4.0)


def test_px4_mode_names_and_auto_request():
    assert mode_name("px4", px4_custom_mode(4, 4)) == "AUTO.MISSION"
    assert mode_name("px4", px4_custom_mode(3, 0)) == "POSCTL"
    ardupilot, px4 = dialect("ardupilot"), dialect("px4")
    assert ardupilot.auto_mode.params == (1, 10, 0) and ardupilot.auto_mode.custom_mode == 10
    assert px4.auto_mode.params == (1, 4, 4) and px4.auto_mode.custom_mode == (4 << 16) | (4 << 24)
    assert ardupilot.rtl_mode.custom_mode == 11 and mode_name("px4", px4.rtl_mode.custom_mode) == "AUTO.RTL"
    with pytest.raises(ValueError):
        dialect("other")


def _txn(**kw):
    return CommandTransaction(MavCmd.DO_SET_MODE, (1, 10), target_system=1, target_component=1,
                              timeouts=CommandTimeouts(ack_s=1.0, retries=2, confirm_s=2.0), **kw)


def test_command_resends_with_rising_confirmation_then_fails():
    txn = _txn()
    sent = txn.start(0.0)
    t = 0.0
    while not txn.done:
        t += 0.1
        sent += txn.tick(t)
    assert [m["confirmation"] for m in sent] == [0, 1, 2]
    assert txn.error.stage == "ack" and "no COMMAND_ACK" in txn.error.reason


def test_command_refused_carries_result():
    txn = _txn()
    txn.start(0.0)
    txn.handle(_m("COMMAND_ACK", command=int(MavCmd.DO_SET_MODE), result=int(MavResult.DENIED)), 0.1)
    assert txn.done and txn.error.result == "MAV_RESULT_DENIED"


def test_confirmation_after_ack_and_confirm_timeout():
    def in_auto(m):
        return m.name == "HEARTBEAT" and m["custom_mode"] == 10

    txn = _txn(confirm=in_auto, require_ack=True)
    txn.start(0.0)
    txn.handle(_m("HEARTBEAT", custom_mode=10), 0.05)  # before the ACK: not enough when required
    assert not txn.done
    txn.handle(_m("COMMAND_ACK", command=int(MavCmd.DO_SET_MODE), result=0), 0.1)
    assert not txn.done
    txn.handle(_m("HEARTBEAT", custom_mode=10), 0.5)
    assert txn.succeeded
    late = _txn(confirm=in_auto)
    late.start(0.0)
    late.handle(_m("COMMAND_ACK", command=int(MavCmd.DO_SET_MODE), result=0), 0.1)
    late.tick(2.2)
    assert late.error.stage == "confirm"
    lost_ack = _txn(confirm=in_auto)
    lost_ack.start(0.0)
    lost_ack.handle(_m("HEARTBEAT", custom_mode=10), 0.3)  # the ACK was lost, the mode is proof
    assert lost_ack.succeeded


def test_terrain_data_counts_only_when_reported_here_with_none_pending():
    """TERRAIN_REPORT (AP_Terrain::send_terrain_report): spacing 0 means no data at the aircraft; pending
    blocks mean ArduPilot still waits for some; an old report does not count."""
    from tigris_companion.autopilot.messages import Message
    from tigris_companion.autopilot.vehicle_state import VehicleState

    st = VehicleState()
    assert not st.has_terrain_data(0.0, 10.0)
    report = {"lat": 0, "lon": 0, "terrain_height": 0.0, "current_height": 0.0, "loaded": 64}
    st.update(Message("TERRAIN_REPORT", {**report, "spacing": 100, "pending": 0}), 1.0)
    assert st.has_terrain_data(5.0, 10.0) and not st.has_terrain_data(12.0, 10.0)
    st.update(Message("TERRAIN_REPORT", {**report, "spacing": 100, "pending": 3}), 2.0)
    assert not st.has_terrain_data(2.0, 10.0)
    st.update(Message("TERRAIN_REPORT", {**report, "spacing": 0, "pending": 0}), 3.0)
    assert not st.has_terrain_data(3.0, 10.0)
