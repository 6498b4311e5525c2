"""The companion service's state machine: connect, plan, upload, search, replan, finish.

States (every transition is logged, written to the event log and announced as STATUSTEXT):

CONNECTING -> WAITING_FOR_VEHICLE -> PLANNING -> UPLOADING -> SEARCHING <-> REPLANNING
                                                                 |
                                                             FINISHING -> DONE

The loop never blocks on planning (a worker process plans) and folds telemetry and camera
frames in on every pass. Uploads block the loop for their duration but keep folding telemetry.

Operator authority: once the search is flying in AUTO, a mode change the service did not
command hands control to the operator. The service then stops commanding modes and uploads,
keeps folding observations into the belief, and resumes when the vehicle is back in AUTO (or,
with `control.may_retake_control`, switches it back to AUTO at the next replan).

Safety: AUTO is set only over a verified mission; a vehicle left in AUTO over a mission the
service no longer knows is switched to the `end_action` mode (with `control.may_set_auto`) or
reported. Nothing the vehicle or the planner does ends the loop (a plan with no edge, an
aircraft outside the area, a refused or failed upload are states); an unexpected error does,
as `ServiceFailure` (exit 1, restarted by systemd). docs/service.md has the rules.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path
from collections.abc import Callable
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from tigris_companion.autopilot.dialect import DIALECTS, dialect
from tigris_companion.autopilot.errors import CommandError, LinkError, MissionTransferError, SafetyError, VehicleMission
from tigris_companion.autopilot.limits import AutopilotLimits, check_flyable, enforce_flyable, read_limits
from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.mavlink_ids import NAV_COMMANDS, MavCmd, MsgId
from tigris_companion.autopilot.mission_compare import differences
from tigris_companion.autopilot.mission_items import MissionOptions, first_new_item, plan_to_items
from tigris_companion.autopilot.mission_upload import UploadConfig, download_mission, upload_mission
from tigris_companion.autopilot.modes import auto_mode, end_action_mode
from tigris_companion.autopilot.param_protocol import ParamTimeouts
from tigris_companion.autopilot.plan_file import plan_from_dict
from tigris_companion.autopilot.safety import SafetyLimits, limits_for_mission, violations
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.belief.camera import Camera
from tigris_companion.belief.coverage import Coverage
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.belief.reward import CONFIDENCE_THRESHOLD
from tigris_companion.belief.sensor import SensorModel
from tigris_companion.config import Mission
from tigris_companion.errors import ExitCode, TigrisError
from tigris_companion.planning.plan import Plan, plan_json
from tigris_companion.service.belief_update import apply_frame
from tigris_companion.service.notify import Notifier
from tigris_companion.service.observations import DropReason, ObservationFeed, replayable
from tigris_companion.service.planner_worker import PlannerWorker, PlanRequest, problem_for
from tigris_companion.service.pose_history import PoseHistory
from tigris_companion.service.replan import (
    SEARCH_WINDOW_M,
    PathProgress,
    ReplanPolicy,
    join_paths,
    lookahead_m,
    poses_along_items,
)
from tigris_companion.service.run_store import Restored, RunStore
from tigris_companion.service.settings import Settings, area_margin_m, safety_band_m
from tigris_companion.service.confirmed import ConfirmedTarget, confirmed_targets
from tigris_companion.service.statustext import Announcer
from tigris_companion.service.telemetry import Odometer, Telemetry
from tigris_companion.service.transit import outside_m

log = logging.getLogger("tigris_companion.service")

LOOP_WAIT_S = 0.02  # the loop waits at most this long for MAVLink traffic
BELIEF_SNAPSHOT_S = 1.0  # at most one belief snapshot per wall second (the observation log covers the rest)
FIRST_PLAN_RETRY_S = 5.0  # after a failed first upload, plan again after this long
HOME_REQUEST_PERIOD_S = 2.0  # ask for HOME_POSITION this often until it arrives
REVERIFY_RETRY_S = 5.0  # a failed re-verification is tried again after this long
PROGRESS_SLACK_M = 80.0  # progress may run this far ahead of the distance flown (cross-track, chords)
LIMITS_RECHECK_S = 30.0  # a mission the autopilot's limits refuse is checked again this often
PARAM_TIMEOUTS = ParamTimeouts(timeout_s=1.0, retries=3)  # PARAM_REQUEST_READ resends at vehicle_known


class ServiceFailure(TigrisError):
    """An unexpected error inside the running loop (a bug): logged with its traceback, restarted by systemd."""

    exit_code = ExitCode.FAILURE

    def __init__(self, state: str, error: BaseException):
        super().__init__(f"unexpected error in state {state}: {error!r} (traceback in the log); "
                         f"exit {int(ExitCode.FAILURE)} so that systemd restarts the service")


class State(str, Enum):
    CONNECTING = "CONNECTING"
    WAITING_FOR_VEHICLE = "WAITING_FOR_VEHICLE"
    PLANNING = "PLANNING"
    UPLOADING = "UPLOADING"
    SEARCHING = "SEARCHING"
    REPLANNING = "REPLANNING"
    FINISHING = "FINISHING"
    DONE = "DONE"


@dataclass
class Counters:
    frames_applied: int = 0
    detections: int = 0
    plans: int = 0
    uploads: int = 0
    upload_failures: int = 0
    replans: int = 0
    link_losses: int = 0
    operator_takeovers: int = 0
    plan_failures: int = 0  # plans that raised or had no edge
    safe_mode_switches: int = 0  # end_action mode commanded over an unknown mission in AUTO


@dataclass(frozen=True)
class PendingPlan:
    """A plan being made, and the mission (and the pose along it) it will start from."""

    future: Future
    request: PlanRequest
    from_mission: "ActiveMission | None"
    start_index: int | None  # index of the plan's start pose on from_mission's path

    def committed_prefix(self, pose, flown_m: float) -> np.ndarray:
        """The old path from where the aircraft is now to the new plan's start (empty for a first plan)."""
        if self.from_mission is None or self.start_index is None:
            return np.empty((0, 4))
        index = self.from_mission.track(pose, flown_m)
        return self.from_mission.progress.poses[min(index, self.start_index) : self.start_index + 1]


@dataclass
class ActiveMission:
    """The mission the vehicle holds and we verified: its items and the dense path they follow."""

    items: list
    poses_enu: np.ndarray
    progress: PathProgress = field(init=False)
    _flown_at_update_m: float | None = field(default=None, init=False)

    def __post_init__(self):
        self.progress = PathProgress(self.poses_enu)

    def track(self, pose, flown_m: float) -> int:
        """Progress along the path for the aircraft at `pose`, advancing no farther than it flew."""
        if pose is None:
            return self.progress.index
        advance = SEARCH_WINDOW_M if self._flown_at_update_m is None else flown_m - self._flown_at_update_m + PROGRESS_SLACK_M
        self._flown_at_update_m = flown_m
        return self.progress.update(pose.east_m, pose.north_m, advance)


class Supervisor:
    """One flight of the service; `run()` returns when the search is DONE or a stop is asked."""

    def __init__(self, settings: Settings, mission: Mission, *, store: RunStore, restored: Restored | None = None,
                 notifier: Notifier | None = None, stop_requested: Callable[[], bool] = lambda: False,
                 clock: Callable[[], float] = time.monotonic, seed: int | None = None,
                 worker: PlannerWorker | None = None):
        self.settings = settings
        self.mission = mission
        self.store = store
        self.restored = restored
        self.notifier = notifier or Notifier()
        self.stop_requested = stop_requested
        self.clock = clock
        self.seed = mission.planner.seed if seed is None else seed
        self.state = State.CONNECTING
        self.counters = Counters()
        self.camera = Camera.from_config(mission.camera)
        self.sensor = SensorModel.from_config(mission.sensor)
        self.belief = BeliefGrid.from_mission(mission)
        self.prior_entropy_bits = self.belief.entropy_bits()
        self.coverage = Coverage(self.camera, self.belief.geometry, self.belief.inside, self.sensor.cutoff_m, 10.0)
        self.history = PoseHistory(mission.origin.geo(), max_pose_gap_s=settings.observations.max_pose_gap_s)
        self.odometer = Odometer()
        self.policy = ReplanPolicy(settings.replanning.period_s or 0.0, settings.replanning.on_detection,
                                   settings.replanning.entropy_drop_bits or 0.0)
        self.active: ActiveMission | None = None
        self.plans: list[np.ndarray] = []  # every plan's dense path, for the report
        self.detections_en_m: list[tuple[float, float]] = []
        self.entropy_track: list[tuple[float, float]] = []  # (vehicle Unix time [s], belief entropy [bit])
        self.kind: str | None = None if settings.link.autopilot == "auto" else settings.link.autopilot
        self.operator_has_control = False
        self._pending: PendingPlan | None = None
        self._last_plan_vehicle_s: float | None = None
        self._last_plan_entropy = self.prior_entropy_bits
        self._likely_targets_at_plan = 0
        self._next_snapshot_s = 0.0
        self._dirty = False  # the belief changed since the last snapshot
        self._retry_plan_at_s = 0.0
        self._link_was_lost = False
        self._streams_requested = False
        self._final_leg = False  # the budget left is the current mission's: no more replans
        self._reverify_at_s: float | None = None  # when to try a failed re-verification again
        self._streams_how = ""
        self._next_home_request_s = 0.0
        self._applied_seq = -1  # the last acknowledged observation folded into the belief
        self.autopilot_limits: AutopilotLimits | None = None  # read at vehicle_known
        self._limits_check_at_s = 0.0  # when to read (again) the autopilot's limits
        self._flyable = False  # the autopilot's limits were read and allow the mission
        self._warned: set[str] = set()  # warnings already logged once
        self.last_mission_plan: Path | None = None
        self.worker = worker if worker is not None else PlannerWorker(mission, settings.replanning.planner)  # warms up before READY
        self.confirmed: dict[int, ConfirmedTarget] = {}  # cell -> target, announced once each
        self.link: Link | None = None
        self.session: VehicleSession | None = None
        self.feed: ObservationFeed | None = None
        self.announcer: Announcer | None = None
        self.telemetry: Telemetry | None = None

    # --- lifecycle ------------------------------------------------------------------------

    def open(self) -> None:
        """Open the MAVLink link and the observation socket; restore an interrupted run."""
        ls = self.settings.link
        self.link = Link.open(ls.url, source_system=ls.autopilot_system_id, source_component=ls.own_component_id,
                              accept=(ls.autopilot_system_id, ls.autopilot_component_id), clock=self.clock,
                              **ls.security())
        self.telemetry = Telemetry(self.history, self.odometer, self.clock)
        self.session = VehicleSession(self.link, target_system=ls.autopilot_system_id,
                                      target_component=ls.autopilot_component_id, link_timeout_s=ls.link_timeout_s,
                                      on_message=self.telemetry.on_message)
        host, port = self.settings.observation_address
        self.feed = ObservationFeed(host, port, pending_timeout_s=self.settings.observations.pending_timeout_s,
                                    policy=self.settings.observations.policy(), clock=self.clock)
        self.link.watch(self.feed.fileno(), self.feed.receive)  # a flood is drained while the loop waits
        self.announcer = Announcer(self.link.send, self.clock)
        self._restore()

    def close(self) -> None:
        """Stop the worker and the sockets, and save the belief (the graceful part of a shutdown).

        A plan still being made gets half of `shutdown.graceful_timeout_s`; the rest is for the disk.
        """
        self.worker.close(timeout_s=self.settings.shutdown.graceful_timeout_s / 2)
        if self.feed is not None:
            self.feed.close()
        if self.link is not None:
            self.link.close()
        self._snapshot(force=True)
        if self.state is State.DONE:
            self.store.finish(self.summary())
        self.store.close()

    def run(self, on_step: Callable[["Supervisor"], None] | None = None) -> State:
        """The main loop; returns the final state (DONE, or where a stop request found it)."""
        if self.link is None:
            self.open()
        self._to(State.WAITING_FOR_VEHICLE, f"link {self.settings.link.url}")
        while self.state is not State.DONE:
            if self.stop_requested():
                self._event("stop", state=self.state.value)
                self.notifier.stopping(f"stopping in {self.state.value}")
                break
            try:
                self.step()
            except Exception as err:  # a bug, not the vehicle or the planner: end so that systemd restarts us
                log.exception("unexpected error in the service loop in %s", self.state.value)
                self._event("failed", state=self.state.value, error=repr(err))
                raise ServiceFailure(self.state.value, err) from err
            if on_step is not None:
                on_step(self)
        return self.state

    def finish(self, why: str) -> None:
        """End the search now with the configured end action."""
        self._to(State.FINISHING, why)

    # --- one pass of the loop -----------------------------------------------------------------

    def step(self) -> None:
        self.session.pump(LOOP_WAIT_S)
        self._watch_link()
        self._fold_observations()
        self._watch_mode()
        self._announce_store_health()
        self.announcer.flush()
        handler = {
            State.WAITING_FOR_VEHICLE: self._waiting,
            State.PLANNING: self._planning,
            State.REPLANNING: self._planning,
            State.SEARCHING: self._searching,
            State.FINISHING: self._finishing,
        }.get(self.state)
        if handler is not None:
            handler()
        self._snapshot()
        # Healthy means this loop runs: a lost link is the radio's problem, and a restart would not mend it.
        self.notifier.alive(self.clock())

    def _announce_store_health(self) -> None:
        """Say when persistence degrades (a full disk) or catches up; the run store logs the journal line."""
        for change in self.store.health_changes():
            self.announcer.say(change.text, "warning" if change.degraded else "info")
            self._event("persistence", degraded=change.degraded, detail=change.detail)

    def _to(self, state: State, why: str = "") -> None:
        if state is self.state and not why:
            return
        log.info("%s -> %s%s", self.state.value, state.value, f" ({why})" if why else "")
        self._event("state", previous=self.state.value, state=state.value, why=why)
        self.state = state
        self.announcer.say(state.value if not why else f"{state.value} {why}")
        self.notifier.status(f"{state.value}{': ' + why if why else ''}")

    def _event(self, event: str, **data) -> None:
        self.store.event(event, vehicle_unix_s=self.history.newest_unix_s, **data)

    # --- link, vehicle and operator -----------------------------------------------------------

    def _watch_link(self) -> None:
        lost = self.session.link_lost()
        if lost and not self._link_was_lost:
            self.counters.link_losses += 1
            log.warning("link lost: nothing heard for %.1f s", self.settings.link.link_timeout_s)
            self._event("link_lost")
        elif self._link_was_lost and not lost:
            log.info("link back")
            self._event("link_restored")
            if self.active is not None and self.state in (State.SEARCHING, State.REPLANNING):
                self._reverify()
        self._link_was_lost = lost

    def _reverify(self) -> None:
        """After a link loss or a restart: does the vehicle still hold our verified mission?

        A failed download is tried again every REVERIFY_RETRY_S until it answers.
        """
        self._reverify_at_s = None
        try:
            held = download_mission(self.session, timeouts=self.settings.link.mission_timeouts.protocol(),
                                    timeout_s=self.settings.link.upload_timeout_s)
        except (MissionTransferError, LinkError) as err:
            log.warning("mission re-verification failed (trying again in %.0f s): %s", REVERIFY_RETRY_S, err)
            self._event("reverify_failed", error=str(err))
            self._reverify_at_s = self.clock() + REVERIFY_RETRY_S
            return
        diffs = differences(self.active.items, held, kind=self.kind)
        if diffs:
            log.warning("the vehicle's mission differs from the verified one (%s); replanning", diffs[0])
            self._event("reverify_differs", differences=diffs[:5])
            self._mission_lost("mission changed on the vehicle")
            self._start_plan(State.REPLANNING, "mission changed on the vehicle")
        else:
            self._event("reverified", items=len(held))
            self.announcer.say("mission re-verified")

    def _mission_lost(self, why: str) -> None:
        """The vehicle no longer holds a mission we verified: it must not fly it in AUTO.

        In AUTO (and with `control.may_set_auto`, the operator not in control) the vehicle is
        switched to the end action's mode (LOITER or RTL) until a verified upload sets AUTO again;
        without `may_set_auto` the service only reports it.
        """
        self.active = None
        st = self.session.state
        if self.kind is None or st.custom_mode != self._auto_custom_mode() or self.operator_has_control:
            return  # not flying a mission on its own: nothing to stop
        if not self.settings.control.may_set_auto:
            log.error("the vehicle flies an unknown mission in AUTO (%s); may_set_auto is false: only reporting", why)
            self._event("mission_unknown_in_auto", why=why, commanded=None)
            self.announcer.say("AUTO ON UNKNOWN MISSION: pilot action", "error")
            return
        mode = end_action_mode(self.kind, self.settings.control.end_action)
        try:
            self.session.command(MavCmd.DO_SET_MODE, mode.params, timeouts=self.settings.link.command_timeouts.protocol(),
                                 confirm=lambda m: m.name == "HEARTBEAT" and int(m["custom_mode"]) == mode.custom_mode)
        except (CommandError, LinkError) as err:
            log.error("could not switch the vehicle to %s over an unknown mission: %s", mode.name, err)
            self._event("safe_mode_failed", mode=mode.name, why=why, error=str(err))
            return
        self.counters.safe_mode_switches += 1
        log.warning("the vehicle's mission is unknown (%s): switched to %s until a verified upload", why, mode.name)
        self._event("safe_mode", mode=mode.name, why=why)
        self.announcer.say(f"mission unknown: {mode.name}, retrying", "warning")

    def _watch_mode(self) -> None:
        """During the search AUTO is the service's mode and any other is the operator's.

        No grace is needed after the service's own switch: an upload that sets AUTO returns only
        once a HEARTBEAT shows AUTO, and heartbeats come in order, so a later one showing another
        mode is a later switch. The service's RTL comes after the search.
        """
        st = self.session.state
        if st.custom_mode is None or self.kind is None or self.active is None:
            return
        if st.custom_mode == self._auto_custom_mode():
            if self.operator_has_control:
                self.operator_has_control = False
                self._event("operator_released", mode=st.mode)
                self.announcer.say("AUTO again: resuming")
                self._start_plan(State.REPLANNING, "back in AUTO")
        elif not self.operator_has_control and self._in_search():
            self.operator_has_control = True
            self.counters.operator_takeovers += 1
            log.warning("operator switched to %s: no more commands or uploads until AUTO", st.mode)
            self._event("operator_took_control", mode=st.mode)
            self.announcer.say(f"operator in {st.mode}: standing by", "warning")

    def _in_search(self) -> bool:
        return self.state in (State.SEARCHING, State.REPLANNING)

    def _auto_custom_mode(self) -> int:
        return auto_mode(self.kind).custom_mode

    def _waiting(self) -> None:
        """Wait for the vehicle's kind, position and home; ask for the streams and for home."""
        st = self.session.state
        if st.kind is None:
            return
        if self.kind is None:
            if st.kind not in DIALECTS:
                log.error("unsupported autopilot kind %s", st.kind)
                return
            self.kind = st.kind
        if not self._streams_requested:
            try:
                self._streams_how = self.session.request_streams(self._stream_rates())
            except LinkError as err:
                log.warning("stream request failed: %s", err)
                return
            self._streams_requested = True
        if st.home_alt_amsl_m is None:
            now = self.clock()
            if now >= self._next_home_request_s:
                self._next_home_request_s = now + HOME_REQUEST_PERIOD_S
                self.link.send("COMMAND_LONG", target_system=self.session.target_system,
                               target_component=self.session.target_component, command=int(MavCmd.REQUEST_MESSAGE),
                               param1=float(MsgId.HOME_POSITION))
            return
        if st.lat_deg is None or self.history.latest() is None:
            return
        if not self.notifier.is_ready and not self._planner_warm():
            return
        if not self.notifier.is_ready:  # the vehicle is known: READY=1 once, the watchdog from now on
            self.history.set_home_alt_amsl_m(st.home_alt_amsl_m)
            self._event("vehicle_known", autopilot=self.kind, mode=st.mode, streams=self._streams_how)
            self.notifier.ready(f"vehicle {self.kind} in {st.mode}")
        if not self._check_autopilot_limits():
            return
        if self.active is not None:  # restored after a restart
            self._to(State.SEARCHING, "resuming the restored mission")
            self._reverify()
        else:
            self._start_plan(State.PLANNING, "first plan")

    def _planner_warm(self) -> bool:
        """True once the worker's warm-up (the compiled kernels) is done; a failed one is logged, not fatal."""
        warm = self.worker.warm
        if warm is None or not warm.done():
            return warm is None
        self.worker.warm = None
        try:
            w = warm.result()
            self._event("planner_warm", iterations=w.iterations, elapsed_s=round(w.elapsed_s, 2))
        except Exception as err:  # the first real plan then compiles; the flight goes on
            log.error("planner warm-up failed: %s", err)
            self._event("planner_warm_failed", error=repr(err))
        return True

    def _announce_confirmed(self) -> None:
        """Each newly confirmed target once, to the ground station and the event log."""
        for target in confirmed_targets(self.belief, self.mission.origin.geo(), self.settings.observations.confirm_threshold):
            if target.cell not in self.confirmed:
                self.confirmed[target.cell] = target
                self._event("target_confirmed", **target.to_json())
                self.announcer.say(target.status_line(), "notice")

    def _check_autopilot_limits(self) -> bool:
        """Read the autopilot's limits (once they allow the mission, never again); False while they refuse it.

        A refused mission keeps the service waiting, and the limits are read again every
        LIMITS_RECHECK_S (an operator may change the parameter, or the mission file and restart).
        """
        now = self.clock()
        if self._flyable or now < self._limits_check_at_s:
            return self._flyable
        self._limits_check_at_s = now + LIMITS_RECHECK_S
        try:
            limits = read_limits(self.session, self.kind, PARAM_TIMEOUTS)
        except LinkError as err:
            log.warning("reading the autopilot's limits failed (trying again in %.0f s): %s", LIMITS_RECHECK_S, err)
            return False
        self.autopilot_limits = limits
        self.store.save_autopilot_limits(limits.to_json())
        self._event("autopilot_limits", **limits.to_json())
        v = self.mission.vehicle
        result = check_flyable(limits, turn_radius_m=v.min_turn_radius_m, airspeed_m_s=v.airspeed_m_s)
        self._warn_once(result.warnings)
        if result.refusals:
            for refusal in result.refusals:
                log.error("mission refused by the autopilot's limits (checking again in %.0f s): %s",
                          LIMITS_RECHECK_S, refusal)
            self._event("mission_not_flyable", refusals=result.refusals)
            self.announcer.say("MISSION NOT FLYABLE: see the log", "error")
            return False
        self._flyable = True
        return True

    def _warn_once(self, warnings: list[str]) -> None:
        for text in warnings:
            if text not in self._warned:
                self._warned.add(text)
                log.warning("autopilot limits: %s", text)
                self._event("autopilot_warning", warning=text)

    def _stream_rates(self) -> dict[int, float]:
        hz = self.settings.link.telemetry_rate_hz
        return {MsgId.GLOBAL_POSITION_INT: hz, MsgId.ATTITUDE: hz, MsgId.SYSTEM_TIME: 1.0, MsgId.VFR_HUD: 2.0,
                MsgId.MISSION_CURRENT: 1.0, MsgId.HOME_POSITION: 0.2}

    # --- observations -------------------------------------------------------------------------

    def _fold_observations(self) -> None:
        """Fold the posed frames into the belief, then log them in one fsynced batch before they count."""
        records, points = [], []
        for pf in self.feed.poll(self.history):
            summary = apply_frame(self.belief, self.coverage, self.sensor, pf.pose, pf.frame.detections,
                                  min_score=self.settings.observations.min_score)
            if summary.outside_area:
                self.feed.drop(DropReason.OUTSIDE_AREA, "footprint outside the search area", pf.frame)
                continue
            records.append(pf.to_json())
            points += [[round(d.east_m, 1), round(d.north_m, 1)] for d in summary.placed]
        if not records:
            return
        self._applied_seq = self.store.append_observations(records)[-1]  # acknowledged: on disk
        self.counters.frames_applied += len(records)
        if points:
            self.counters.detections += len(points)
            self.detections_en_m.extend((e, n) for e, n in points)
            self._event("detections", frames=len(records), points_en_m=points)
        self._dirty = True
        if points:
            self._announce_confirmed()
        newest = self.history.newest_unix_s
        if newest is not None and (not self.entropy_track or newest - self.entropy_track[-1][0] >= 1.0):
            self.entropy_track.append((newest, self.belief.entropy_bits()))

    def _snapshot(self, force: bool = False) -> None:
        now = self.clock()
        if (self._dirty or force) and (force or now >= self._next_snapshot_s):
            self.store.save_belief(self.belief, applied_through_seq=self._applied_seq, budget_used_m=self.odometer.flown_m)
            self.store.record_budget(self.odometer.flown_m)
            self._dirty = False
            self._next_snapshot_s = now + BELIEF_SNAPSHOT_S

    # --- planning ------------------------------------------------------------------------------

    def _likely_targets(self) -> int:
        """Cells whose belief is at or above the confidence threshold (0.5): confirmed detections."""
        return int(np.count_nonzero(self.belief.prob[self.belief.inside] >= CONFIDENCE_THRESHOLD))

    @property
    def remaining_budget_m(self) -> float:
        return self.mission.vehicle.budget_m - self.odometer.flown_m

    def _start_plan(self, state: State, why: str) -> None:
        """Submit a plan from where the aircraft will be once the new mission takes effect."""
        if self._pending is not None:
            return
        pose = self.history.latest()
        if pose is None:
            return
        rs = self.settings.replanning
        start = np.array([pose.east_m, pose.north_m, pose.up_m, pose.yaw_rad])
        ahead, committed_m = None, 0.0
        if self.active is not None:
            self.active.track(pose, self.odometer.flown_m)
            prog = self.active.progress
            ahead = prog.ahead(lookahead_m(self.mission.vehicle.airspeed_m_s, rs.planning_time_s, rs.upload_time_s,
                                           self.telemetry.rate.rate))
            start = prog.poses[ahead].copy()
            committed_m = float(prog.s_m[ahead] - prog.s_m[prog.index])
        lo, hi = self.mission.vehicle.altitude_agl_m.min_m, self.mission.vehicle.altitude_agl_m.max_m
        start[2] = min(max(start[2], lo), hi)
        budget = self.remaining_budget_m - committed_m
        if budget < self.mission.planner.extend_distance_m / 5:
            if self.active is None:
                self._to(State.FINISHING, "no budget to plan with")
            elif not self._final_leg:
                self._final_leg = True  # too little budget after the committed path: fly the mission out
                self._to(State.SEARCHING, "final leg: no more replans")
            return
        request = PlanRequest(self.mission, self.belief.prob.copy(), tuple(float(v) for v in start), budget,
                              rs.planner, self.seed + self.counters.plans + self.counters.plan_failures,
                              rs.planning_time_s, rs.reuse_tree)
        try:
            future = self.worker.submit(request)
        except BrokenProcessPool:  # the worker died (e.g. killed for memory): start a new one
            log.error("the planner worker died; starting a new one")
            self._event("planner_worker_restarted")
            self.worker = PlannerWorker(self.mission, rs.planner)  # the plan waits for its warm-up, not on its budget
            future = self.worker.submit(request)
        self._pending = PendingPlan(future, request, self.active, ahead)
        self._last_plan_vehicle_s = self.history.newest_unix_s
        self._last_plan_entropy = self.belief.entropy_bits()
        self._likely_targets_at_plan = self._likely_targets()
        self._to(state, why)

    def _planning(self) -> None:
        if self._pending is None:
            if self.clock() >= self._retry_plan_at_s:
                self._start_plan(self.state, "retry")
            return
        if self.remaining_budget_m <= 0:  # spent while the plan was being made: it has nothing left to fly
            self._pending = None
            self._event("plan_dropped", why="budget spent while planning")
            self._to(State.FINISHING, "budget spent")
            return
        if not self._pending.future.done():
            return
        pending, self._pending = self._pending, None
        try:
            plan: Plan = pending.future.result()
        except Exception as err:  # the worker died or the planner failed: keep flying what we have
            log.error("planning failed: %s", err)
            self._event("plan_failed", error=repr(err))
            self._after_failed_plan()
            return
        if len(plan.poses_enu) < 2:  # no edge: no budget for one, or a start the tree cannot extend
            log.warning("the plan has no edge (budget %.0f m from %s)", pending.request.budget_m,
                        [round(v, 1) for v in pending.request.start])
            self._event("plan_empty", budget_m=round(pending.request.budget_m, 1), start=list(pending.request.start))
            self._after_failed_plan()
            return
        self.counters.plans += 1
        if self.state is State.REPLANNING:
            self.counters.replans += 1
        self.plans.append(plan.poses_enu)
        doc = plan_json(plan, problem_for(pending.request), "prior.npy", str(self.settings.mission_path))
        self.store.save_plan(doc)
        committed = pending.committed_prefix(self.history.latest(), self.odometer.flown_m)
        self._event("planned", planner=plan.planner, seed=plan.seed, reward=plan.frame_reward, length_m=plan.length_m,
                    iterations=plan.iterations, tree_size=plan.tree_size, reused_nodes=plan.reused_nodes,
                    committed_poses=len(committed))
        if self.operator_has_control and not self.settings.control.may_retake_control:
            self._to(State.SEARCHING, "operator has control: plan kept, not uploaded")
            return
        self._upload(doc, join_paths(committed, plan.poses_enu))

    def _after_failed_plan(self) -> None:
        """Keep flying the verified mission, or plan again in a while (the aircraft will have moved)."""
        self.counters.plan_failures += 1
        if self.active is None:
            self._retry_plan_at_s = self.clock() + FIRST_PLAN_RETRY_S
        else:
            self._to(State.SEARCHING, "keeping the last verified mission")

    # --- upload -------------------------------------------------------------------------------

    def _limits(self) -> SafetyLimits:
        return limits_for_mission(self.mission, band_agl_m=safety_band_m(self.settings, self.mission),
                                  margin_m=area_margin_m(self.settings, self.mission),
                                  max_items=self.settings.limits.max_items,
                                  home_alt_amsl_m=self.session.state.home_alt_amsl_m,
                                  skip_seq0=dialect(self.kind).home_at_seq0)

    def _check_items(self, items: list) -> None:
        """The safety checks (SafetyError) and the autopilot's limits (SafetyError; warnings logged once).

        A transit into the area (the leading positional items outside its margin) may lie as
        far out as the aircraft is now plus two turn radii; everything after it as far as the margin.
        """
        limits = self._limits()
        pose = self.history.latest()
        turn_m = self.mission.vehicle.min_turn_radius_m
        reach_m = 0.0 if pose is None else outside_m(limits.polygon_en_m, (pose.east_m, pose.north_m)) + 2 * turn_m
        n = self._transit_items(items, limits) if reach_m > limits.margin_m else 0
        unbounded = dataclasses.replace(limits, max_items=len(items))  # the count is checked once, on the whole
        found = violations(items[:n], dataclasses.replace(unbounded, margin_m=reach_m)) + violations(items[n:], unbounded)
        if len(items) > limits.max_items:
            found.insert(0, f"{len(items)} items exceed the autopilot's limit of {limits.max_items}")
        if found:
            raise SafetyError(found)
        v = self.mission.vehicle
        result = check_flyable(self.autopilot_limits or AutopilotLimits.from_params(self.kind, {}),
                               turn_radius_m=v.min_turn_radius_m, airspeed_m_s=v.airspeed_m_s, items=items)
        self._warn_once(result.warnings)
        enforce_flyable(result)

    @staticmethod
    def _transit_items(items: list, limits: SafetyLimits) -> int:
        """How many leading items come before the first positional item within the area's margin."""
        for k, item in enumerate(items):
            if item.command in NAV_COMMANDS and not (limits.skip_seq0 and item.seq == 0):
                e, n, _ = limits.origin.to_enu(item.lat_deg, item.lon_deg, limits.origin.alt_amsl_m)
                if outside_m(limits.polygon_en_m, (float(e), float(n))) <= limits.margin_m:
                    return k
        return len(items)

    def _upload(self, doc: dict, path: np.ndarray) -> None:
        st = self.session.state
        plan_file = dataclasses.replace(plan_from_dict(doc, source="plan"), poses_enu=path)
        options = MissionOptions(kind=self.kind, home_alt_amsl_m=st.home_alt_amsl_m, home_lat_deg=st.home_lat_deg,
                                 home_lon_deg=st.home_lon_deg)
        state_before = self.state
        self._to(State.UPLOADING, f"{len(path)} poses")
        try:
            items = plan_to_items(plan_file, options)
            self._check_items(items)
            set_auto = (self.settings.control.may_set_auto and not self.operator_has_control) or (
                self.operator_has_control and self.settings.control.may_retake_control)
            config = UploadConfig(timeouts=self.settings.link.mission_timeouts.protocol(),
                                  command_timeouts=self.settings.link.command_timeouts.protocol(),
                                  set_current=first_new_item(self.kind), set_auto=set_auto,
                                  timeout_s=self.settings.link.upload_timeout_s)
            report = upload_mission(self.session, items, kind=self.kind, config=config,
                                    progress=lambda line: log.info("upload: %s", line))
        except SafetyError as err:
            self.counters.upload_failures += 1
            log.error("mission refused by the safety checks: %s", err)
            self._event("upload_refused", error=str(err))
            self.announcer.say("plan refused by safety checks", "error")
            self._after_failed_upload(state_before)
            return
        except (MissionTransferError, CommandError, LinkError) as err:
            self.counters.upload_failures += 1
            holds = getattr(err, "vehicle_mission", None)
            log.error("upload failed: %s", err)
            self._event("upload_failed", error=str(err), vehicle_mission=getattr(holds, "value", None))
            if holds is VehicleMission.UNKNOWN:
                self.announcer.say("UPLOAD FAILED: MISSION UNKNOWN", "error")
                self._mission_lost(f"upload failed: {err}")  # we no longer know what the vehicle flies
            else:
                self.announcer.say("upload failed: old mission kept", "warning")
            self._after_failed_upload(state_before)
            return
        self.counters.uploads += 1
        self.active = ActiveMission(items, path)
        self.last_mission_plan = self.store.save_mission(
            items, kind=self.kind, home=(st.home_lat_deg, st.home_lon_deg, st.home_alt_amsl_m),
            cruise_speed_m_s=self.mission.vehicle.airspeed_m_s, verified=report.verified)
        self.odometer.counting = True
        self._event("uploaded", items=len(items), verified=report.verified, mode=report.mode, stages_s=report.stage_s,
                    notes=report.notes)
        self._to(State.SEARCHING, f"{len(items)} items verified")

    def _after_failed_upload(self, state_before: State) -> None:
        if self.active is None:
            self._to(State.PLANNING, "retrying")
            self._retry_plan_at_s = self.clock() + FIRST_PLAN_RETRY_S
        else:
            self._to(State.SEARCHING, "keeping the last verified mission")

    # --- searching and finishing --------------------------------------------------------------

    def _searching(self) -> None:
        if self.active is None:
            self._start_plan(State.REPLANNING, "no verified mission")
            return
        self.active.track(self.history.latest(), self.odometer.flown_m)
        if self._reverify_at_s is not None and self.clock() >= self._reverify_at_s and not self.session.link_lost():
            self._reverify()
            return
        if self.remaining_budget_m <= 0:
            self._to(State.FINISHING, "budget spent")
            return
        if self.active.progress.remaining_m() < 1.0 and self.active.progress.length_m > 0:
            self._to(State.FINISHING, "mission flown")
            return
        if self._final_leg or (self.operator_has_control and not self.settings.control.may_retake_control):
            return
        newest = self.history.newest_unix_s
        since = 0.0 if newest is None or self._last_plan_vehicle_s is None else newest - self._last_plan_vehicle_s
        if since < self.settings.replanning.min_interval_s:
            return
        why = self.policy.due(since_last_s=since, detections_since=self._likely_targets() - self._likely_targets_at_plan,
                              entropy_drop_bits=self._last_plan_entropy - self.belief.entropy_bits())
        if why is not None:
            self._start_plan(State.REPLANNING, why)

    def _finishing(self) -> None:
        """The end action: RTL, or LOITER unless the vehicle already circles the mission's final loiter."""
        action = self.settings.control.end_action
        flown = self.active is not None and self.active.progress.remaining_m() < 1.0
        in_auto = self.kind is not None and self.session.state.custom_mode == self._auto_custom_mode()
        if not self.operator_has_control and (action == "rtl" or (in_auto and not flown)):
            mode = end_action_mode(self.kind, action)
            try:
                self.session.command(MavCmd.DO_SET_MODE, mode.params, timeouts=self.settings.link.command_timeouts.protocol())
            except (CommandError, LinkError) as err:
                log.error("%s failed: %s", mode.name, err)
                self._event("end_action_failed", error=str(err))
        self._event("finished", action=action, flown_m=round(self.odometer.flown_m, 1))
        self._to(State.DONE, f"{action} after {self.odometer.flown_m:.0f} m")

    # --- restart ------------------------------------------------------------------------------

    def _restore(self) -> None:
        """Carry on an interrupted run: belief, acknowledged frames, budget, verified mission."""
        r = self.restored
        if r is None:
            return
        r.apply_to(self.belief)
        self._applied_seq = r.applied_through_seq
        frames, skipped = replayable(r.observations)
        if skipped:
            log.warning("restore: %d damaged observation records in %s skipped", skipped, r.run_dir)
        for seq, pf in frames:
            apply_frame(self.belief, self.coverage, self.sensor, pf.pose, pf.frame.detections,
                        min_score=self.settings.observations.min_score)
            self._applied_seq = seq
        self._dirty = bool(frames)
        self.odometer.flown_m = r.budget_used_m
        if r.verified_mission is not None:
            self.active = ActiveMission(r.verified_mission, poses_along_items(r.verified_mission, self.mission.origin.geo()))
            self.last_mission_plan = r.verified_mission_file
            self.odometer.counting = True
        self._event("restored", flown_m=r.budget_used_m, frames_replayed=len(frames), frames_skipped=skipped,
                    mission_items=0 if r.verified_mission is None else len(r.verified_mission))
        log.info("restored the interrupted run %s: %.0f m flown, %d frames replayed", r.run_dir, r.budget_used_m,
                 len(frames))

    # --- summary ------------------------------------------------------------------------------

    def summary(self) -> dict:
        return {
            "state": self.state.value,
            "flown_m": round(self.odometer.flown_m, 1),
            "budget_m": self.mission.vehicle.budget_m,
            "entropy_prior_bits": round(self.prior_entropy_bits, 2),
            "entropy_now_bits": round(self.belief.entropy_bits(), 2),
            "frames_applied": self.counters.frames_applied,
            "frames_dropped": self.feed.counters.to_json() if self.feed else {},
            "detections": self.counters.detections,
            "confirmed_targets": [t.to_json() for t in confirmed_targets(
                self.belief, self.mission.origin.geo(), self.settings.observations.confirm_threshold)],
            "plans": self.counters.plans,
            "replans": self.counters.replans,
            "uploads": self.counters.uploads,
            "upload_failures": self.counters.upload_failures,
            "link_losses": self.counters.link_losses,
            "operator_takeovers": self.counters.operator_takeovers,
            "link_counters": vars(self.link.counters) if self.link else {},
            "vehicle_rate": round(self.telemetry.rate.rate, 2) if self.telemetry else None,
        }
