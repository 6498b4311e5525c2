"""One dialect object per autopilot firmware: everything that differs between them, in one place (pure).

Callers never compare autopilot names; they ask the dialect::

    d = dialect("ardupilot")          # or dialect_for_heartbeat(autopilot_id); DialectError if unknown
    d.home_at_seq0, d.first_new_item, d.flown(items), d.auto_mode, d.rtl_mode, d.loiter_mode,
    d.end_action_mode("rtl"), d.mode_names(custom_mode)
    d.read_back(item)                 # the item as this autopilot stores it and sends it back
    d.rerequest_s, d.unsolicited_resends   # the vehicle's upload cadence, as the uploader must expect it

``ARDUPILOT`` and ``PX4`` are the companion-side dialects (chosen from HEARTBEAT.autopilot or
forced). ``MAVSDK`` is a vehicle-side flavour only: a vehicle built on MAVSDK's
``MissionRawServer`` appends every MISSION_ITEM_INT it receives without checking its seq
(``mavlink_mission_transfer_server.cpp``, ``ReceiveIncomingMission::process_mission_item_int``).
It reports itself as a PX4 vehicle here, so the companion talks to it with the PX4 dialect.

The storage table (``read_back``) follows the autopilots' own conversion functions, field by
field; docs/mavlink.md shows it with the sources. A command outside the table is refused by the
model (``ItemRefused``, MAV_MISSION_UNSUPPORTED): the project emits none.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np

from tigris_companion.angles import wrap_2pi
from tigris_companion.autopilot.mavlink_ids import (
    ARDUPLANE_MODE_AUTO,
    ARDUPLANE_MODE_GUIDED,
    ARDUPLANE_MODE_LOITER,
    ARDUPLANE_MODE_RTL,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    PX4_MAIN_MODE_AUTO,
    PX4_SUB_MODE_AUTO_LOITER,
    PX4_SUB_MODE_AUTO_MISSION,
    PX4_SUB_MODE_AUTO_RTL,
    MavAutopilot,
    MavCmd,
    MavFrame,
    MavMissionResult,
)
from tigris_companion.autopilot.messages import MissionItem


class DialectError(ValueError):
    """An autopilot name or HEARTBEAT.autopilot id no dialect knows."""


class ItemRefused(Exception):
    """The autopilot refuses to store an item; ``result`` is the MAV_MISSION_RESULT it answers."""

    def __init__(self, result: MavMissionResult, reason: str):
        super().__init__(f"{result.name}: {reason}")
        self.result = result


class WrongSeq(Enum):
    """What a vehicle does with a MISSION_ITEM(_INT) whose seq is not the one it asked for."""

    ACK_INVALID_SEQUENCE = "ack"  # ArduPilot: MISSION_ACK INVALID_SEQUENCE, transfer stays open
    IGNORE = "ignore"  # PX4: dropped silently, its re-request timer asks again
    APPEND = "append"  # MAVSDK MissionRawServer: appended anyway, next request is seq + 1


@dataclass(frozen=True)
class ModeRequest:
    name: str
    params: tuple[float, float, float]  # DO_SET_MODE param1..3
    custom_mode: int  # HEARTBEAT.custom_mode once the vehicle is in the mode


def px4_custom_mode(main: int, sub: int) -> int:
    """PX4 packs main mode in bits 16-23 and sub mode in bits 24-31 of custom_mode."""
    return (main << 16) | (sub << 24)


# --- the storage table ---------------------------------------------------------------------

def f32(value: float) -> float:
    """``value`` as the float32 a MAVLink param/z field carries."""
    return float(np.float32(value))


def _uint(value: float, limit: int) -> int:
    """A float stored in an unsigned integer field (truncated; negative -> 0, capped at ``limit``)."""
    return min(limit, max(0, math.trunc(value))) if math.isfinite(value) else 0


def _on_the_wire(item: MissionItem) -> MissionItem:
    """What the vehicle decodes: params and z are float32 in MISSION_ITEM_INT."""
    return replace(item, param1=f32(item.param1), param2=f32(item.param2), param3=f32(item.param3),
                   param4=f32(item.param4), z=f32(item.z), current=0)


def _refuse_command(name: str, item: MissionItem) -> ItemRefused:
    return ItemRefused(MavMissionResult.UNSUPPORTED, f"{name} storage model has no command {item.command}")


# ArduPlane, libraries/AP_Mission/AP_Mission.cpp: mavlink_int_to_mission_cmd (upload) and
# mission_cmd_to_mavlink_int (download, into a zeroed packet from MissionItemProtocol.cpp
# handle_mission_request_int); stored_in_location() says which commands keep a location.
_AP_LOCATION_COMMANDS = frozenset({MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_UNLIM, MavCmd.NAV_LOITER_TURNS,
                                   MavCmd.NAV_LOITER_TIME})
_AP_FRAME_BACK = {  # upload frame -> frame of the downloaded item (relative_alt / terrain_alt flags)
    MavFrame.MISSION: MavFrame.GLOBAL, MavFrame.GLOBAL: MavFrame.GLOBAL, MavFrame.GLOBAL_INT: MavFrame.GLOBAL,
    MavFrame.GLOBAL_RELATIVE_ALT: MavFrame.GLOBAL_RELATIVE_ALT,
    MavFrame.GLOBAL_RELATIVE_ALT_INT: MavFrame.GLOBAL_RELATIVE_ALT,
    MavFrame.GLOBAL_TERRAIN_ALT: MavFrame.GLOBAL_TERRAIN_ALT,
    MavFrame.GLOBAL_TERRAIN_ALT_INT: MavFrame.GLOBAL_TERRAIN_ALT,
}


def _ccw(value: float) -> float:
    return -1.0 if value < 0 else 1.0


def _ap_loiter_turns_radius(p3: float) -> float:
    """Radii up to 255 m in a byte; above, radius/10 (capped at 255) and a flag that multiplies by 10."""
    r = abs(p3)
    return float(_uint(r, 255)) if r <= 255 else 10.0 * _uint(r * 0.1, 255)


_AP_PARAMS: dict[int, Callable[[MissionItem], tuple[float, float, float, float]]] = {
    # Plane: p1 = acceptance radius (low byte) | pass-by distance (high byte), each MIN(0xFF, uint16)
    MavCmd.NAV_WAYPOINT: lambda i: (0.0, float(_uint(i.param2, 255)), float(_uint(i.param3, 255)), 0.0),
    # p1 = |radius| as uint16, loiter_ccw = radius < 0
    MavCmd.NAV_LOITER_UNLIM: lambda i: (0.0, 0.0, _ccw(i.param3) * _uint(abs(i.param3), 0xFFFF), 0.0),
    # p1 = MIN(255, turns) | radius byte << 8; loiter_xtrack = param4 > 0
    MavCmd.NAV_LOITER_TURNS: lambda i: (float(_uint(i.param1, 255)), 0.0,
                                        _ccw(i.param3) * _ap_loiter_turns_radius(i.param3), float(i.param4 > 0)),
    # p1 = time [s] as uint16; no room for a radius: param3 comes back as the direction, +-1
    MavCmd.NAV_LOITER_TIME: lambda i: (float(_uint(i.param1, 0xFFFF)), 0.0, _ccw(i.param3), float(i.param4 > 0)),
    MavCmd.NAV_RETURN_TO_LAUNCH: lambda i: (0.0, 0.0, 0.0, 0.0),
    # content.speed: speed_type uint8, target_ms float, throttle_pct float
    MavCmd.DO_CHANGE_SPEED: lambda i: (float(_uint(i.param1, 255)), i.param2, i.param3, 0.0),
}


def ardupilot_read_back(item: MissionItem) -> MissionItem:
    """ArduPlane's stored item as its download returns it (see the table in docs/mavlink.md)."""
    w = _on_the_wire(item)
    params = _AP_PARAMS.get(w.command)
    if params is None:
        raise _refuse_command("ArduPilot", w)
    frame, x, y, z = int(MavFrame.GLOBAL), 0, 0, 0.0  # the zeroed packet
    if w.command in _AP_LOCATION_COMMANDS:
        if w.frame not in _AP_FRAME_BACK:
            raise ItemRefused(MavMissionResult.UNSUPPORTED_FRAME, f"frame {w.frame}")
        if abs(w.x) > 90 * 10**7:
            raise ItemRefused(MavMissionResult.INVALID_PARAM5_X, f"latitude {w.x}")
        if abs(w.y) > 180 * 10**7:
            raise ItemRefused(MavMissionResult.INVALID_PARAM6_Y, f"longitude {w.y}")
        frame, x, y = int(_AP_FRAME_BACK[MavFrame(w.frame)]), w.x, w.y
        altitude_cm = math.trunc(float(np.float32(w.z) * np.float32(100.0)))  # int32 cm
        z = float(np.float32(altitude_cm) / np.float32(100.0))
    p1, p2, p3, p4 = params(w)
    return replace(w, frame=frame, param1=p1, param2=p2, param3=p3, param4=p4, x=x, y=y, z=z, autocontinue=1)


# PX4, src/modules/mavlink/mavlink_mission.cpp: parse_mavlink_mission_item (upload) and
# format_mavlink_mission_item (download in int mode, the mode MISSION_REQUEST_INT selects).
_PX4_GLOBAL_FRAMES = {MavFrame.GLOBAL: MavFrame.GLOBAL_INT, MavFrame.GLOBAL_INT: MavFrame.GLOBAL_INT,
                      MavFrame.GLOBAL_RELATIVE_ALT: MavFrame.GLOBAL_RELATIVE_ALT_INT,
                      MavFrame.GLOBAL_RELATIVE_ALT_INT: MavFrame.GLOBAL_RELATIVE_ALT_INT}


def _px4_yaw_deg(p4: float) -> float:
    """yaw = wrap_2pi(radians(param4)), sent back as degrees(yaw): [0, 360)."""
    return f32(math.degrees(wrap_2pi(math.radians(p4)))) if math.isfinite(p4) else p4


_PX4_GLOBAL_PARAMS: dict[int, Callable[[MissionItem], tuple[float, float, float, float]]] = {
    # time_inside, acceptance_radius, (pass radius not stored), yaw
    MavCmd.NAV_WAYPOINT: lambda i: (i.param1, i.param2, 0.0, _px4_yaw_deg(i.param4)),
    # loiter_radius (signed), yaw
    MavCmd.NAV_LOITER_UNLIM: lambda i: (0.0, 0.0, i.param3, _px4_yaw_deg(i.param4)),
    # time_inside, force_heading (bool), loiter_radius, loiter_exit_xtrack (bool)
    MavCmd.NAV_LOITER_TIME: lambda i: (i.param1, float(i.param2 > 0), i.param3, float(i.param4 > 0)),
}
_PX4_MISSION_FRAME_COMMANDS = frozenset({MavCmd.DO_CHANGE_SPEED, MavCmd.NAV_RETURN_TO_LAUNCH})


def px4_read_back(item: MissionItem) -> MissionItem:
    """PX4's stored item as its MISSION_REQUEST_INT download returns it (docs/mavlink.md)."""
    w = _on_the_wire(item)
    if w.frame in _PX4_GLOBAL_FRAMES:
        params = _PX4_GLOBAL_PARAMS.get(w.command)
        if params is None:
            raise _refuse_command("PX4 (global frame)", w)
        p1, p2, p3, p4 = params(w)
        return replace(w, frame=int(_PX4_GLOBAL_FRAMES[MavFrame(w.frame)]), param1=p1, param2=p2, param3=p3,
                       param4=p4)
    if w.frame == MavFrame.MISSION:
        if w.command not in _PX4_MISSION_FRAME_COMMANDS:
            raise _refuse_command("PX4 (MAV_FRAME_MISSION)", w)
        return w  # params[0..6] kept as sent (x, y as doubles, rounded back)
    raise ItemRefused(MavMissionResult.UNSUPPORTED_FRAME, f"frame {w.frame}")


def mavsdk_read_back(item: MissionItem) -> MissionItem:
    """MAVSDK's MissionRawServer hands every field through as received (``ItemInt`` copy)."""
    return _on_the_wire(item)


# --- the dialects --------------------------------------------------------------------------

@dataclass(frozen=True)
class Dialect:
    """One autopilot firmware as the companion and the test vehicles see it."""

    name: str
    autopilot: int  # HEARTBEAT.autopilot (MAV_AUTOPILOT)
    home_at_seq0: bool  # seq 0 is home (a download returns the current home there)
    read_back: Callable[[MissionItem], MissionItem]  # the storage table
    z_resolution_m: float  # stored altitude resolution (truncation step) [m]
    request_int: bool  # the vehicle asks for items with MISSION_REQUEST_INT (else MISSION_REQUEST)
    rerequest_s: float  # the vehicle re-requests an item after this silence [s]
    upload_timeout_s: float | None  # the vehicle abandons an upload after this silence [s]
    requests_per_item: int | None  # ... or after this many requests for one item
    cancel_ack: bool  # it says so with MISSION_ACK OPERATION_CANCELLED
    wrong_seq: WrongSeq
    store_incrementally: bool  # items overwrite the old mission as they arrive (a failed upload leaves a mix)
    clear_all_type_all_unsupported: bool  # MISSION_CLEAR_ALL with mission_type 255 answered UNSUPPORTED
    auto_mode: ModeRequest
    rtl_mode: ModeRequest
    loiter_mode: ModeRequest  # circle where the aircraft is (the service's safe mode)
    mode_names: Callable[[int], str]
    qgc_firmware: int  # QGC .plan firmwareType (MAV_AUTOPILOT)
    waypoint_acceptance_m: float  # NAV_WAYPOINT param2 the companion sends [m]; 0: the autopilot's own rule
    unsolicited_resends: bool = False  # the uploader must resend an item nobody asked for (no known firmware)
    partial_write: bool = False  # MISSION_WRITE_PARTIAL_LIST overwrites items start..end in place, nothing else
    reads_any_item: bool = False  # answers MISSION_REQUEST(_INT) for any seq outside a download transfer
    takes_next_unasked: bool = False  # stores an unrequested item whose seq is the one it waits for
    current_from_upload: bool = False  # an uploaded item with current=1 becomes current as the mission switches
    keeps_partial_upload: bool = False  # a failed upload leaves the items received so far as the mission

    @property
    def first_new_item(self) -> int:
        """Index to make current after an upload: the first item after home."""
        return 1 if self.home_at_seq0 else 0

    def flown(self, items: Sequence[MissionItem]) -> list[MissionItem]:
        """The items without the home placeholder."""
        return list(items[1:]) if self.home_at_seq0 else list(items)

    def end_action_mode(self, end_action: str) -> ModeRequest:
        """The mode of the service's ``control.end_action`` (``loiter`` or ``rtl``)."""
        return self.rtl_mode if end_action == "rtl" else self.loiter_mode


ARDUPLANE_MODE_NAMES = {
    0: "MANUAL", 1: "CIRCLE", 2: "STABILIZE", 3: "TRAINING", 4: "ACRO", 5: "FBWA", 6: "FBWB",
    7: "CRUISE", 8: "AUTOTUNE", ARDUPLANE_MODE_AUTO: "AUTO", ARDUPLANE_MODE_RTL: "RTL",
    ARDUPLANE_MODE_LOITER: "LOITER", 13: "TAKEOFF", 14: "AVOID_ADSB", ARDUPLANE_MODE_GUIDED: "GUIDED",
}
PX4_MAIN_MODE_NAMES = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED"}
PX4_AUTO_SUB_MODE_NAMES = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND"}


def _arduplane_mode_name(custom_mode: int) -> str:
    return ARDUPLANE_MODE_NAMES.get(custom_mode, f"MODE({custom_mode})")


def _px4_mode_name(custom_mode: int) -> str:
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    name = PX4_MAIN_MODE_NAMES.get(main, f"MAIN({main})")
    return f"{name}.{PX4_AUTO_SUB_MODE_NAMES.get(sub, sub)}" if main == PX4_MAIN_MODE_AUTO else name


def _arduplane_mode(name: str, number: int) -> ModeRequest:
    return ModeRequest(name, (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number, 0), number)


def _px4_auto_mode(name: str, sub: int) -> ModeRequest:
    return ModeRequest(name, (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_MODE_AUTO, sub),
                       px4_custom_mode(PX4_MAIN_MODE_AUTO, sub))


ARDUPILOT = Dialect(
    name="ardupilot", autopilot=int(MavAutopilot.ARDUPILOTMEGA), home_at_seq0=True,
    read_back=ardupilot_read_back, z_resolution_m=0.01,
    # GCS_MAVLink/MissionItemProtocol.cpp update(): re-request after 1000 ms + stream slowdown,
    # cancel (ACK OPERATION_CANCELLED) after upload_timeout_ms of silence; handle_mission_item:
    # wrong seq -> ACK INVALID_SEQUENCE and return (the transfer stays open).
    request_int=False, rerequest_s=1.0, upload_timeout_s=8.0, requests_per_item=None, cancel_ack=True,
    wrong_seq=WrongSeq.ACK_INVALID_SEQUENCE, store_incrementally=True, clear_all_type_all_unsupported=True,
    auto_mode=_arduplane_mode("AUTO", ARDUPLANE_MODE_AUTO), rtl_mode=_arduplane_mode("RTL", ARDUPLANE_MODE_RTL),
    loiter_mode=_arduplane_mode("LOITER", ARDUPLANE_MODE_LOITER),
    mode_names=_arduplane_mode_name, qgc_firmware=int(MavAutopilot.ARDUPILOTMEGA),
    # ArduPlane/commands_logic.cpp Plane::verify_nav_wp: param2 > 0 is the acceptance distance as
    # given (no turn anticipation: L1 then runs outside every arc); 0 is
    # turn_distance(WP_RADIUS, next_turn_angle), which starts each chord of an arc in time.
    waypoint_acceptance_m=0.0,
    # MissionItemProtocol.cpp handle_mission_write_partial_list: start and end within the stored
    # count, items requested from start to end and written in place (replace_item), no truncate;
    # handle_mission_request_int answers any seq while no upload is being received;
    # handle_mission_item stores any item whose seq is request_i, asked for or not.
    partial_write=True, reads_any_item=True, takes_next_unasked=True,
)
PX4 = Dialect(
    name="px4", autopilot=int(MavAutopilot.PX4), home_at_seq0=False,
    read_back=px4_read_back, z_resolution_m=0.0,
    # mavlink_mission.h: MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT 250 ms, _PROTOCOL_TIMEOUT_DEFAULT 5 s
    # (gives up silently); handle_mission_item_both: wrong seq -> ignored; new mission in the
    # inactive dataman slot, switched to only when complete.
    request_int=True, rerequest_s=0.25, upload_timeout_s=5.0, requests_per_item=None, cancel_ack=False,
    wrong_seq=WrongSeq.IGNORE, store_incrementally=False, clear_all_type_all_unsupported=False,
    auto_mode=_px4_auto_mode("AUTO.MISSION", PX4_SUB_MODE_AUTO_MISSION),
    rtl_mode=_px4_auto_mode("AUTO.RTL", PX4_SUB_MODE_AUTO_RTL),
    loiter_mode=_px4_auto_mode("AUTO.LOITER", PX4_SUB_MODE_AUTO_LOITER),
    mode_names=_px4_mode_name, qgc_firmware=int(MavAutopilot.PX4),
    waypoint_acceptance_m=10.0,  # param2 0 would mean NAV_ACC_RAD; say it explicitly
    # mavlink_mission.cpp handle_mission_item_both: an item with current=1 sets _transfer_current_seq,
    # handed to update_active_mission with the completed mission (navigator/mission_base.cpp
    # updateMavlinkMission keeps the old index, constrained to the new count, when none is marked).
    # MavlinkMissionManager::handle_message has no case for MISSION_WRITE_PARTIAL_LIST: ignored.
    current_from_upload=True,
)
MAVSDK = replace(
    PX4, name="mavsdk", read_back=mavsdk_read_back,
    # mavlink_mission_transfer_server.cpp: request_item() sends MISSION_REQUEST_INT; process_timeout
    # re-requests after timeout_s (MAVSDK's default 0.5 s) and gives up (no ACK) after `retries` (5)
    # requests for one item; process_mission_item_int appends every item, next seq = seq + 1.
    rerequest_s=0.5, upload_timeout_s=None, requests_per_item=5, wrong_seq=WrongSeq.APPEND,
    # mission_raw_server_impl.cpp: the transfer's result callback sets _current_mission = items,
    # whatever the result (a timed-out transfer leaves what arrived); current items are not read.
    current_from_upload=False, keeps_partial_upload=True,
)

DIALECTS: dict[str, Dialect] = {d.name: d for d in (ARDUPILOT, PX4)}  # the companion-side dialects
VEHICLE_FLAVOURS: dict[str, Dialect] = {d.name: d for d in (ARDUPILOT, PX4, MAVSDK)}  # vehicle-side models


def dialect(name: str | Dialect) -> Dialect:
    """The companion-side dialect called ``name`` (a Dialect passes through)."""
    if isinstance(name, Dialect):
        return name
    try:
        return DIALECTS[name]
    except KeyError:
        raise DialectError(f"no autopilot dialect {name!r}; known: {', '.join(DIALECTS)}") from None


def dialect_for_heartbeat(autopilot: int) -> Dialect | None:
    """The dialect of a HEARTBEAT.autopilot id, or None for any other autopilot."""
    return next((d for d in DIALECTS.values() if d.autopilot == autopilot), None)
