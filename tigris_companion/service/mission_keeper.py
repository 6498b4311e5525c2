"""Keeping the mission: upload and verify, re-verify after a link loss, and no AUTO over a mission we do not know.

An upload's result is an `Outcome` (verified, or failed with or without a verified mission
still on the vehicle); the supervisor makes the transition.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tigris_companion.autopilot.errors import CommandError, LinkError, MissionTransferError, SafetyError, VehicleMission
from tigris_companion.autopilot.limits import enforce_flyable
from tigris_companion.autopilot.mavlink_ids import NAV_COMMANDS, MavCmd
from tigris_companion.autopilot.mission_compare import differences
from tigris_companion.autopilot.mission_items import MissionOptions, plan_to_items
from tigris_companion.autopilot.mission_upload import UploadConfig, download_mission, upload_mission
from tigris_companion.autopilot.plan_file import plan_from_dict
from tigris_companion.autopilot.safety import SafetyLimits, limits_for_mission, violations
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.config import Mission
from tigris_companion.service.journal import Journal
from tigris_companion.service.replan import SEARCH_WINDOW_M, PathProgress, poses_along_items
from tigris_companion.service.run_store import Restored
from tigris_companion.service.settings import Settings, area_margin_m, safety_band_m
from tigris_companion.service.states import Counters
from tigris_companion.service.telemetry import Telemetry
from tigris_companion.service.transit import outside_m
from tigris_companion.service.transitions import Event, Outcome
from tigris_companion.service.vehicle_watch import VehicleWatch

log = logging.getLogger("tigris_companion.service")

REVERIFY_RETRY_S = 5.0  # a failed re-verification is tried again after this long
UPLOAD_EVENTS = (Event.UPLOAD_VERIFIED, Event.UPLOAD_FAILED_RETRY, Event.UPLOAD_FAILED_KEPT)  # `MissionKeeper.upload`
PROGRESS_SLACK_M = 80.0  # progress may run this far ahead of the distance flown (cross-track, chords)


@dataclass
class ActiveMission:
    """The mission the vehicle holds and we verified: its items, the dense path they follow, and when to re-verify."""

    items: list
    poses_enu: np.ndarray
    reverify_at_s: float | None = None  # a failed re-verification is tried again then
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

    @property
    def flown(self) -> bool:
        return self.progress.remaining_m() < 1.0


class MissionKeeper:
    """`active` is the verified mission on the vehicle (None: none, or one we no longer know)."""

    def __init__(self, settings: Settings, mission: Mission, journal: Journal, counters: Counters,
                 telemetry: Telemetry, watch: VehicleWatch):
        self.settings = settings
        self.mission = mission
        self.journal = journal
        self.counters = counters
        self.telemetry = telemetry
        self.watch = watch
        self.active: ActiveMission | None = None
        self.last_mission_plan: Path | None = None  # the verified mission as a QGC .plan

    def restore(self, restored: Restored) -> None:
        """The verified mission of an interrupted run, tracked along its waypoints (re-verified once the vehicle is known)."""
        if restored.verified_mission is not None:
            items = restored.verified_mission
            self.active = ActiveMission(items, poses_along_items(items, self.mission.origin.geo()))
            self.last_mission_plan = restored.verified_mission_file
            self.telemetry.odometer.counting = True

    # --- upload -------------------------------------------------------------------------------

    def upload(self, session: VehicleSession, doc: dict, path: np.ndarray) -> Outcome:
        """UPLOADING: items, the checks, the upload with verification.

        UPLOAD_VERIFIED; or UPLOAD_FAILED_KEPT while a verified mission is still `active`, else
        UPLOAD_FAILED_RETRY.
        """
        st, d = session.state, self.watch.dialect
        plan_file = dataclasses.replace(plan_from_dict(doc, source="plan"), poses_enu=path)
        options = MissionOptions(kind=d.name, home_alt_amsl_m=st.home_alt_amsl_m, home_lat_deg=st.home_lat_deg,
                                 home_lon_deg=st.home_lon_deg)
        control, link = self.settings.control, self.settings.link
        try:
            items = plan_to_items(plan_file, options)
            self._check_items(items, session)
            operator = self.watch.operator_has_control
            config = UploadConfig(timeouts=link.mission_timeouts.protocol(),
                                  command_timeouts=link.command_timeouts.protocol(), set_current=d.first_new_item,
                                  set_auto=control.may_retake_control if operator else control.may_set_auto,
                                  timeout_s=link.upload_timeout_s)
            report = upload_mission(session, items, kind=d, config=config,
                                    progress=lambda line: log.info("upload: %s", line))
        except SafetyError as err:
            self.counters.upload_failures += 1
            log.error("mission refused by the safety checks: %s", err)
            self.journal.event("upload_refused", error=str(err))
            self.journal.say("plan refused by safety checks", "error")
            return self._failed()
        except (MissionTransferError, CommandError, LinkError) as err:
            self.counters.upload_failures += 1
            holds = getattr(err, "vehicle_mission", None)
            log.error("upload failed: %s", err)
            self.journal.event("upload_failed", error=str(err), vehicle_mission=getattr(holds, "value", None))
            if holds is VehicleMission.UNKNOWN:
                self.journal.say("UPLOAD FAILED: MISSION UNKNOWN", "error")
                self.mission_lost(session, f"upload failed: {err}")  # we no longer know what the vehicle flies
            else:
                self.journal.say("upload failed: old mission kept", "warning")
            return self._failed()
        self.counters.uploads += 1
        self.active = ActiveMission(items, path)
        self.last_mission_plan = self.journal.store.save_mission(
            items, kind=d.name, home=(st.home_lat_deg, st.home_lon_deg, st.home_alt_amsl_m),
            cruise_speed_m_s=self.mission.vehicle.airspeed_m_s, verified=report.verified)
        self.telemetry.odometer.counting = True
        self.journal.event("uploaded", items=len(items), verified=report.verified, mode=report.mode,
                           stages_s=report.stage_s, notes=report.notes)
        return Outcome(Event.UPLOAD_VERIFIED, f"{len(items)} items verified")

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
        enforce_flyable(self.watch.limits.check(items, self.watch.dialect))

    # --- re-verification and a lost mission ---------------------------------------------------

    def reverify(self, session: VehicleSession) -> bool:
        """After a link loss or a restart: does the vehicle still hold our verified mission? False if it differs.

        A failed download is tried again every REVERIFY_RETRY_S until it answers.
        """
        self.active.reverify_at_s = None
        link = self.settings.link
        try:
            held = download_mission(session, timeouts=link.mission_timeouts.protocol(), timeout_s=link.upload_timeout_s)
        except (MissionTransferError, LinkError) as err:
            log.warning("mission re-verification failed (trying again in %.0f s): %s", REVERIFY_RETRY_S, err)
            self.journal.event("reverify_failed", error=str(err))
            self.active.reverify_at_s = session.clock() + REVERIFY_RETRY_S
            return True
        diffs = differences(self.active.items, held, kind=self.watch.dialect)
        if diffs:
            log.warning("the vehicle's mission differs from the verified one (%s); replanning", diffs[0])
            self.journal.event("reverify_differs", differences=diffs[:5])
            self.mission_lost(session, "mission changed on the vehicle")
            return False
        self.journal.event("reverified", items=len(held))
        self.journal.say("mission re-verified")
        return True

    def reverify_due(self, session: VehicleSession) -> bool:
        at = self.active.reverify_at_s
        return at is not None and session.clock() >= at and not session.link_lost()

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
        try:
            session.command(MavCmd.DO_SET_MODE, mode.params, timeouts=self.settings.link.command_timeouts.protocol(),
                            confirm=lambda m: m.name == "HEARTBEAT" and int(m["custom_mode"]) == mode.custom_mode)
        except (CommandError, LinkError) as err:
            log.error("could not switch the vehicle to %s over an unknown mission: %s", mode.name, err)
            self.journal.event("safe_mode_failed", mode=mode.name, why=why, error=str(err))
            return
        self.counters.safe_mode_switches += 1
        log.warning("the vehicle's mission is unknown (%s): switched to %s until a verified upload", why, mode.name)
        self.journal.event("safe_mode", mode=mode.name, why=why)
        self.journal.say(f"mission unknown: {mode.name}, retrying", "warning")

    def end_action(self, session: VehicleSession) -> None:
        """RTL, or LOITER unless the vehicle already circles the mission's final loiter (never over the operator)."""
        action = self.settings.control.end_action
        flown = self.active is not None and self.active.flown
        if self.watch.operator_has_control or self.watch.dialect is None:
            return
        if not (action == "rtl" or (self.watch.in_auto(session) and not flown)):
            return
        mode = self.watch.dialect.end_action_mode(action)
        try:
            session.command(MavCmd.DO_SET_MODE, mode.params, timeouts=self.settings.link.command_timeouts.protocol())
        except (CommandError, LinkError) as err:
            log.error("%s failed: %s", mode.name, err)
            self.journal.event("end_action_failed", error=str(err))


def _transit_items(items: list, limits: SafetyLimits) -> int:
    """How many leading items come before the first positional item within the area's margin."""
    for k, item in enumerate(items):
        if item.command in NAV_COMMANDS and not (limits.skip_seq0 and item.seq == 0):
            e, n, _ = limits.origin.to_enu(item.lat_deg, item.lon_deg, limits.origin.alt_amsl_m)
            if outside_m(limits.polygon_en_m, (float(e), float(n))) <= limits.margin_m:
                return k
    return len(items)
