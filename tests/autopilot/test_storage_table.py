"""The storage table of docs/mavlink.md, row by row, against the one shared storage model.

Each row uploads one item and states what the autopilot stores and sends back in a
MISSION_ITEM_INT download (or which MAV_MISSION_RESULT it refuses the item with). The model is
``Dialect.read_back``; the test vehicle (fake_vehicle.py), the in-process ``MissionReceiver``
and the SITL's vehicle side all store through it, and the compare predicts with it.
"""

from __future__ import annotations

import inspect
from dataclasses import replace

import pytest

from tigris_companion.autopilot.dialect import ARDUPILOT, MAVSDK, PX4, ItemRefused, f32
from tigris_companion.autopilot.mavlink_ids import MavCmd, MavFrame, MavMissionResult
from tigris_companion.autopilot.messages import Message, MissionItem
from tigris_companion.autopilot.mission_compare import differences
from tigris_companion.autopilot.mission_protocol import MissionReceiver, ReceiverOptions

LAT, LON = 473977420, 85455940
F = MavFrame
C = MavCmd


def _item(command, frame, p=(0.0, 0.0, 0.0, 0.0), x=LAT, y=LON, z=120.0, autocontinue=1, seq=1) -> MissionItem:
    return MissionItem(seq=seq, command=int(command), frame=int(frame), param1=p[0], param2=p[1], param3=p[2],
                       param4=p[3], x=x, y=y, z=z, autocontinue=autocontinue)


def _f32s(p):
    return tuple(f32(v) for v in p)


def _row_id(row) -> str:
    return f"{C(row[0].command).name}-frame{row[0].frame}"


# (sent, expected read-back or MavMissionResult refusal)
ARDUPILOT_ROWS = [
    # Plane: param2 acceptance / param3 pass-by radius as MIN(255, uint16) bytes of p1; no delay, no yaw;
    # altitude as int32 cm (truncated); frame from relative_alt: 6 -> 3; autocontinue always 1
    (_item(C.NAV_WAYPOINT, F.GLOBAL_RELATIVE_ALT_INT, (5.0, 10.7, 300.0, 45.0), z=120.456, autocontinue=0),
     _item(C.NAV_WAYPOINT, F.GLOBAL_RELATIVE_ALT, (0.0, 10.0, 255.0, 0.0), z=f32(120.45))),
    # terrain frames 10/11 stored with relative_alt and terrain_alt (built with AP_TERRAIN_AVAILABLE; no check
    # that the autopilot has terrain data there) and returned as frame 10 (docs/terrain.md)
    (_item(C.NAV_WAYPOINT, F.GLOBAL_TERRAIN_ALT_INT, (0.0, 8.0, 0.0, 0.0), z=80.0),
     _item(C.NAV_WAYPOINT, F.GLOBAL_TERRAIN_ALT, (0.0, 8.0, 0.0, 0.0), z=80.0)),
    # AMSL over a DEM (--frame amsl): frame 5 -> 0, the altitude in whole cm
    (_item(C.NAV_WAYPOINT, F.GLOBAL_INT, (0.0, 10.0, 0.0, 0.0), z=1412.37),
     _item(C.NAV_WAYPOINT, F.GLOBAL, (0.0, 10.0, 0.0, 0.0), z=f32(1412.37))),
    (_item(C.NAV_WAYPOINT, 1, (0.0, 8.0, 0.0, 0.0)), MavMissionResult.UNSUPPORTED_FRAME),  # MAV_FRAME_LOCAL_NED
    # content.speed {speed_type uint8, target_ms float, throttle_pct float}; not stored_in_location:
    # the zeroed packet keeps frame 0 and x = y = z = 0 (the ArduPlane 4.7 "seq 1: frame 2 != 0")
    (_item(C.DO_CHANGE_SPEED, F.MISSION, (0.0, 22.5, -1.0, 7.0), z=50.0),
     _item(C.DO_CHANGE_SPEED, F.GLOBAL, (0.0, 22.5, -1.0, 0.0), x=0, y=0, z=0.0)),
    # p1 = |radius| as uint16, loiter_ccw from the sign; amsl frame 5 -> 0
    (_item(C.NAV_LOITER_UNLIM, F.GLOBAL_INT, (3.0, 4.0, -96.7, 30.0), z=600.0),
     _item(C.NAV_LOITER_UNLIM, F.GLOBAL, (0.0, 0.0, -96.0, 0.0), z=600.0)),
    # turns MIN(255) in the low byte, radius > 255 m stored /10 with a flag (x10 on the way back)
    (_item(C.NAV_LOITER_TURNS, F.GLOBAL_RELATIVE_ALT_INT, (2.9, 0.0, -312.0, 1.0)),
     _item(C.NAV_LOITER_TURNS, F.GLOBAL_RELATIVE_ALT, (2.0, 0.0, -310.0, 1.0))),
    # p1 = seconds as uint16; no room for a radius: param3 comes back as the direction only
    (_item(C.NAV_LOITER_TIME, F.GLOBAL_RELATIVE_ALT_INT, (45.9, 1.0, 130.0, 0.0)),
     _item(C.NAV_LOITER_TIME, F.GLOBAL_RELATIVE_ALT, (45.0, 0.0, 1.0, 0.0))),
    # not stored_in_location: frame 0, x = y = z = 0
    (_item(C.NAV_RETURN_TO_LAUNCH, F.GLOBAL_RELATIVE_ALT_INT, (1.0, 2.0, 3.0, 4.0)),
     _item(C.NAV_RETURN_TO_LAUNCH, F.GLOBAL, x=0, y=0, z=0.0)),
    (_item(C.DO_SET_MODE, F.MISSION), MavMissionResult.UNSUPPORTED),  # outside the table: the model refuses
]

PX4_ROWS = [
    # time_inside, acceptance_radius, (no pass radius), yaw = wrap_2pi(radians(param4)) back in degrees;
    # download in int mode: frame 3 -> 6; autocontinue as sent
    (_item(C.NAV_WAYPOINT, F.GLOBAL_RELATIVE_ALT, (5.0, 10.7, 300.0, -90.0), z=120.456, autocontinue=0),
     _item(C.NAV_WAYPOINT, F.GLOBAL_RELATIVE_ALT_INT, _f32s((5.0, 10.7, 0.0, 270.0)), z=f32(120.456),
           autocontinue=0)),
    # mavlink_mission.cpp parse_mavlink_mission_item: only GLOBAL(_INT), GLOBAL_RELATIVE_ALT(_INT) and MISSION;
    # any other frame (the terrain frames 10, 11) is MAV_MISSION_UNSUPPORTED_FRAME (docs/terrain.md)
    (_item(C.NAV_WAYPOINT, F.GLOBAL_TERRAIN_ALT_INT, (0.0, 8.0, 0.0, 0.0)), MavMissionResult.UNSUPPORTED_FRAME),
    # AMSL (frame 5) stays frame 5, the altitude as sent (what items over a DEM use with --frame amsl)
    (_item(C.NAV_WAYPOINT, F.GLOBAL_INT, (0.0, 10.0, 0.0, 0.0), z=1412.37),
     _item(C.NAV_WAYPOINT, F.GLOBAL_INT, (0.0, 10.0, 0.0, 0.0), z=f32(1412.37))),
    # MAV_FRAME_MISSION items keep params[0..6] as sent
    (_item(C.DO_CHANGE_SPEED, F.MISSION, (0.0, 22.5, -1.0, 7.0), x=1, y=2, z=3.0),
     _item(C.DO_CHANGE_SPEED, F.MISSION, (0.0, 22.5, -1.0, 7.0), x=1, y=2, z=3.0)),
    (_item(C.DO_CHANGE_SPEED, F.GLOBAL_RELATIVE_ALT_INT, (0.0, 22.5, -1.0, 0.0)), MavMissionResult.UNSUPPORTED),
    # loiter_radius (signed) and yaw; param1/param2 not stored
    (_item(C.NAV_LOITER_UNLIM, F.GLOBAL_RELATIVE_ALT_INT, (3.0, 4.0, -96.7, 30.0)),
     _item(C.NAV_LOITER_UNLIM, F.GLOBAL_RELATIVE_ALT_INT, _f32s((0.0, 0.0, -96.7, 30.0)))),
    # no NAV_LOITER_TURNS among the global-frame commands
    (_item(C.NAV_LOITER_TURNS, F.GLOBAL_RELATIVE_ALT_INT, (2.0, 0.0, 120.0, 0.0)), MavMissionResult.UNSUPPORTED),
    # time_inside, force_heading (bool), loiter_radius, loiter_exit_xtrack (bool); amsl frame 0 -> 5
    (_item(C.NAV_LOITER_TIME, F.GLOBAL, (45.9, 0.3, 130.0, -2.0), z=600.0),
     _item(C.NAV_LOITER_TIME, F.GLOBAL_INT, _f32s((45.9, 1.0, 130.0, 0.0)), z=600.0)),
    (_item(C.NAV_RETURN_TO_LAUNCH, F.MISSION, x=0, y=0, z=0.0), _item(C.NAV_RETURN_TO_LAUNCH, F.MISSION, x=0, y=0, z=0.0)),
    (_item(C.NAV_RETURN_TO_LAUNCH, F.GLOBAL_RELATIVE_ALT_INT), MavMissionResult.UNSUPPORTED),
]


def _check(model, sent, expected):
    if isinstance(expected, MavMissionResult):
        with pytest.raises(ItemRefused) as info:
            model.read_back(sent)
        assert info.value.result is expected
        return
    got = model.read_back(sent)
    assert replace(got, param1=0, param2=0, param3=0, param4=0, z=0) == replace(
        expected, param1=0, param2=0, param3=0, param4=0, z=0)
    assert (got.param1, got.param2, got.param3, got.param4, got.z) == pytest.approx(
        (expected.param1, expected.param2, expected.param3, expected.param4, expected.z), rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("sent,expected", ARDUPILOT_ROWS, ids=[_row_id(r) for r in ARDUPILOT_ROWS])
def test_ardupilot_row(sent, expected):
    """ArduPilot/ardupilot libraries/AP_Mission/AP_Mission.cpp: mavlink_int_to_mission_cmd (upload,
    Plane build), mission_cmd_to_mavlink_int (download) into the zeroed packet of
    libraries/GCS_MAVLink/MissionItemProtocol.cpp handle_mission_request_int, stored_in_location;
    MissionItemProtocol_Waypoints.cpp get_item sets autocontinue = 1."""
    _check(ARDUPILOT, sent, expected)


@pytest.mark.parametrize("sent,expected", PX4_ROWS, ids=[_row_id(r) for r in PX4_ROWS])
def test_px4_row(sent, expected):
    """PX4/PX4-Autopilot src/modules/mavlink/mavlink_mission.cpp: parse_mavlink_mission_item (the
    global-frame and MAV_FRAME_MISSION branches) and format_mavlink_mission_item in int mode (the
    mode a MISSION_REQUEST_INT selects, handle_mission_request_int)."""
    _check(PX4, sent, expected)


@pytest.mark.parametrize("command,frame", [(C.NAV_WAYPOINT, F.GLOBAL_RELATIVE_ALT_INT), (C.DO_CHANGE_SPEED, F.MISSION),
                                           (C.NAV_LOITER_UNLIM, F.GLOBAL_INT), (C.NAV_LOITER_TURNS, F.GLOBAL_RELATIVE_ALT),
                                           (C.NAV_LOITER_TIME, F.GLOBAL_TERRAIN_ALT_INT),
                                           (C.NAV_RETURN_TO_LAUNCH, F.MISSION)])
def test_mavsdk_row(command, frame):
    """mavlink/MAVSDK src/mavsdk/core/mavlink_mission_transfer_server.cpp,
    ReceiveIncomingMission::process_mission_item_int: every field copied into ItemInt as received."""
    sent = _item(command, frame, (1.5, 2.25, -3.0, 4.0), z=120.456, autocontinue=0)
    _check(MAVSDK, sent, replace(sent, z=f32(120.456)))


def test_the_ardupilot_47_change_speed_is_no_difference_but_a_moved_waypoint_is():
    """The real ArduPlane 4.7 case: DO_CHANGE_SPEED comes back with frame 0 and x = y = z = 0
    (AP_Mission.cpp mission_cmd_to_mavlink_int sets a frame only when stored_in_location)."""
    home = _item(C.NAV_WAYPOINT, F.GLOBAL, z=488.0, seq=0)
    speed = _item(C.DO_CHANGE_SPEED, F.MISSION, (0.0, 22.0, -1.0, 0.0), x=0, y=0, z=0.0)
    wp = _item(C.NAV_WAYPOINT, F.GLOBAL_RELATIVE_ALT_INT, (0.0, 10.0, 0.0, 0.0), seq=2)
    sent = [home, speed, wp]
    back = [replace(home, z=500.0), replace(speed, frame=0), replace(wp, frame=3)]
    assert differences(sent, back, kind="ardupilot") == []
    # the project's old model of ArduPilot (frame 2 and the location kept) is now a difference
    old = [home, replace(speed, x=LAT, y=LON, z=50.0), replace(wp, frame=3, param2=12.0, x=LAT + 50, autocontinue=0)]
    diffs = differences(sent, old, kind="ardupilot")
    assert diffs == [
        "seq 1: frame is 2, expected 0 (sent 2)",
        f"seq 1: x is {LAT}, expected 0 (sent 0)",
        f"seq 1: y is {LON}, expected 0 (sent 0)",
        "seq 1: z is 50, expected 0 (sent 0)",
        f"seq 2: x is {LAT + 50}, expected {LAT} (sent {LAT})",
        "seq 2: autocontinue is 0, expected 1 (sent 1)",
        "seq 2: param2 is 12, expected 10 (sent 10)",
    ]


def test_compare_allows_the_centimetre_the_table_predicts_and_no_more():
    """ArduPilot stores the altitude as int32 cm (AP_Mission.cpp mavlink_int_to_mission_cmd):
    up to 1 cm is the predicted truncation, 3 cm is a difference; PX4 stores the float."""
    wp = _item(C.NAV_WAYPOINT, F.GLOBAL_RELATIVE_ALT_INT, (0.0, 10.0, 0.0, 0.0), z=120.456)
    stored = ARDUPILOT.read_back(wp)
    assert differences([wp], [replace(stored, z=120.46)], kind="ardupilot") == []
    assert differences([wp], [replace(stored, z=120.48)], kind="ardupilot") == [
        "seq 1: z is 120.48, expected 120.45 (sent 120.456)"]
    assert differences([wp], [PX4.read_back(wp)], kind="px4") == []
    assert len(differences([wp], [replace(PX4.read_back(wp), z=120.46)], kind="px4")) == 1
    assert differences([wp], [], kind="px4") == ["count: uploaded 1 items, vehicle holds 0"]


@pytest.mark.parametrize("options", [ReceiverOptions.ardupilot(), ReceiverOptions.px4(), ReceiverOptions.mavsdk()],
                         ids=["ardupilot", "px4", "mavsdk"])
def test_the_receiver_stores_through_the_model(options):
    """The vehicle side used by the SITL and the loopback endpoint stores read_back(item), and
    refuses what the model refuses with its MAV_MISSION_RESULT (ArduPilot handle_mission_item:
    error ACK ends the upload; PX4 handle_mission_item_both: ACK ret, idle)."""
    vehicle = MissionReceiver(options)
    gcs = (1, 191)
    vehicle.handle(Message("MISSION_COUNT", {"count": 2}, *gcs), 0.0)
    speed = _item(C.DO_CHANGE_SPEED, F.MISSION, (0.0, 22.0, -1.0, 0.0), seq=0)
    vehicle.handle(Message("MISSION_ITEM_INT", speed.to_int_fields(1, 1), *gcs), 0.1)
    turns = _item(C.NAV_LOITER_TURNS, F.GLOBAL_RELATIVE_ALT_INT, (2.0, 0.0, 120.0, 0.0), seq=1)
    out = vehicle.handle(Message("MISSION_ITEM_INT", turns.to_int_fields(1, 1), *gcs), 0.2)
    if options.flavour is PX4:
        assert out[0]["type"] == MavMissionResult.UNSUPPORTED and not vehicle.receiving and vehicle.mission == []
        return
    assert out[0]["type"] == MavMissionResult.ACCEPTED
    assert vehicle.mission == [options.flavour.read_back(speed), options.flavour.read_back(turns)]
    if options.flavour is ARDUPILOT:
        assert (vehicle.mission[0].frame, vehicle.mission[0].x, vehicle.mission[0].z) == (0, 0, 0.0)


def test_the_sitl_vehicle_side_defaults_to_the_ardupilot_model():
    """The SITL's VehicleEndpoint takes its storage rule from ReceiverOptions.ardupilot()."""
    from tigris_companion.sitl.vehicle import VehicleEndpoint

    default = inspect.signature(VehicleEndpoint).parameters["options"].default
    assert default.flavour is ARDUPILOT
