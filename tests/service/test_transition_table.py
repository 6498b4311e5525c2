"""The state table (service/transitions.py) against the supervisor's code: a walk of every branch.

The supervisor's loop pass (`Supervisor.step`), `run()`'s start and `finish()` are run from
every state with its parts replaced by stubs whose every answer is a choice point; a
depth-first walk takes each combination of answers once. Every (state, event) pair the code
reaches must be handled by the table, and every pair the table handles must be reached: the
table holds no row the code cannot use, and the code no transition the table refuses.
"""

from __future__ import annotations

import ast
import inspect
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tigris_companion.autopilot.wind import Wind
from tigris_companion.service import mission_keeper, replanner
from tigris_companion.service.look_again import Sighting
from tigris_companion.service.mission_keeper import UPLOAD_EVENTS, MissionKeeper
from tigris_companion.service.replanner import POLL_EVENTS, START_EVENTS, ReadyPlan, Replanner
from tigris_companion.service.states import Counters, State
from tigris_companion.service.supervisor import Supervisor
from tigris_companion.service.transitions import (TRANSITIONS, Event, Outcome, TransitionRefused, markdown_table,
                                                  next_state)
DOCS = Path(__file__).resolve().parents[2] / "docs"


class Walk:
    """Depth-first over choice points: `choose(options)` answers the next untried combination."""

    def __init__(self):
        self.trail: list[list[int]] = []  # per choice point of the current run: [index taken, options]
        self.depth = 0

    def choose(self, options):
        options = list(options)
        if self.depth == len(self.trail):
            self.trail.append([0, len(options)])
        taken = self.trail[self.depth][0]
        self.depth += 1
        return options[taken]

    def next_run(self) -> bool:
        """Move to the next combination; False when every one was taken."""
        del self.trail[self.depth:]
        while self.trail and self.trail[-1][0] + 1 == self.trail[-1][1]:
            self.trail.pop()
        self.depth = 0
        if not self.trail:
            return False
        self.trail[-1][0] += 1
        return True


def _outcomes(events) -> list[Outcome]:
    return [Outcome(e, e.value) for e in events]


class _Anything:
    """Every attribute is another _Anything, and calling one returns one (the parts the walk does not steer)."""

    def __getattr__(self, name):
        return _Anything()

    def __call__(self, *args, **kwargs):
        return _Anything()


def _without(keeper) -> Event:
    """The start event that cannot come with the keeper's mission (or lack of one)."""
    return Event.FINAL_LEG if keeper.active is None else Event.NO_BUDGET


def _failed(keeper) -> Event:
    """The failed-plan event that cannot come with the keeper's mission (or lack of one)."""
    return Event.PLAN_FAILED_KEPT if keeper.active is None else Event.PLAN_FAILED_RETRY


def _stub_supervisor(walk: Walk, state: State, reached: set, refused: set) -> Supervisor:
    """A Supervisor whose parts answer from the walk (the real loop, transition and table)."""
    pick = walk.choose
    both = (True, False)

    class Active:
        progress = SimpleNamespace(length_m=1000.0, index=0)
        poses_enu = np.column_stack([np.arange(0.0, 1000.0, 10.0), np.zeros((100, 2)), np.zeros(100)])
        plan = "the active plan"
        flown = property(lambda self: pick(both))

        def track(self, *args):
            return 0

    class Control:
        end_action = "loiter"
        may_retake_control = property(lambda self: pick(both))

    class Notifier(_Anything):
        is_ready = property(lambda self: pick(both))

    class Watch:
        limits = SimpleNamespace(allows=lambda *a: pick(both))
        dialect = SimpleNamespace(name="ArduPilot")
        streams_how = "SET_MESSAGE_INTERVAL"
        operator_has_control = property(lambda self: pick(both))

        def known(self, *args):
            return pick(both)

        def link_back(self, *args):
            return pick(both)

        def wind(self, *args):  # the rule's choice; no choice of the walk
            return Wind(0.0, 0.0, "calm")

        def operator_released(self, *args, **kwargs):
            return pick(both)

    class Keeper:
        """Holds a verified mission or not, for the whole pass (the stubs below answer as the parts do with it)."""

        @property
        def active(self):
            if not hasattr(self, "_active"):
                self._active = pick((None, Active()))
            return self._active

        def _upload(self):  # an upload that fails over an unknown mission leaves none
            verified = self.active is not None
            return pick(_outcomes(e for e in UPLOAD_EVENTS if verified or e is not Event.UPLOAD_FAILED_KEPT))

        def begin_upload(self, *args):  # refused by the safety checks at once, or under way
            return pick((None, self._upload()))

        begin_path = begin_upload
        busy = property(lambda self: pick(both))

        def upload_outcome(self):  # done, or still under way
            return pick((None, self._upload()))

        def step(self, *args):
            return None

        def reverify_result(self):  # (True is no transition, as None)
            return pick((None, False))

        def begin_reverify(self, *args):
            return None

        def reverify_due(self, *args):  # (either way no transition: constant, to keep the walk short)
            return False

        def extension_due(self, *args):
            return False

        def begin_extension(self, *args):
            return None

        def end_action(self, *args):
            return pick(both)

    class Planner:
        remaining_budget_m = property(lambda self: pick((100.0, 0.0)))
        final_leg = property(lambda self: pick(both))
        replanning = property(lambda self: pick(both))

        def warm(self):
            return pick(both)

        def start(self, why):  # NO_BUDGET without a verified mission, FINAL_LEG with one
            return pick([None, *_outcomes(e for e in START_EVENTS if e is not _without(keeper))])

        def poll(self):  # a failed plan: PLAN_FAILED_RETRY without a verified mission, PLAN_FAILED_KEPT with one
            events = [e for e in POLL_EVENTS if e not in (_without(keeper), _failed(keeper))]
            return pick([None, ReadyPlan({}, np.zeros((2, 4))), *_outcomes(events)])

        def due(self):
            return pick((None, "period"))

        def retry_later(self):
            return None

    class Look:
        def due(self, *args):  # a possible sighting waiting for a second look, or none
            return pick((None, Sighting(900.0, 300.0, 3, 0.0)))

        def mark(self, sighting):
            return None

        def flying(self, path, rejoin_index):
            return None

        def in_pass(self, active):  # the aircraft on a confirming pass, not yet back on the plan, or not
            return pick(both)

    sup = Supervisor.__new__(Supervisor)
    sup.settings = SimpleNamespace(control=Control(), link=SimpleNamespace(url="udp:x"),
                                   replanning=SimpleNamespace(upload_time_s=2.0))
    sup.mission = SimpleNamespace(vehicle=SimpleNamespace(airspeed_m_s=20.0, min_turn_radius_m=100.0),
                                  planner=SimpleNamespace(sample_spacing_m=10.0))
    sup.look = Look()
    sup.state, sup.counters, sup.clock = state, Counters(), lambda: 0.0
    sup.stop_requested = lambda: True
    sup.journal, sup.notifier = _Anything(), Notifier()
    sup.beliefs = SimpleNamespace(confirmed={}, detections_t_en_m=[], fold=lambda *a: None, snapshot=lambda *a: None)
    sup.telemetry = SimpleNamespace(odometer=SimpleNamespace(flown_m=500.0), history=SimpleNamespace(
        latest=lambda: None, newest_unix_s=100.0, set_home_alt_amsl_m=lambda *a: None), rate=SimpleNamespace(rate=1.0))
    sup.ports = SimpleNamespace(session=_Anything(), feed=_Anything(), team=None)  # alone: no team link
    keeper = Keeper()
    sup.watch, sup.keeper, sup.planner, sup.jobs = Watch(), keeper, Planner(), _Anything()

    real_apply = Supervisor._apply

    def apply(outcome: Outcome) -> None:
        try:
            next_state(sup.state, outcome.event)
        except TransitionRefused:
            refused.add((sup.state, outcome.event))
            raise
        reached.add((sup.state, outcome.event))
        real_apply(sup, outcome)

    sup._apply = apply
    return sup


def _walk_everything() -> tuple[set, set, int]:
    reached: set = set()
    refused: set = set()
    runs = 0
    entries = [(State.CONNECTING, Supervisor.run)]
    entries += [(s, Supervisor.step) for s in State if s not in (State.CONNECTING, State.DONE)]
    entries += [(s, lambda sup: Supervisor.finish(sup, "asked")) for s in State if s is not State.DONE]
    for state, entry in entries:
        walk = Walk()
        while True:
            sup = _stub_supervisor(walk, state, reached, refused)
            try:
                entry(sup)
            except TransitionRefused:
                pass
            runs += 1
            if not walk.next_run():
                break
    return reached, refused, runs


def test_every_reachable_pair_is_handled_and_every_handled_pair_is_reachable():
    reached, refused, runs = _walk_everything()
    handled = {(state, event) for state, row in TRANSITIONS.items() for event in row}
    assert runs > 100  # the walk branches (a stub that stopped choosing would make this vacuous)
    assert not refused, f"the code reaches pairs the table refuses: {sorted(refused)}"
    assert reached == handled, f"rows never reached: {sorted(handled - reached)}"


def test_a_refused_pair_raises():
    with pytest.raises(TransitionRefused, match="UPLOAD_VERIFIED is not handled in SEARCHING"):
        next_state(State.SEARCHING, Event.UPLOAD_VERIFIED)
    assert TRANSITIONS[State.DONE] == {}


def _events_in(node: ast.AST) -> set[Event]:
    return {Event[n.attr] for n in ast.walk(node)
            if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == "Event"}


def _class_node(module, cls) -> ast.ClassDef:
    tree = ast.parse(inspect.getsource(module))
    return next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls.__name__)


def test_the_parts_report_only_the_events_the_walk_offers():
    """The stubs above answer with START_EVENTS, POLL_EVENTS and UPLOAD_EVENTS: the parts' code holds no other."""
    planner = _class_node(replanner, Replanner)
    start = next(n for n in planner.body if isinstance(n, ast.FunctionDef) and n.name == "start")
    assert _events_in(start) == set(START_EVENTS)
    assert _events_in(planner) == set(POLL_EVENTS)
    assert _events_in(_class_node(mission_keeper, MissionKeeper)) == set(UPLOAD_EVENTS)


def test_the_parts_cannot_change_the_state():
    """No part holds a state-change callback or assigns a state: only the supervisor's `_apply` does."""
    for module in (replanner, mission_keeper):
        source = inspect.getsource(module)
        assert "State." not in source and ".state =" not in source and "self.to(" not in source


def test_docs_show_the_table():
    text = (DOCS / "service.md").read_text()
    assert markdown_table() in text, "regenerate: python -m tigris_companion.service.transitions"
