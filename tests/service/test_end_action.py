"""The mode the service switches to at the end, and over a mission it no longer knows."""

from __future__ import annotations

from tigris_companion.autopilot.dialect import DIALECTS, dialect


def test_loiter_is_arduplane_12_and_px4_auto_loiter():
    """ArduPlane Mode::Number::LOITER = 12 (ArduPlane/mode.h); PX4 main mode AUTO (4) with
    PX4_CUSTOM_SUB_MODE_AUTO_LOITER = 3 (src/modules/commander/px4_custom_mode.h: READY 1,
    TAKEOFF 2, LOITER 3, MISSION 4, RTL 5), packed as main << 16 | sub << 24."""
    ardupilot, px4 = dialect("ardupilot"), dialect("px4")
    assert ardupilot.loiter_mode.custom_mode == 12 and ardupilot.loiter_mode.params == (1, 12, 0)
    assert px4.loiter_mode.custom_mode == (4 << 16) | (3 << 24) and px4.loiter_mode.params == (1, 4, 3)


def test_end_action_picks_the_mode():
    for d in DIALECTS.values():
        assert d.end_action_mode("loiter") == d.loiter_mode
        assert d.end_action_mode("rtl") == d.rtl_mode
