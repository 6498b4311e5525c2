"""MAVLink numbers used by the companion and the vehicle endpoint (values from common.xml).

Kept here, not taken from pymavlink, so pure modules (protocol state machines, plan -> items)
never import pymavlink. Only the numbers this project uses are listed.
"""

from __future__ import annotations

from enum import IntEnum

COMP_ID_AUTOPILOT1 = 1
COMP_ID_ONBOARD_COMPUTER = 191  # MAV_COMP_ID_ONBOARD_COMPUTER: the companion's own component
INT_DEG_SCALE = 1e7  # MISSION_ITEM_INT / GLOBAL_POSITION_INT lat/lon are degrees * 1e7


class MavMissionResult(IntEnum):
    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15


class MavMissionType(IntEnum):
    MISSION = 0
    FENCE = 1
    RALLY = 2
    ALL = 255


class MavFrame(IntEnum):
    GLOBAL = 0
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    GLOBAL_TERRAIN_ALT = 10
    GLOBAL_TERRAIN_ALT_INT = 11


# Frames that mean the same thing; ArduPlane returns the non-INT number on download.
FRAME_MEANING = {
    MavFrame.GLOBAL: "amsl",
    MavFrame.GLOBAL_INT: "amsl",
    MavFrame.GLOBAL_RELATIVE_ALT: "relative",
    MavFrame.GLOBAL_RELATIVE_ALT_INT: "relative",
    MavFrame.GLOBAL_TERRAIN_ALT: "terrain",
    MavFrame.GLOBAL_TERRAIN_ALT_INT: "terrain",
    MavFrame.MISSION: "mission",
}
GLOBAL_FRAMES = frozenset(f for f, m in FRAME_MEANING.items() if m != "mission")
FRAME_TO_NON_INT = {
    MavFrame.GLOBAL_INT: MavFrame.GLOBAL,
    MavFrame.GLOBAL_RELATIVE_ALT_INT: MavFrame.GLOBAL_RELATIVE_ALT,
    MavFrame.GLOBAL_TERRAIN_ALT_INT: MavFrame.GLOBAL_TERRAIN_ALT,
}


class MavCmd(IntEnum):
    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_LOITER_TURNS = 18
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    DO_SET_MODE = 176
    DO_CHANGE_SPEED = 178
    DO_SET_MISSION_CURRENT = 224
    SET_MESSAGE_INTERVAL = 511
    REQUEST_MESSAGE = 512


NAV_COMMANDS = frozenset({MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_UNLIM})


class MavResult(IntEnum):
    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5
    CANCELLED = 6


class MavAutopilot(IntEnum):
    GENERIC = 0
    ARDUPILOTMEGA = 3
    INVALID = 8
    PX4 = 12


class MavType(IntEnum):
    GENERIC = 0
    FIXED_WING = 1
    GCS = 6
    ONBOARD_CONTROLLER = 18


class MavState(IntEnum):
    UNINIT = 0
    BOOT = 1
    CALIBRATING = 2
    STANDBY = 3
    ACTIVE = 4


MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128


class MsgId(IntEnum):
    """Message ids used with MAV_CMD_SET_MESSAGE_INTERVAL."""

    HEARTBEAT = 0
    SYSTEM_TIME = 2
    ATTITUDE = 30
    GLOBAL_POSITION_INT = 33
    MISSION_CURRENT = 42
    VFR_HUD = 74
    TERRAIN_REPORT = 136
    WIND = 168  # ArduPilot
    WIND_COV = 231  # PX4
    HOME_POSITION = 242


class MavDataStream(IntEnum):
    """REQUEST_DATA_STREAM groups (the fallback for old ArduPilot)."""

    EXTENDED_STATUS = 2
    POSITION = 6
    EXTRA1 = 10
    EXTRA2 = 11


ARDUPLANE_MODE_AUTO = 10
ARDUPLANE_MODE_RTL = 11
ARDUPLANE_MODE_LOITER = 12
ARDUPLANE_MODE_GUIDED = 15
PX4_MAIN_MODE_AUTO = 4
PX4_SUB_MODE_AUTO_MISSION = 4
PX4_SUB_MODE_AUTO_RTL = 5
PX4_SUB_MODE_AUTO_LOITER = 3
