"""Who holds the vehicle: the supervisor's mode rule, step by step on its own clock.

The race it guards: the service sets AUTO as an upload ends, and the operator switches to LOITER
before the first AUTO heartbeat arrives. That switch must count, once the grace for the
service's own switch has passed.
"""

from __future__ import annotations

from types import SimpleNamespace

from tigris_companion.service.supervisor import MODE_SWITCH_GRACE_S, State, Supervisor

AUTO, LOITER, RTL = 10, 12, 11  # ArduPlane custom modes


class _Sup(SimpleNamespace):
    """Just the state `_watch_mode` reads and writes, with the real methods bound to it."""

    _watch_mode = Supervisor._watch_mode
    _mode_switch_pending = Supervisor._mode_switch_pending
    _in_search = Supervisor._in_search
    _auto_custom_mode = Supervisor._auto_custom_mode


def _supervisor(now):
    events = []
    sup = _Sup(session=SimpleNamespace(state=SimpleNamespace(custom_mode=LOITER, mode="LOITER")), kind="ardupilot",
               active=object(), operator_has_control=False, _commanded_mode=None, _commanded_until_s=0.0,
               clock=lambda: now["t"], state=State.SEARCHING, counters=SimpleNamespace(operator_takeovers=0),
               announcer=SimpleNamespace(say=lambda *a: None), _start_plan=lambda *a: events.append("replan"))
    sup._event = lambda kind, **kw: events.append(kind)
    return sup, events


def _beat(sup, mode):
    sup.session.state.custom_mode = mode
    sup._watch_mode()


def test_a_switch_before_the_first_auto_heartbeat_is_the_operators():
    now = {"t": 100.0}
    sup, events = _supervisor(now)
    sup._commanded_mode, sup._commanded_until_s = AUTO, now["t"] + MODE_SWITCH_GRACE_S  # AUTO set as the upload ended
    _beat(sup, LOITER)  # the old mode, or already the operator's: within the grace it is not taken
    assert not sup.operator_has_control
    now["t"] += MODE_SWITCH_GRACE_S + 0.1
    _beat(sup, LOITER)  # AUTO never came: the operator has the vehicle
    assert sup.operator_has_control and events == ["operator_took_control"]
    _beat(sup, AUTO)
    assert not sup.operator_has_control and events == ["operator_took_control", "operator_released", "replan"]


def test_the_services_own_rtl_is_not_a_takeover():
    now = {"t": 0.0}
    sup, events = _supervisor(now)
    sup._commanded_mode, sup._commanded_until_s = RTL, MODE_SWITCH_GRACE_S
    now["t"] = 60.0
    _beat(sup, RTL)
    assert not sup.operator_has_control and events == []
    _beat(sup, LOITER)  # then the operator takes it
    assert sup.operator_has_control
