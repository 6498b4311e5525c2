"""The service's state machine in one table: (state, event) -> next state.

The supervisor's parts (`Replanner`, `MissionKeeper`) and its own checks report what happened
as an `Outcome` (an `Event` and the reason to announce); they never change the state. The
supervisor alone looks the pair up here (`next_state`) and makes the transition. A pair the
table does not hold is refused (`TransitionRefused`): a bug, since the tests walk every pair
the code can reach (tests/service/test_transition_table.py). docs/service.md's table of
transitions is generated from `TRANSITIONS` (`python -m tigris_companion.service.transitions`)
and a test keeps the two equal.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from tigris_companion.service.states import State


class Event(str, Enum):
    LINK_OPENED = "link opened"  # the sockets are open
    MISSION_RESTORED = "mission restored"  # an interrupted run's verified mission, the vehicle known again
    PLAN_SUBMITTED = "plan submitted"  # a plan is being made (the why: its trigger)
    NO_BUDGET = "no budget"  # too little budget left for one edge, and no verified mission to fly
    FINAL_LEG = "final leg"  # too little budget after the committed path: the verified mission is flown out
    PLAN_READY = "plan ready"  # a plan came back from the worker, to be uploaded
    PASS_READY = "pass ready"  # a confirming pass over a possible sighting, to be uploaded (service/look_again.py)
    PLAN_KEPT = "plan kept"  # a plan came back while the operator holds the vehicle: not uploaded
    PLAN_FAILED_RETRY = "plan failed, retry"  # a plan failed (or had no edge) and no mission is verified
    PLAN_FAILED_KEPT = "plan failed, mission kept"  # a plan failed; the verified mission is flown on
    BUDGET_SPENT = "budget spent"  # the distance flown reached the budget
    MISSION_FLOWN = "mission flown"  # the verified mission's path is flown to its end
    UPLOAD_VERIFIED = "upload verified"  # the new mission is on the vehicle, verified, and active
    UPLOAD_FAILED_RETRY = "upload failed, retry"  # an upload failed and no mission is verified
    UPLOAD_FAILED_KEPT = "upload failed, mission kept"  # an upload failed; the vehicle holds the verified one
    FINISH_REQUESTED = "finish requested"  # `Supervisor.finish()` (a simulated time limit, a caller's stop)
    END_ACTION_DONE = "end action done"  # the end action (LOITER or RTL) was commanded


@dataclass(frozen=True)
class Outcome:
    """What a part or a check reports: the event, and why (announced with the transition; '' is silent)."""

    event: Event
    why: str = ""


S, E = State, Event
_PLANNING_OUTCOMES = {  # what comes of a plan in PLANNING and REPLANNING alike
    E.PLAN_READY: S.UPLOADING, E.PLAN_KEPT: S.SEARCHING, E.PLAN_FAILED_KEPT: S.SEARCHING,
    E.BUDGET_SPENT: S.FINISHING, E.NO_BUDGET: S.FINISHING, E.FINAL_LEG: S.SEARCHING,
    E.FINISH_REQUESTED: S.FINISHING,
}
TRANSITIONS: dict[State, dict[Event, State]] = {
    S.CONNECTING: {E.LINK_OPENED: S.WAITING_FOR_VEHICLE, E.FINISH_REQUESTED: S.FINISHING},
    S.WAITING_FOR_VEHICLE: {E.MISSION_RESTORED: S.SEARCHING, E.PLAN_SUBMITTED: S.PLANNING,
                            E.NO_BUDGET: S.FINISHING, E.FINISH_REQUESTED: S.FINISHING},
    S.PLANNING: {E.PLAN_SUBMITTED: S.PLANNING, E.PLAN_FAILED_RETRY: S.PLANNING, **_PLANNING_OUTCOMES},
    S.REPLANNING: {E.PLAN_SUBMITTED: S.REPLANNING, E.PLAN_FAILED_RETRY: S.REPLANNING, **_PLANNING_OUTCOMES},
    S.UPLOADING: {E.UPLOAD_VERIFIED: S.SEARCHING, E.UPLOAD_FAILED_RETRY: S.PLANNING,
                  E.UPLOAD_FAILED_KEPT: S.SEARCHING, E.FINISH_REQUESTED: S.FINISHING},
    S.SEARCHING: {E.PLAN_SUBMITTED: S.REPLANNING, E.PASS_READY: S.UPLOADING, E.NO_BUDGET: S.FINISHING,
                  E.FINAL_LEG: S.SEARCHING,
                  E.BUDGET_SPENT: S.FINISHING, E.MISSION_FLOWN: S.FINISHING, E.FINISH_REQUESTED: S.FINISHING},
    S.FINISHING: {E.END_ACTION_DONE: S.DONE, E.FINISH_REQUESTED: S.FINISHING},
    S.DONE: {},
}


class TransitionRefused(RuntimeError):
    """An event the table does not handle in this state: a bug in the service, not in its inputs."""

    def __init__(self, state: State, event: Event):
        super().__init__(f"{event.name} is not handled in {state.value}")
        self.state, self.event = state, event


def next_state(state: State, event: Event) -> State:
    """The state after `event` in `state`; TransitionRefused if the table does not hold the pair."""
    try:
        return TRANSITIONS[state][event]
    except KeyError:
        raise TransitionRefused(state, event) from None


def markdown_table() -> str:
    """The table as docs/service.md shows it: one row per handled pair, in the order of the states."""
    rows = ["| state | event | next state |", "|---|---|---|"]
    for state, row in TRANSITIONS.items():
        rows += [f"| {state.value} | {event.value} | {target.value} |" for event, target in row.items()]
    return "\n".join(rows)


if __name__ == "__main__":
    print(markdown_table())
