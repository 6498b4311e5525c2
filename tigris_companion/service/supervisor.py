"""The companion service's lifecycle: connect, plan, upload, search, replan, finish.

The normal flight: CONNECTING -> WAITING_FOR_VEHICLE -> PLANNING -> UPLOADING -> SEARCHING <->
REPLANNING -> FINISHING -> DONE. Every transition is one row of `transitions.TRANSITIONS`,
looked up here and nowhere else (`_apply`), then logged, written to the event log and
announced as STATUSTEXT.

`Supervisor` is the loop and the state; each job is a part with its own data (docs/service.md,
"Inside the service"): `VehicleWatch` (who the vehicle is, the link, operator control, the
autopilot's limits), `MissionKeeper` (upload, verify, re-verify, no AUTO over an unknown mission,
the end action), `BeliefKeeper` (frames into the belief, confirmed targets, snapshots) and
`Replanner` (triggers, the plan in its worker process, retries, the final leg). The parts report
outcomes and never change the state. The loop never
blocks on planning; nothing the vehicle or the planner does ends it; an unexpected error does,
as `ServiceFailure` (exit 1, restarted by systemd).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

from tigris_companion.config import Mission
from tigris_companion.service.belief_keeper import BeliefKeeper
from tigris_companion.service.journal import Journal
from tigris_companion.service.look_again import LookAgain, with_pass
from tigris_companion.service.mission_keeper import MissionKeeper
from tigris_companion.service.notify import Notifier
from tigris_companion.service.planner_worker import PlannerWorker
from tigris_companion.service.ports import Ports
from tigris_companion.service.pose_history import PoseHistory
from tigris_companion.service.replan import lookahead_m
from tigris_companion.service.replanner import ReadyPlan, Replanner
from tigris_companion.service.run_store import Restored, RunStore
from tigris_companion.service.settings import Settings
from tigris_companion.service.states import IN_SEARCH, Counters, ServiceFailure, State
from tigris_companion.service.telemetry import Odometer, Telemetry
from tigris_companion.service.transitions import Event, Outcome, next_state
from tigris_companion.service.vehicle_jobs import VehicleJobs
from tigris_companion.service.vehicle_watch import VehicleWatch

__all__ = ["LOOP_WAIT_S", "ServiceFailure", "State", "Supervisor"]

log = logging.getLogger("tigris_companion.service")

LOOP_WAIT_S = 0.02  # the loop waits at most this long for MAVLink traffic
RECORD_NOT_SAVED = "DONE; run record not on disk (see journal)"  # STATUSTEXT: finished.json not written


class Supervisor:
    """One flight of the service; `run()` returns when the search is DONE or a stop is asked."""

    def __init__(self, settings: Settings, mission: Mission, *, store: RunStore, restored: Restored | None = None,
                 notifier: Notifier | None = None, stop_requested: Callable[[], bool] = lambda: False,
                 clock: Callable[[], float] = time.monotonic, seed: int | None = None,
                 worker: PlannerWorker | None = None, team_transmit: Callable | None = None):
        self.settings = settings
        band = None if settings.team is None else settings.team.altitude_agl_m
        if band is not None:  # this aircraft's own altitude band in the team
            mission = mission.model_copy(update={"vehicle": mission.vehicle.model_copy(update={"altitude_agl_m": band})})
        self.mission = mission
        self._team_transmit = team_transmit
        self._plan_shared_s = -math.inf
        self.store = store
        self.notifier = notifier or Notifier()
        self.stop_requested = stop_requested
        self.clock = clock
        self.state = State.CONNECTING
        self.counters = Counters()
        history = PoseHistory(mission.origin.geo(), max_pose_gap_s=settings.observations.max_pose_gap_s,
                              ground=mission.ground)
        v = mission.vehicle
        odometer = Odometer(climbs=mission.ground is not None,
                            airspeed_m_s=v.airspeed_m_s if v.counts_flight_time else None)
        self.telemetry = Telemetry(history, odometer, clock)
        self.journal = Journal(store, history)
        self.ports: Ports | None = None  # `open()` opens them
        self.jobs = VehicleJobs(settings.link.upload_timeout_s)  # every exchange with the vehicle, one at a time
        self.watch = VehicleWatch(settings.link, mission, self.journal, self.counters, clock, self.jobs,
                                  terrain_reports=settings.uplink.altitude_frame == "terrain")
        self.beliefs = BeliefKeeper(mission, settings.observations, self.journal, self.counters)
        self.keeper = MissionKeeper(settings, mission, self.journal, self.counters, self.telemetry, self.watch,
                                    self.jobs)
        obs = settings.observations
        self.look = None if obs.look_again_detections is None else LookAgain(
            obs.look_again_detections, obs.look_again_after_s, obs.confirm_merge_m)
        worker = worker or PlannerWorker(mission, settings.replanning.planner)  # warms up before READY
        self.planner = Replanner(settings, mission, self.journal, self.counters, self.telemetry, self.beliefs,
                                 self.keeper, worker, mission.planner.seed if seed is None else seed, clock)
        if restored is not None:  # an interrupted run carries on (re-verified once the vehicle is known)
            self._restore(restored)

    # What other code reads, from the part that keeps it.
    history = property(lambda self: self.telemetry.history)
    odometer = property(lambda self: self.telemetry.odometer)
    belief = property(lambda self: self.beliefs.belief)
    prior_entropy_bits = property(lambda self: self.beliefs.prior_entropy_bits)
    detections_en_m = property(lambda self: self.beliefs.detections_en_m)
    entropy_track = property(lambda self: self.beliefs.entropy_track)
    confirmed = property(lambda self: self.beliefs.confirmed)
    plans = property(lambda self: self.planner.plans)
    last_mission_plan = property(lambda self: self.keeper.last_mission_plan)
    operator_has_control = property(lambda self: self.watch.operator_has_control)
    autopilot_limits = property(lambda self: self.watch.limits.limits)
    session = property(lambda self: self.ports.session)
    link = property(lambda self: None if self.ports is None else self.ports.link)
    feed = property(lambda self: None if self.ports is None else self.ports.feed)

    # --- lifecycle ------------------------------------------------------------------------

    def open(self) -> None:
        """Open the MAVLink link, the observation socket and the team link."""
        self.ports = Ports.open(self.settings, self.telemetry.on_message, self.clock, self._team_transmit)
        self.journal.connect(self.ports.link.send, self.clock)
        if self.ports.team is not None:
            self.beliefs.attach_team(self.ports.team)

    def close(self) -> None:
        """Stop the worker and the sockets, and save the belief (the graceful part of a shutdown).

        A plan still being made gets half of `shutdown.graceful_timeout_s`; the rest is for the disk.
        """
        self.keeper.cancel()  # a transfer cut here: the vehicle keeps its verified stretch, or (PX4) the stretch sent whole, on record
        self.planner.worker.close(timeout_s=self.settings.shutdown.graceful_timeout_s / 2)
        self.beliefs.snapshot(self.clock(), self.odometer.flown_m, force=True)
        if self.state is State.DONE:
            self.store.finish(self.summary())
            if not self.store.finished_on_disk and self.ports is not None:  # the store logs the summary
                self.journal.say(RECORD_NOT_SAVED, "error")
                self.journal.announcer.flush(force=True)  # the last word: the link closes next
        if self.ports is not None:
            self.ports.close()
        self.store.close()

    def run(self, on_step: Callable[["Supervisor"], None] | None = None) -> State:
        """The main loop; returns the final state (DONE, or where a stop request found it)."""
        self.begin()
        while self.state is not State.DONE and self.run_once(on_step):
            pass
        return self.state

    def begin(self) -> None:
        """Open the sockets (if not yet) and start the loop's state machine (`run`, or passes of `run_once`)."""
        if self.ports is None:
            self.open()
        self._apply(Outcome(Event.LINK_OPENED, f"link {self.settings.link.url}"))

    def run_once(self, on_step: Callable[["Supervisor"], None] | None = None) -> bool:
        """One pass of the loop after `begin`; False (nothing done) once a stop is requested."""
        if self.stop_requested():
            self.journal.event("stop", state=self.state.value)
            self.notifier.stopping(f"stopping in {self.state.value}")
            return False
        try:
            self.step()
        except Exception as err:  # a bug, not the vehicle or the planner: end so that systemd restarts us
            log.exception("unexpected error in the service loop in %s", self.state.value)
            self.journal.event("failed", state=self.state.value, error=repr(err))
            raise ServiceFailure(self.state.value, err) from err
        if on_step is not None:
            on_step(self)
        return True

    def finish(self, why: str) -> None:
        """End the search now with the configured end action."""
        self._apply(Outcome(Event.FINISH_REQUESTED, why))

    # --- one pass of the loop -----------------------------------------------------------------

    def step(self) -> None:
        session = self.session
        self.jobs.step(session, session.pump(LOOP_WAIT_S))
        self.keeper.step(session)
        if self.keeper.reverify_result() is False and self.state in IN_SEARCH:
            self._start_plan("mission changed on the vehicle")
        if self.watch.link_back(session) and self.keeper.active is not None and self.state in IN_SEARCH:
            self.keeper.begin_reverify(session)
        self.beliefs.fold(self.ports.feed, self.history)
        self._share_plan()
        in_search, verified = self.state in IN_SEARCH, self.keeper.active is not None
        if self.watch.operator_released(session, in_search=in_search, verified=verified) and in_search:
            self._start_plan("back in AUTO")  # (in FINISHING the end action comes first)
        wind = self.watch.wind(session)  # announced when its source changes
        self.planner.wind_en_m_s = (wind.east_m_s, wind.north_m_s)
        self.journal.announce_store_health()
        self.journal.announcer.flush()
        handler = {State.WAITING_FOR_VEHICLE: self._waiting, State.PLANNING: self._planning,
                   State.REPLANNING: self._planning, State.UPLOADING: self._uploading,
                   State.SEARCHING: self._searching, State.FINISHING: self._finishing}.get(self.state)
        if handler is not None:
            handler()
        self.beliefs.snapshot(self.clock(), self.odometer.flown_m)
        # Healthy means this loop runs: a lost link is the radio's problem, and a restart would not mend it.
        self.notifier.alive(self.clock())

    def _share_plan(self) -> None:
        """The rest of the verified mission, for the team (sent with every digest), at most once a second."""
        team, active, now = self.ports.team, self.keeper.active, self.clock()
        if team is None or active is None or now < self._plan_shared_s + 1.0:
            return
        self._plan_shared_s = now
        plan = self.planner.own_plan(active.progress.poses[active.progress.index:],
                                     self.counters.uploads + self.counters.extensions)
        if plan is not None:
            team.own_plan = plan

    def _apply(self, outcome: Outcome) -> None:
        """The one transition: the table's next state for (state, event), announced with the outcome's why."""
        state, why = next_state(self.state, outcome.event), outcome.why
        if state is self.state and not why:
            return
        log.info("%s -> %s%s", self.state.value, state.value, f" ({why})" if why else "")
        self.journal.event("state", previous=self.state.value, state=state.value, why=why, on=outcome.event.name)
        self.state = state
        self.journal.say(state.value if not why else f"{state.value} {why}")
        self.notifier.status(f"{state.value}{': ' + why if why else ''}")

    def _start_plan(self, why: str) -> None:
        outcome = self.planner.start(why)
        if outcome is not None:
            self._apply(outcome)

    def _waiting(self) -> None:
        """The vehicle known, the planner warm (READY=1 once), the autopilot's limits allowing the mission."""
        if not self.watch.known(self.session, self.history.latest() is not None):
            return
        if not self.notifier.is_ready:
            if not self.planner.warm():
                return
            st, name = self.session.state, self.watch.dialect.name  # READY=1 once, the watchdog from now on
            self.history.set_home_alt_amsl_m(st.home_alt_amsl_m)
            self.journal.event("vehicle_known", autopilot=name, mode=st.mode, streams=self.watch.streams_how)
            self.notifier.ready(f"vehicle {name} in {st.mode}")
        if not self.watch.limits.allows(self.session, self.watch.dialect):
            return
        if self.keeper.active is not None:  # restored after a restart
            self._apply(Outcome(Event.MISSION_RESTORED, "resuming the restored mission"))
            self.keeper.begin_reverify(self.session)
        else:
            self._start_plan("first plan")

    def _planning(self) -> None:
        got = self.planner.poll()
        if not isinstance(got, ReadyPlan):
            if got is not None:
                self._apply(got)
            return
        if self.state is State.REPLANNING:
            self.counters.replans += 1
        if self.watch.operator_has_control and not self.settings.control.may_retake_control:
            self._apply(Outcome(Event.PLAN_KEPT, "operator has control: plan kept, not uploaded"))
            return
        self._apply(Outcome(Event.PLAN_READY, f"{len(got.path)} poses"))
        refused = self.keeper.begin_upload(self.session, got.doc, got.path)
        if refused is not None:
            self._after_upload(refused)

    def _uploading(self) -> None:
        outcome = self.keeper.upload_outcome()
        if outcome is not None:
            self._after_upload(outcome)

    def _after_upload(self, outcome: Outcome) -> None:
        if outcome.event is Event.UPLOAD_FAILED_RETRY:
            self.planner.retry_later()
        self._apply(outcome)

    def _searching(self) -> None:
        active = self.keeper.active
        if active is None:
            self._start_plan("no verified mission")
            return
        active.track(self.history.latest(), self.odometer.flown_m)
        if self.keeper.reverify_due(self.session):
            self.keeper.begin_reverify(self.session)
            return
        if self.planner.remaining_budget_m <= 0:
            self._apply(Outcome(Event.BUDGET_SPENT, "budget spent"))
            return
        if active.flown and active.progress.length_m > 0:  # the budget left is the search's, not the plan's
            if self.planner.final_leg:
                self._apply(Outcome(Event.MISSION_FLOWN, "mission flown"))
            elif self.planner.replanning:
                self._start_plan("mission flown, budget left")
            return  # (a pattern flown once: its final loiter until the budget is spent)
        if self.watch.operator_has_control and not self.settings.control.may_retake_control:
            return
        in_pass = self.look is not None and self.look.in_pass(active)
        if not in_pass and self._look_again(active):
            return
        if self.keeper.extension_due(self.session):  # the plan's next stretch, no change of state
            self.keeper.begin_extension(self.session)
        if in_pass:  # no replan cuts a pass short: it rejoins the plan first
            return
        why = self.planner.due()
        if why is not None:
            self._start_plan(why)

    def _look_again(self, active) -> bool:
        """A confirming pass over a possible sighting that waited unconfirmed (service/look_again.py); True if one starts."""
        now = self.history.newest_unix_s
        if self.look is None or now is None or self.keeper.busy or active.plan is None:
            return False
        sighting = self.look.due(self.beliefs.detections_t_en_m,
                                 [(t.east_m, t.north_m) for t in self.confirmed.values()], now)
        if sighting is None:
            return False
        self.look.mark(sighting)
        v, rs = self.mission.vehicle, self.settings.replanning
        path, rejoin = with_pass(active.poses_enu, active.progress.index,
                                 lookahead_m(v.airspeed_m_s, 0.0, rs.upload_time_s, self.telemetry.rate.rate),
                                 sighting, v.min_turn_radius_m, self.mission.planner.sample_spacing_m)
        self.counters.passes += 1
        self.journal.event("look_again", east_m=round(sighting.east_m, 1), north_m=round(sighting.north_m, 1),
                           detections=sighting.detections, last_s=round(now - sighting.last_s, 1))
        self._apply(Outcome(Event.PASS_READY, f"a second look: {sighting.detections} detections"))
        self.look.flying(path, rejoin)
        refused = self.keeper.begin_path(self.session, active.plan, path)
        if refused is not None:
            self._after_upload(refused)
        return True

    def _finishing(self) -> None:
        if not self.keeper.end_action(self.session):
            return
        action, flown_m = self.settings.control.end_action, self.odometer.flown_m
        self.journal.event("finished", action=action, flown_m=round(flown_m, 1))
        self._apply(Outcome(Event.END_ACTION_DONE, f"{action} after {flown_m:.0f} m"))

    def _restore(self, r: Restored) -> None:
        """Carry on an interrupted run: belief, acknowledged frames, budget, verified mission."""
        replayed, skipped = self.beliefs.restore(r)
        self.odometer.flown_m = r.budget_used_m
        self.keeper.restore(r)
        self.journal.event("restored", flown_m=r.budget_used_m, frames_replayed=replayed, frames_skipped=skipped,
                           mission_items=0 if r.verified_mission is None else len(r.verified_mission))
        log.info("restored the interrupted run %s: %.0f m flown, %d frames replayed", r.run_dir, r.budget_used_m,
                 replayed)

    def summary(self) -> dict:
        c, feed = self.counters, self.feed
        return {
            "state": self.state.value, "flown_m": round(self.odometer.flown_m, 1),
            "budget_m": self.mission.vehicle.budget_m, "entropy_prior_bits": round(self.prior_entropy_bits, 2),
            "entropy_now_bits": round(self.belief.entropy_bits(), 2), "frames_applied": c.frames_applied,
            "frames_dropped": feed.counters.to_json() if feed else {}, "detections": c.detections,
            "confirmed_targets": [t.to_json() for t in self.beliefs.confirmed_targets()],
            "plans": c.plans, "replans": c.replans, "uploads": c.uploads, "extensions": c.extensions,
            "passes": c.passes,
            "upload_failures": c.upload_failures,
            "link_losses": c.link_losses, "operator_takeovers": c.operator_takeovers,
            "link_counters": vars(self.link.counters) if self.link else {},
            "vehicle_rate": round(self.telemetry.rate.rate, 2) if self.ports else None,
        }
