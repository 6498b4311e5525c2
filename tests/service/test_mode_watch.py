"""Who holds the vehicle: the supervisor's mode rule, heartbeat by heartbeat.

The race it guards: the service sets AUTO as an upload ends, and the operator switches to LOITER
at once, perhaps before the service's loop has looked at a heartbeat showing AUTO. That switch
must count at the first heartbeat that shows it, so that no replan can upload and set AUTO over it.
"""

from __future__ import annotations

from types import SimpleNamespace

from tigris_companion.service.supervisor import State, Supervisor

AUTO, LOITER, RTL = 10, 12, 11  # ArduPlane custom modes


class _Sup(SimpleNamespace):
    """Just the state `_watch_mode` reads and writes, with the real methods bound to it."""

    _watch_mode = Supervisor._watch_mode
    _in_search = Supervisor._in_search
    _auto_custom_mode = Supervisor._auto_custom_mode


def _supervisor(mode=AUTO, state=State.SEARCHING):
    events = []
    sup = _Sup(session=SimpleNamespace(state=SimpleNamespace(custom_mode=mode, mode=str(mode))), kind="ardupilot",
               active=object(), operator_has_control=False, state=state,
               counters=SimpleNamespace(operator_takeovers=0), announcer=SimpleNamespace(say=lambda *a: None),
               _start_plan=lambda *a: events.append("replan"))
    sup._event = lambda kind, **kw: events.append(kind)
    return sup, events


def _beat(sup, mode):
    sup.session.state.custom_mode = mode
    sup._watch_mode()


def test_a_switch_right_after_the_upload_set_auto_is_the_operators():
    sup, events = _supervisor(mode=LOITER)  # the upload confirmed AUTO; the loop's first look shows LOITER
    sup._watch_mode()
    assert sup.operator_has_control and sup.counters.operator_takeovers == 1 and events == ["operator_took_control"]
    _beat(sup, LOITER)  # the same switch is counted once
    assert sup.counters.operator_takeovers == 1
    _beat(sup, AUTO)
    assert not sup.operator_has_control and events == ["operator_took_control", "operator_released", "replan"]


def test_a_switch_while_replanning_counts_too():
    sup, events = _supervisor(state=State.REPLANNING)
    _beat(sup, AUTO)
    assert events == []
    _beat(sup, LOITER)
    assert sup.operator_has_control


def test_modes_outside_the_search_are_not_a_takeover():
    sup, events = _supervisor(state=State.DONE)  # after the service's own RTL
    _beat(sup, RTL)
    assert not sup.operator_has_control and events == []
    sup, events = _supervisor(mode=LOITER)
    sup.active = None  # nothing uploaded yet: the vehicle's mode is not ours to read
    sup._watch_mode()
    assert not sup.operator_has_control and events == []
