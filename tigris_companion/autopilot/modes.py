"""Flight modes per autopilot: the MAV_CMD_DO_SET_MODE params and the HEARTBEAT that confirms them."""

from __future__ import annotations

from dataclasses import dataclass

from tigris_companion.autopilot.mavlink_ids import (
    ARDUPLANE_MODE_AUTO,
    ARDUPLANE_MODE_LOITER,
    ARDUPLANE_MODE_RTL,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    PX4_MAIN_MODE_AUTO,
    PX4_SUB_MODE_AUTO_LOITER,
    PX4_SUB_MODE_AUTO_MISSION,
    PX4_SUB_MODE_AUTO_RTL,
)


@dataclass(frozen=True)
class ModeRequest:
    name: str
    params: tuple[float, float, float]  # DO_SET_MODE param1..3
    custom_mode: int  # HEARTBEAT.custom_mode once the vehicle is in the mode


def px4_custom_mode(main: int, sub: int) -> int:
    """PX4 packs main mode in bits 16-23 and sub mode in bits 24-31 of custom_mode."""
    return (main << 16) | (sub << 24)


def auto_mode(kind: str) -> ModeRequest:
    """AUTO (ArduPlane custom mode 10) or PX4 AUTO.MISSION (main 4, sub 4)."""
    if kind == "ardupilot":
        return ModeRequest("AUTO", (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ARDUPLANE_MODE_AUTO, 0), ARDUPLANE_MODE_AUTO)
    if kind == "px4":
        return ModeRequest(
            "AUTO.MISSION",
            (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_MODE_AUTO, PX4_SUB_MODE_AUTO_MISSION),
            px4_custom_mode(PX4_MAIN_MODE_AUTO, PX4_SUB_MODE_AUTO_MISSION),
        )
    raise ValueError(f"no AUTO mode known for autopilot kind {kind!r}")


def rtl_mode(kind: str) -> ModeRequest:
    """RTL (ArduPlane custom mode 11) or PX4 AUTO.RTL (main 4, sub 5)."""
    if kind == "ardupilot":
        return ModeRequest("RTL", (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ARDUPLANE_MODE_RTL, 0), ARDUPLANE_MODE_RTL)
    if kind == "px4":
        return ModeRequest(
            "AUTO.RTL",
            (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_MODE_AUTO, PX4_SUB_MODE_AUTO_RTL),
            px4_custom_mode(PX4_MAIN_MODE_AUTO, PX4_SUB_MODE_AUTO_RTL),
        )
    raise ValueError(f"no RTL mode known for autopilot kind {kind!r}")


def loiter_mode(kind: str) -> ModeRequest:
    """LOITER (ArduPlane custom mode 12) or PX4 AUTO.LOITER (main 4, sub 3): circle where the aircraft is."""
    if kind == "ardupilot":
        return ModeRequest("LOITER", (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ARDUPLANE_MODE_LOITER, 0), ARDUPLANE_MODE_LOITER)
    if kind == "px4":
        return ModeRequest(
            "AUTO.LOITER",
            (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_MODE_AUTO, PX4_SUB_MODE_AUTO_LOITER),
            px4_custom_mode(PX4_MAIN_MODE_AUTO, PX4_SUB_MODE_AUTO_LOITER),
        )
    raise ValueError(f"no LOITER mode known for autopilot kind {kind!r}")


def end_action_mode(kind: str, end_action: str) -> ModeRequest:
    """The mode of the service's `control.end_action` (`loiter` or `rtl`)."""
    return rtl_mode(kind) if end_action == "rtl" else loiter_mode(kind)
