"""Keeping the mission: stretches written in flight and verified, re-verification, no AUTO over a mission we do not know.

Every exchange with the vehicle is a procedure (autopilot/procedure.py) stepped from the
service's loop, one at a time (`job`): an upload of a new plan's first stretch, the next
stretch of the plan being flown, a re-verification, a mode command. The loop never waits for
the vehicle. An upload's result is an `Outcome` (verified, or failed with or without a
verified mission still on the vehicle); the supervisor makes the transition.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tigris_companion.autopilot.errors import CommandError, LinkError, MissionTransferError, SafetyError, VehicleMission
from tigris_companion.autopilot.limits import enforce_flyable
from tigris_companion.autopilot.mavlink_ids import NAV_COMMANDS, MavCmd
from tigris_companion.autopilot.mission_compare import known_differences
from tigris_companion.autopilot.mission_items import MissionOptions, over_ground, plan_to_items
from tigris_companion.autopilot.mission_slots import Slots, Stretch, cut_stretch
from tigris_companion.autopilot.mission_upload import download, set_mode
from tigris_companion.autopilot.plan_file import PlanFile, plan_from_dict
from tigris_companion.autopilot.procedure import Procedure, Stepper
from tigris_companion.autopilot.safety import SafetyLimits, limits_for_mission, violations
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.autopilot.stretch_upload import StretchConfig, StretchReport, write_stretch
from tigris_companion.config import Mission
from tigris_companion.service.journal import Journal
from tigris_companion.service.replan import SEARCH_WINDOW_M, PathProgress, poses_along_items
from tigris_companion.service.run_store import Restored
from tigris_companion.service.settings import Settings, area_margin_m, safety_band_m
from tigris_companion.service.states import Counters
from tigris_companion.service.telemetry import Telemetry
from tigris_companion.service.transit import outside_m
from tigris_companion.service.transitions import Event, Outcome
from tigris_companion.service.vehicle_jobs import VehicleJobs
from tigris_companion.service.vehicle_watch import VehicleWatch

log = logging.getLogger("tigris_companion.service")
TERRAIN_REPORT_MAX_AGE_S = 10.0  # an older TERRAIN_REPORT does not count

REVERIFY_RETRY_S = 5.0  # a failed re-verification is tried again after this long
EXTEND_RETRY_S = 3.0  # a failed write of the next stretch is tried again after this long
UPLOAD_EVENTS = (Event.UPLOAD_VERIFIED, Event.UPLOAD_FAILED_RETRY, Event.UPLOAD_FAILED_KEPT)  # `upload_outcome`
PROGRESS_SLACK_M = 80.0  # progress may run this far ahead of the distance flown (cross-track, chords)


class Tracked:
    """Progress along a dense path for the aircraft, advancing no farther than it flew."""

    def __init__(self, poses_enu: np.ndarray):
        self.poses_enu = poses_enu
        self.progress = PathProgress(poses_enu)
        self._flown_at_update_m: float | None = None

    def track(self, pose, flown_m: float) -> int:
        """Progress along the path for the aircraft at `pose`."""
        if pose is None:
            return self.progress.index
        advance = SEARCH_WINDOW_M if self._flown_at_update_m is None else flown_m - self._flown_at_update_m + PROGRESS_SLACK_M
        self._flown_at_update_m = flown_m
        return self.progress.update(pose.east_m, pose.north_m, advance)


class ActiveMission(Tracked):
    """The verified plan the vehicle flies: its dense path, what the vehicle holds, the stretch it flies.

    `known` is the vehicle's mission as verified, each item at its seq (slots a failed write may
    have touched are left out); `flown` the stretch's items, from its first to its loiter.
    `stretch` and `plan` are None for a mission restored after a restart (it is flown out as it is).
    """

    def __init__(self, poses_enu: np.ndarray, known: list, flown: list, *, stretch: Stretch | None = None,
                 region: int | None = None, plan: PlanFile | None = None, options: MissionOptions | None = None):
        super().__init__(poses_enu)
        self.known, self.flown_items, self.stretch, self.region = known, flown, stretch, region
        self.plan, self.options = plan, options
        self.reverify_at_s: float | None = None  # a failed re-verification is tried again then
        self.extend_at_s = 0.0  # a failed write of the next stretch is tried again then

    @property
    def items(self) -> list:
        return self.flown_items

    @property
    def flown(self) -> bool:
        return self.progress.remaining_m() < 1.0

    def left_on_stretch_m(self) -> float:
        end = len(self.poses_enu) - 1 if self.stretch is None else self.stretch.end_index
        return float(self.progress.s_m[end] - self.progress.s_m[self.progress.index])

    def forget(self, seqs) -> None:
        """Slots a failed write may have changed: no longer known."""
        gone = set(seqs)
        self.known = [i for i in self.known if i.seq not in gone]


@dataclass
class _Write:
    """A stretch being written: the plan it belongs to and the aircraft's progress along that plan meanwhile."""

    tracked: Tracked
    plan: PlanFile
    options: MissionOptions
    stretch: Stretch
    seqs: list[int]  # the slots the write touches
    session: VehicleSession | None = None
    sent_whole: bool = False  # a whole upload's last item went out: PX4 may have switched to the stretch


class MissionKeeper:
    """`active` is the verified mission on the vehicle (None: none, or one we no longer know)."""

    def __init__(self, settings: Settings, mission: Mission, journal: Journal, counters: Counters,
                 telemetry: Telemetry, watch: VehicleWatch, jobs: VehicleJobs):
        self.settings = settings
        self.mission = mission
        self.journal = journal
        self.counters = counters
        self.telemetry = telemetry
        self.watch = watch
        self.jobs = jobs
        self.active: ActiveMission | None = None
        self.last_mission_plan: Path | None = None  # the verified mission as a QGC .plan
        self._pending: _Write | None = None
        self._unjumped: ActiveMission | None = None  # verified in the other region, its jump not confirmed
        self._frame_said: tuple[str, str] = (settings.uplink.altitude_frame, "")

    @property
    def busy(self) -> bool:
        return self.jobs.busy

    def restore(self, restored: Restored) -> None:
        """The verified mission of an interrupted run, tracked along its waypoints (re-verified once the vehicle is known)."""
        if restored.verified_mission is not None:
            items = restored.verified_mission
            slots = self._slots()
            region = None if slots is None or not items else slots.region_of(items[-1].seq)
            self.active = ActiveMission(poses_along_items(items, self.mission.origin.geo()), list(items), list(items),
                                        region=region)
            self.last_mission_plan = restored.verified_mission_file
            self.telemetry.odometer.counting = True

    def step(self, session: VehicleSession) -> None:
        """Once a loop pass: the aircraft's progress along a plan whose stretch is being written, and
        a stretch whose jump was not confirmed taken as flown once MISSION_CURRENT lies in its region."""
        if self._pending is not None:
            self._pending.tracked.track(self.telemetry.history.latest(), self.telemetry.odometer.flown_m)
        other, seq, slots = self._unjumped, session.state.mission_seq, self._slots()
        if other is not None and seq is not None and slots is not None:
            if slots.region_of(seq) == other.region:
                log.info("MISSION_CURRENT %d: the aircraft flies the stretch whose jump was not confirmed", seq)
                self.active, self._unjumped = other, None
            elif self.active is None or slots.region_of(seq) == self.active.region:
                self._unjumped = None  # still on the old stretch: the next write goes over the other one

    def cancel(self) -> None:
        """Abandon the running exchange (a stop): nothing more is sent.

        A whole upload abandoned once its last item went out may already be the vehicle's mission
        (PX4 switches to a transfer as it completes, mavlink_mission.cpp update_active_mission,
        before any read-back): it is kept on record, unverified, as the stretch the vehicle may fly.
        """
        write, self._pending = self._pending, None
        self.jobs.cancel()
        if write is not None and write.sent_whole and write.session is not None and not self.watch.dialect.store_incrementally:
            self._on_record(write.session, write.stretch.numbered_from(0), verified=False,
                            note="sent whole, the service stopped before it was verified")

    # --- writing stretches --------------------------------------------------------------------

    def _slots(self) -> Slots | None:
        d = self.watch.dialect
        if d is None or not (d.store_incrementally and d.partial_write):
            return None
        base = 1 if d.home_at_seq0 else 0  # two regions and home within the autopilot's mission size
        return Slots(base=base, region_items=min(self.settings.uplink.region_items,
                                                 (self.settings.limits.max_items - base) // 2))

    def _options(self, session: VehicleSession) -> MissionOptions:
        st, d = session.state, self.watch.dialect
        return MissionOptions(kind=d.name, home_alt_amsl_m=st.home_alt_amsl_m, home_lat_deg=st.home_lat_deg,
                              home_lon_deg=st.home_lon_deg, max_deviation_m=self.settings.uplink.chord_tolerance_m,
                              altitude_frame=self._altitude_frame(session), **over_ground(self.mission))

    def _altitude_frame(self, session: VehicleSession) -> str:
        """The settings' frame; terrain only for ArduPilot over a mission's terrain while it reports terrain data
        (TERRAIN_REPORT, the session state's `has_terrain_data`), else relative (PX4 refuses frames 10/11:
        mavlink_mission.cpp parse_mavlink_mission_item, MAV_MISSION_UNSUPPORTED_FRAME). Each change of
        frame and why is said once (STATUSTEXT, journal event)."""
        frame, why = self.settings.uplink.altitude_frame, ""
        if frame == "terrain":
            if self.mission.ground is None:
                frame, why = "relative", "the mission has no terrain"
            elif self.watch.dialect.name != "ardupilot":
                frame, why = "relative", f"{self.watch.dialect.name} refuses it"
            elif not session.state.has_terrain_data(session.clock(), TERRAIN_REPORT_MAX_AGE_S):
                frame, why = "relative", "the autopilot reports no terrain data here (TERRAIN_REPORT)"
        if (frame, why) != self._frame_said:
            self._frame_said = (frame, why)
            if why:
                log.warning("uplink.altitude_frame terrain: %s; altitudes above home instead", why)
                self.journal.say("no terrain frame: altitudes above home", "warning")
            elif frame == "terrain":
                self.journal.say("terrain frame: the autopilot follows its terrain data", "info")
            self.journal.event("altitude_frame", asked=self.settings.uplink.altitude_frame, used=frame, why=why)
        return frame

    def begin_upload(self, session: VehicleSession, doc: dict, path: np.ndarray) -> Outcome | None:
        """UPLOADING: the first stretch of a new plan, checked and written; None while it is written, else the refusal."""
        return self.begin_path(session, plan_from_dict(doc, source="plan"), path)

    def begin_path(self, session: VehicleSession, plan: PlanFile, path: np.ndarray) -> Outcome | None:
        """`begin_upload` of a dense path flown under `plan`'s geometry (a plan of its own, or a pass inserted)."""
        plan = dataclasses.replace(plan, poses_enu=path)
        tracked = Tracked(path)
        tracked.track(self.telemetry.history.latest(), self.telemetry.odometer.flown_m)
        return self._begin_write(session, "upload", tracked, plan, self._options(session), tracked.progress.index)

    def extension_due(self, session: VehicleSession) -> bool:
        """SEARCHING: the stretch being flown has less than `uplink.extend_at_m` left and the plan goes on."""
        a = self.active
        return (a is not None and a.stretch is not None and not a.stretch.final and not self.busy
                and session.clock() >= a.extend_at_s and a.left_on_stretch_m() < self.settings.uplink.extend_at_m)

    def begin_extension(self, session: VehicleSession) -> None:
        """The plan's next stretch, from the first waypoint still ahead of the aircraft."""
        a = self.active
        ahead = next((k for k in a.stretch.path_index if k is not None and k > a.progress.index), a.stretch.end_index)
        tracked = Tracked(a.poses_enu)
        tracked.progress.index, tracked._flown_at_update_m = a.progress.index, a._flown_at_update_m
        refused = self._begin_write(session, "extend", tracked, a.plan, a.options, ahead)
        if refused is not None:
            a.extend_at_s = session.clock() + EXTEND_RETRY_S

    def _begin_write(self, session: VehicleSession, kind: str, tracked: Tracked, plan: PlanFile,
                     options: MissionOptions, start_index: int) -> Outcome | None:
        uplink, d, slots = self.settings.uplink, self.watch.dialect, self._slots()
        max_items = slots.region_items if slots is not None else self.settings.limits.max_items - 1
        stretch = cut_stretch(plan, options, start_index, uplink.horizon_m, max_items)
        a = self.active
        partial = slots is not None and a is not None and a.region is not None
        region = 1 - a.region if partial else 0
        home = plan_to_items(plan, options)[:1] if d.home_at_seq0 else []
        sent = stretch.numbered_from(slots.start(region)) if partial else (
            slots.whole(home, stretch) if slots is not None else stretch.numbered_from(0))
        try:
            self._check_items(sent, session)
        except SafetyError as err:
            self.counters.upload_failures += 1
            log.error("mission refused by the safety checks: %s", err)
            self.journal.event("upload_refused", error=str(err))
            self.journal.say("plan refused by safety checks", "error")
            return self._failed()
        control = self.settings.control
        set_auto = control.may_retake_control if self.watch.operator_has_control else control.may_set_auto
        link = self.settings.link
        write = _Write(tracked, plan, options, stretch, [i.seq for i in sent], session=session)
        self._pending = write

        def sent_whole() -> None:
            write.sent_whole = True

        config = StretchConfig(timeouts=link.mission_timeouts.protocol(), command_timeouts=link.command_timeouts.protocol(),
                               set_auto=set_auto, loiter_during_transfer=uplink.loiter_during_transfer,
                               on_sent_whole=sent_whole)

        def choose(index: dict[int, int]) -> int:
            return first_ahead(index, write.tracked.poses_enu, self.telemetry.history.latest(),
                               write.tracked.progress.index)

        def procedure() -> Procedure:
            return write_stretch(session, stretch, model=d, slots=slots, known=a.known if partial else None,
                                 region=region, home=home, config=config, choose_current=choose,
                                 progress=lambda line: log.info("%s: %s", kind, line))

        self.jobs.run(kind, procedure, lambda stepper: self._written(session, kind, write, stepper))
        return None

    def _written(self, session: VehicleSession, kind: str, write: _Write, stepper: Stepper) -> Outcome:
        self._pending = None
        err = stepper.error
        if err is not None:
            return self._write_failed(session, kind, write, err)
        report: StretchReport = stepper.result
        st, d = session.state, self.watch.dialect
        old = self.active
        new = ActiveMission(write.tracked.poses_enu, report.known, report.flown, stretch=write.stretch,
                            region=report.region, plan=write.plan, options=write.options)
        new.progress.index, new._flown_at_update_m = write.tracked.progress.index, write.tracked._flown_at_update_m
        if old is not None:
            new.reverify_at_s = old.reverify_at_s
        if report.current_seq is None and old is not None and report.region is not None and not report.whole:
            old.known = report.known  # both stretches are held, verified; the old one may still be flown
            old.extend_at_s = session.clock() + EXTEND_RETRY_S
            self._unjumped = new
            self.journal.event("jump_unconfirmed", job=kind, region=report.region, notes=report.notes)
            return self._failed()
        self.active, self._unjumped = new, None
        self.counters.uploads += kind == "upload"
        self.counters.extensions += kind == "extend"
        self.last_mission_plan = self.journal.store.save_mission(
            report.flown, kind=d.name, home=(st.home_lat_deg, st.home_lon_deg, st.home_alt_amsl_m),
            cruise_speed_m_s=self.mission.vehicle.airspeed_m_s, verified=True)
        self.telemetry.odometer.counting = True
        self.journal.event("uploaded" if kind == "upload" else "extended", items=len(report.flown),
                           written=len(write.seqs), whole=report.whole, region=report.region,
                           current=report.current_seq, mode=report.mode,
                           stages_s={k: round(v, 3) for k, v in report.stage_s.items()}, notes=report.notes)
        return Outcome(Event.UPLOAD_VERIFIED, f"{len(report.flown)} items verified")

    def _write_failed(self, session: VehicleSession, kind: str, write: _Write, err: BaseException) -> Outcome:
        if not isinstance(err, (MissionTransferError, CommandError, LinkError)):
            raise err  # a bug in the procedure: the loop's failure handling takes it
        self.counters.upload_failures += 1
        holds = getattr(err, "vehicle_mission", None)
        stage = getattr(err, "stage", None)
        transfer_stage = stage if isinstance(err, MissionTransferError) else None
        if transfer_stage in ("ack", "verify", "set_current") and not self.watch.dialect.store_incrementally:
            # every item was sent: PX4 switches to the whole new stretch as its transfer completes
            # (mavlink_mission.cpp handle_mission_item_both -> update_active_mission), ACK heard or
            # not; only its read-back is missing: kept on record, not as verified
            how = "accepted, not read back" if stage != "ack" else "sent whole, no ACK heard"
            self._on_record(session, write.stretch.numbered_from(0), verified=False, note=f"{how}: {err}")
        verified = getattr(err, "verified", None)
        if verified is not None:  # read back and made current, AUTO not confirmed: on record as verified
            self._on_record(session, verified.flown, verified=True, note=f"verified; AUTO not confirmed: {err}")
        log.error("%s failed: %s", kind, err)
        self.journal.event("upload_failed", job=kind, stage=stage, error=str(err), vehicle_mission=getattr(holds, "value", None))
        if holds is VehicleMission.OLD and self.active is not None:
            self.active.forget(write.seqs)  # the region not flown may hold part of the write
            self.active.extend_at_s = session.clock() + EXTEND_RETRY_S
            if stage == "count" and getattr(err, "result", None) == "MAV_MISSION_ERROR":
                self.active.region = None  # the slots are not the vehicle's (indices beyond its count): whole next
            self.journal.say("upload failed: old mission kept", "warning")
        elif holds is VehicleMission.UNKNOWN or stage == "set_current":
            self.journal.say("UPLOAD FAILED: MISSION UNKNOWN", "error")
            self.mission_lost(session, f"upload failed: {err}")  # we no longer know what the vehicle flies
        else:
            self.journal.say("upload failed: old mission kept", "warning")
        return self._failed()

    def _on_record(self, session: VehicleSession, items: list, *, verified: bool, note: str) -> None:
        """A stretch the vehicle may fly, in the run store with why."""
        st = session.state
        self.journal.store.save_mission(items, kind=self.watch.dialect.name,
                                        home=(st.home_lat_deg, st.home_lon_deg, st.home_alt_amsl_m),
                                        cruise_speed_m_s=self.mission.vehicle.airspeed_m_s, verified=verified,
                                        note=note)

    def upload_outcome(self) -> Outcome | None:
        """UPLOADING: the upload's outcome once it is done."""
        return self.jobs.take("upload")

    def _failed(self) -> Outcome:
        if self.active is None:
            return Outcome(Event.UPLOAD_FAILED_RETRY, "retrying")
        return Outcome(Event.UPLOAD_FAILED_KEPT, "keeping the last verified mission")

    def _safety_limits(self, session: VehicleSession) -> SafetyLimits:
        return limits_for_mission(self.mission, band_agl_m=safety_band_m(self.settings, self.mission),
                                  margin_m=area_margin_m(self.settings, self.mission),
                                  max_items=self.settings.limits.max_items,
                                  home_alt_amsl_m=session.state.home_alt_amsl_m,
                                  skip_seq0=self.watch.dialect.home_at_seq0)

    def _check_items(self, items: list, session: VehicleSession) -> None:
        """The safety checks (SafetyError) and the autopilot's limits (SafetyError; warnings logged once).

        A transit into the area (the leading positional items outside its margin) may lie as
        far out as the aircraft is now plus two turn radii; everything after it as far as the margin.
        """
        limits = self._safety_limits(session)
        pose = self.telemetry.history.latest()
        turn_m = self.mission.vehicle.min_turn_radius_m
        reach_m = 0.0 if pose is None else outside_m(limits.polygon_en_m, (pose.east_m, pose.north_m)) + 2 * turn_m
        n = _transit_items(items, limits) if reach_m > limits.margin_m else 0
        unbounded = dataclasses.replace(limits, max_items=len(items))  # the count is checked once, on the whole
        found = violations(items[:n], dataclasses.replace(unbounded, margin_m=reach_m)) + violations(items[n:], unbounded)
        if len(items) > limits.max_items:
            found.insert(0, f"{len(items)} items exceed the autopilot's limit of {limits.max_items}")
        if found:
            raise SafetyError(found)
        enforce_flyable(self.watch.limits.check(items, self.watch.dialect, session.state.home_alt_amsl_m))

    # --- re-verification and a lost mission ---------------------------------------------------

    def begin_reverify(self, session: VehicleSession) -> None:
        """After a link loss or a restart: download the vehicle's mission (`reverify_result` once done)."""
        self.active.reverify_at_s = None
        timeouts = self.settings.link.mission_timeouts.protocol()
        self.jobs.run("reverify", lambda: download(session, timeouts=timeouts),
                  lambda stepper: self._reverified(session, stepper))

    def _reverified(self, session: VehicleSession, stepper: Stepper) -> bool:
        """True: the vehicle still holds our verified mission (or the download failed: tried again
        every REVERIFY_RETRY_S); False: it differs, and the mission is lost."""
        if self.active is None:
            return True  # lost meanwhile: nothing to compare
        err = stepper.error
        if err is not None:
            if not isinstance(err, (MissionTransferError, LinkError)):
                raise err
            log.warning("mission re-verification failed (trying again in %.0f s): %s", REVERIFY_RETRY_S, err)
            self.journal.event("reverify_failed", error=str(err))
            self.active.reverify_at_s = session.clock() + REVERIFY_RETRY_S
            return True
        held = stepper.result
        diffs = known_differences(self.active.known, held, kind=self.watch.dialect)
        if diffs:
            log.warning("the vehicle's mission differs from the verified one (%s); replanning", diffs[0])
            self.journal.event("reverify_differs", differences=diffs[:5])
            self.mission_lost(session, "mission changed on the vehicle")
            return False
        self.journal.event("reverified", items=len(held))
        self.journal.say("mission re-verified")
        return True

    def reverify_result(self) -> bool | None:
        return self.jobs.take("reverify")

    def reverify_due(self, session: VehicleSession) -> bool:
        at = self.active.reverify_at_s
        return at is not None and session.clock() >= at and not session.link_lost() and not self.busy

    def mission_lost(self, session: VehicleSession, why: str) -> None:
        """The vehicle no longer holds a mission we verified: it must not fly it in AUTO.

        In AUTO (and with `control.may_set_auto`, the operator not in control) the vehicle is
        switched to the end action's mode (LOITER or RTL) until a verified upload sets AUTO again;
        without `may_set_auto` the service only reports it.
        """
        self.active = None
        if not self.watch.in_auto(session) or self.watch.operator_has_control:
            return  # not flying a mission on its own: nothing to stop
        if not self.settings.control.may_set_auto:
            log.error("the vehicle flies an unknown mission in AUTO (%s); may_set_auto is false: only reporting", why)
            self.journal.event("mission_unknown_in_auto", why=why, commanded=None)
            self.journal.say("AUTO ON UNKNOWN MISSION: pilot action", "error")
            return
        mode = self.watch.dialect.end_action_mode(self.settings.control.end_action)
        timeouts = self.settings.link.command_timeouts.protocol()

        def done(stepper: Stepper) -> None:
            if stepper.error is not None:
                log.error("could not switch the vehicle to %s over an unknown mission: %s", mode.name, stepper.error)
                self.journal.event("safe_mode_failed", mode=mode.name, why=why, error=str(stepper.error))
                return
            self.counters.safe_mode_switches += 1
            log.warning("the vehicle's mission is unknown (%s): switched to %s until a verified upload", why, mode.name)
            self.journal.event("safe_mode", mode=mode.name, why=why)
            self.journal.say(f"mission unknown: {mode.name}, retrying", "warning")

        self.jobs.run("mode", lambda: set_mode(session, mode, timeouts), done)

    def end_action(self, session: VehicleSession) -> bool:
        """FINISHING: RTL, or LOITER unless the vehicle already circles the mission's final loiter (never
        over the operator); begun on the first call, True once it was commanded (or needed none)."""
        if "end" in self.jobs.results:
            return bool(self.jobs.results["end"])
        if self.jobs.running("end"):
            return False
        self.cancel()  # a write still under way goes into the region not flown: safe to abandon
        action = self.settings.control.end_action
        flown = self.active is not None and self.active.flown
        if self.watch.operator_has_control or self.watch.dialect is None or not (
                action == "rtl" or (self.watch.in_auto(session) and not flown)):
            self.jobs.results["end"] = True
            return True
        mode, timeouts = self.watch.dialect.end_action_mode(action), self.settings.link.command_timeouts.protocol()

        def done(stepper: Stepper) -> bool:
            if stepper.error is not None:
                log.error("%s failed: %s", mode.name, stepper.error)
                self.journal.event("end_action_failed", error=str(stepper.error))
            return True

        self.jobs.run("end", lambda: _command(session, mode, timeouts), done)
        return False


def _command(session: VehicleSession, mode, timeouts) -> Procedure[None]:
    """DO_SET_MODE, acknowledged (no HEARTBEAT confirmation: the end action is sent once, best effort)."""
    txn = yield session.transaction(MavCmd.DO_SET_MODE, mode.params, timeouts=timeouts)
    if txn.error is not None:
        raise txn.error


def first_ahead(index: dict[int, int], poses_enu: np.ndarray, pose, progress_index: int) -> int:
    """The seq of the first waypoint the aircraft has not passed, by ArduPlane's rule for reaching one
    (Plane::verify_nav_wp: past the line through it square to the leg), among those not behind its
    progress along the path; the last waypoint if it passed them all. `index`: seq -> path index."""
    for seq, k in sorted(index.items()):
        if k < progress_index - 1:
            continue
        if pose is None:
            return seq
        e, n, _, yaw = poses_enu[k]
        if (e - pose.east_m) * np.cos(yaw) + (n - pose.north_m) * np.sin(yaw) > 0.0:
            return seq
    return max(index)


def _transit_items(items: list, limits: SafetyLimits) -> int:
    """How many leading items come before the first positional item within the area's margin."""
    for k, item in enumerate(items):
        if item.command in NAV_COMMANDS and not (limits.skip_seq0 and item.seq == 0):
            e, n, _ = limits.origin.to_enu(item.lat_deg, item.lon_deg, limits.origin.alt_amsl_m)
            if outside_m(limits.polygon_en_m, (float(e), float(n))) <= limits.margin_m:
                return k
    return len(items)
