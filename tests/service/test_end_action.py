"""The mode the service switches to at the end, and over a mission it no longer knows."""

from __future__ import annotations

from tigris_companion.autopilot.modes import end_action_mode, loiter_mode, rtl_mode


def test_loiter_is_arduplane_12_and_px4_auto_loiter():
    """ArduPlane Mode::Number::LOITER = 12 (ArduPlane/mode.h); PX4 main mode AUTO (4) with
    PX4_CUSTOM_SUB_MODE_AUTO_LOITER = 3 (src/modules/commander/px4_custom_mode.h: READY 1,
    TAKEOFF 2, LOITER 3, MISSION 4, RTL 5), packed as main << 16 | sub << 24."""
    assert loiter_mode("ardupilot").custom_mode == 12 and loiter_mode("ardupilot").params == (1, 12, 0)
    assert loiter_mode("px4").custom_mode == (4 << 16) | (3 << 24) and loiter_mode("px4").params == (1, 4, 3)


def test_end_action_picks_the_mode():
    for kind in ("ardupilot", "px4"):
        assert end_action_mode(kind, "loiter") == loiter_mode(kind)
        assert end_action_mode(kind, "rtl") == rtl_mode(kind)
