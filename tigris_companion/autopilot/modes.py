"""Flight modes per autopilot, by name (kept for callers that pass the autopilot as a string).

The modes themselves live in the ``Dialect`` objects (``dialect.py``): ``auto_mode``,
``rtl_mode`` and ``loiter_mode`` are each a ``ModeRequest`` (MAV_CMD_DO_SET_MODE params and the HEARTBEAT
custom_mode that confirms them).
"""

from __future__ import annotations

from tigris_companion.autopilot.dialect import ModeRequest, dialect, px4_custom_mode

__all__ = ["ModeRequest", "auto_mode", "end_action_mode", "loiter_mode", "px4_custom_mode", "rtl_mode"]


def auto_mode(kind: str) -> ModeRequest:
    """AUTO (ArduPlane custom mode 10) or PX4 AUTO.MISSION (main 4, sub 4). DialectError if unknown."""
    return dialect(kind).auto_mode


def rtl_mode(kind: str) -> ModeRequest:
    """RTL (ArduPlane custom mode 11) or PX4 AUTO.RTL (main 4, sub 5). DialectError if unknown."""
    return dialect(kind).rtl_mode


def loiter_mode(kind: str) -> ModeRequest:
    """LOITER (ArduPlane custom mode 12) or PX4 AUTO.LOITER (main 4, sub 3): circle where the aircraft is."""
    return dialect(kind).loiter_mode


def end_action_mode(kind: str, end_action: str) -> ModeRequest:
    """The mode of the service's `control.end_action` (`loiter` or `rtl`)."""
    return rtl_mode(kind) if end_action == "rtl" else loiter_mode(kind)
