"""Who holds the vehicle: `VehicleWatch`'s mode rule, heartbeat by heartbeat.

The race it guards: the service sets AUTO as an upload ends, and the operator switches to LOITER
at once, perhaps before the service's loop has looked at a heartbeat showing AUTO. That switch
must count at the first heartbeat that shows it, so that no replan can upload and set AUTO over it.
"""

from __future__ import annotations

from types import SimpleNamespace

from tigris_companion.service.settings import parse_settings
from tigris_companion.service.states import Counters
from tigris_companion.service.vehicle_jobs import VehicleJobs
from tigris_companion.service.vehicle_watch import VehicleWatch

AUTO, LOITER, RTL = 10, 12, 11  # ArduPlane custom modes
SETTINGS = "link: {url: 'udpout:127.0.0.1:9', autopilot: ardupilot}\nmission_file: m.yaml\ndata_dir: runs\n"


def _watch(default_mission, mode=AUTO):
    """The real VehicleWatch; the session is just the HEARTBEAT state it reads, the journal a recorder."""
    events = []
    journal = SimpleNamespace(event=lambda name, **kw: events.append(name), say=lambda *a: None)
    watch = VehicleWatch(parse_settings(SETTINGS).link, default_mission, journal, Counters(), lambda: 0.0,
                         VehicleJobs(60.0))
    session = SimpleNamespace(state=SimpleNamespace(custom_mode=mode, mode=str(mode)), commanded_custom_mode=AUTO)
    return watch, session, events


def _beat(watch, session, mode, in_search=True, verified=True):
    session.state.custom_mode = mode
    return watch.operator_released(session, in_search=in_search, verified=verified)


def test_a_switch_right_after_the_upload_set_auto_is_the_operators(default_mission):
    watch, session, events = _watch(default_mission, mode=LOITER)  # the upload confirmed AUTO; the first look shows LOITER
    assert not watch.operator_released(session, in_search=True, verified=True)
    assert watch.operator_has_control and watch.counters.operator_takeovers == 1 and events == ["operator_took_control"]
    assert not _beat(watch, session, LOITER)  # the same switch is counted once
    assert watch.counters.operator_takeovers == 1
    assert _beat(watch, session, AUTO)  # released: the supervisor replans
    assert not watch.operator_has_control and events == ["operator_took_control", "operator_released"]


def test_a_switch_while_replanning_counts_too(default_mission):
    watch, session, events = _watch(default_mission)  # REPLANNING is in the search, as SEARCHING is
    assert not _beat(watch, session, AUTO)
    assert events == []
    _beat(watch, session, LOITER)
    assert watch.operator_has_control


def test_modes_outside_the_search_are_not_a_takeover(default_mission):
    watch, session, events = _watch(default_mission)  # after the service's own RTL: DONE is not in the search
    assert not _beat(watch, session, RTL, in_search=False)
    assert not watch.operator_has_control and events == []
    watch, session, events = _watch(default_mission, mode=LOITER)
    assert not _beat(watch, session, LOITER, verified=False)  # nothing uploaded yet: the vehicle's mode is not ours to read
    assert not watch.operator_has_control and events == []


def test_the_loiter_the_service_held_for_a_failed_transfer_is_its_own(default_mission):
    # (seen in CI: MAVSDK's loiter for the transfer, the transfer cut, and the service stood by as if the
    # operator had switched; the next verified upload sets AUTO again)
    watch, session, events = _watch(default_mission)
    session.commanded_custom_mode = LOITER  # stretch_upload's hold, sent by set_mode
    assert not _beat(watch, session, LOITER)
    assert not watch.operator_has_control and events == []
    assert not _beat(watch, session, RTL)  # but another mode over it is the operator's
    assert watch.operator_has_control and events == ["operator_took_control"]
