"""Flight modes per autopilot, by name (kept for callers that pass the autopilot as a string).

The modes themselves live in the ``Dialect`` objects (``dialect.py``): ``auto_mode`` and
``rtl_mode`` are each a ``ModeRequest`` (MAV_CMD_DO_SET_MODE params and the HEARTBEAT
custom_mode that confirms them).
"""

from __future__ import annotations

from tigris_companion.autopilot.dialect import ModeRequest, dialect, px4_custom_mode

__all__ = ["ModeRequest", "auto_mode", "px4_custom_mode", "rtl_mode"]


def auto_mode(kind: str) -> ModeRequest:
    """AUTO (ArduPlane custom mode 10) or PX4 AUTO.MISSION (main 4, sub 4). DialectError if unknown."""
    return dialect(kind).auto_mode


def rtl_mode(kind: str) -> ModeRequest:
    """RTL (ArduPlane custom mode 11) or PX4 AUTO.RTL (main 4, sub 5). DialectError if unknown."""
    return dialect(kind).rtl_mode
