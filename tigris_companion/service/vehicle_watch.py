"""Watching the vehicle: who it is, the link, who holds it (the service or the operator), its limits, the wind."""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

from tigris_companion.autopilot.dialect import DIALECTS, Dialect, dialect
from tigris_companion.autopilot.errors import LinkError
from tigris_companion.autopilot.mavlink_ids import MavCmd, MsgId
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.autopilot.wind import Wind, WindRule
from tigris_companion.config import Mission
from tigris_companion.service.journal import Journal
from tigris_companion.service.limits_check import LimitsCheck
from tigris_companion.service.settings import LinkSettings
from tigris_companion.service.states import Counters
from tigris_companion.service.vehicle_jobs import VehicleJobs

log = logging.getLogger("tigris_companion.service")

HOME_REQUEST_PERIOD_S = 2.0  # ask for HOME_POSITION this often until it arrives
TERRAIN_REPORT_HZ = 0.5  # with uplink.altitude_frame terrain, ArduPilot's TERRAIN_REPORT
WIND_HZ = 1.0  # ArduPilot's WIND, PX4's WIND_COV


class VehicleWatch:
    """The vehicle's dialect (forced by `link.autopilot` or from its HEARTBEAT), link edges, operator control."""

    def __init__(self, link: LinkSettings, mission: Mission, journal: Journal, counters: Counters,
                 clock: Callable[[], float], jobs: VehicleJobs, terrain_reports: bool = False):
        """`terrain_reports`: ask ArduPilot for TERRAIN_REPORT (the terrain frame needs its terrain data)."""
        self.settings = link
        self.terrain_reports = terrain_reports
        self.journal = journal
        self.counters = counters
        self.clock = clock
        self.dialect: Dialect | None = None if link.autopilot == "auto" else dialect(link.autopilot)
        self.limits = LimitsCheck(mission, journal, clock, jobs)  # the autopilot's limits, read once it is known
        forecast = None if mission.wind is None else Wind.from_direction(mission.wind.from_deg, mission.wind.speed_m_s,
                                                                         "forecast")
        self.wind_rule = WindRule(mission.vehicle.airspeed_m_s, forecast)
        self.operator_has_control = False
        self.streams_how: str | None = None  # how the telemetry streams were asked for, once they were
        self._link_was_lost = False
        self._next_home_request_s = 0.0

    def link_back(self, session: VehicleSession) -> bool:
        """Count a link loss once; True on the pass the link comes back."""
        lost = session.link_lost()
        back = self._link_was_lost and not lost
        if lost and not self._link_was_lost:
            self.counters.link_losses += 1
            log.warning("link lost: nothing heard for %.1f s", self.settings.link_timeout_s)
            self.journal.event("link_lost")
        elif back:
            log.info("link back")
            self.journal.event("link_restored")
        self._link_was_lost = lost
        return back

    def in_auto(self, session: VehicleSession) -> bool:
        """The vehicle flies its mission on its own (AUTO, by its last HEARTBEAT)."""
        custom_mode = session.state.custom_mode
        return self.dialect is not None and custom_mode is not None and custom_mode == self.dialect.auto_mode.custom_mode

    def operator_released(self, session: VehicleSession, *, in_search: bool, verified: bool) -> bool:
        """During the search AUTO and the mode the service last commanded are the service's, any other is the
        operator's; True when AUTO comes back.

        No grace is needed after the service's own switch to AUTO: an upload that sets AUTO returns
        only once a HEARTBEAT shows AUTO, and heartbeats come in order, so a later one showing
        another mode is a later switch. The loiter the service holds for a transfer (MAVSDK-built
        vehicles; the first ArduPilot upload) is its own, and stays its own when the transfer
        fails: the next verified upload sets AUTO again. The service's RTL comes after the search.
        Until the vehicle holds a mission the service `verified`, its mode is not ours to read.
        """
        st = session.state
        if st.custom_mode is None or self.dialect is None or not verified:
            return False
        if self.in_auto(session):
            if self.operator_has_control:
                self.operator_has_control = False
                self.journal.event("operator_released", mode=st.mode)
                self.journal.say("AUTO again: resuming")
                return True
        elif not self.operator_has_control and in_search and st.custom_mode != session.commanded_custom_mode:
            self.operator_has_control = True
            self.counters.operator_takeovers += 1
            log.warning("operator switched to %s: no more commands or uploads until AUTO", st.mode)
            self.journal.event("operator_took_control", mode=st.mode)
            self.journal.say(f"operator in {st.mode}: standing by", "warning")
        return False

    def known(self, session: VehicleSession, has_pose: bool) -> bool:
        """Wait for the vehicle's kind, position and home; ask for the streams and for home. True once known."""
        st = session.state
        if st.kind is None:
            return False
        if self.dialect is None:
            if st.kind not in DIALECTS:
                log.error("unsupported autopilot kind %s", st.kind)
                return False
            self.dialect = DIALECTS[st.kind]
        if self.streams_how is None:
            try:
                self.streams_how = session.request_streams(self._stream_rates(st.kind), self._optional_rates(st.kind))
            except LinkError as err:
                log.warning("stream request failed: %s", err)
                return False
        if st.home_alt_amsl_m is None:
            now = self.clock()
            if now >= self._next_home_request_s:
                self._next_home_request_s = now + HOME_REQUEST_PERIOD_S
                session.link.send("COMMAND_LONG", target_system=session.target_system,
                                  target_component=session.target_component, command=int(MavCmd.REQUEST_MESSAGE),
                                  param1=float(MsgId.HOME_POSITION))
            return False
        return st.lat_deg is not None and has_pose

    def _stream_rates(self, kind: str | None) -> dict[int, float]:
        hz = self.settings.telemetry_rate_hz
        rates = {MsgId.GLOBAL_POSITION_INT: hz, MsgId.ATTITUDE: hz, MsgId.SYSTEM_TIME: 1.0, MsgId.VFR_HUD: 2.0,
                 MsgId.MISSION_CURRENT: 1.0, MsgId.HOME_POSITION: 0.2}
        if self.terrain_reports and kind == "ardupilot":
            rates[MsgId.TERRAIN_REPORT] = TERRAIN_REPORT_HZ  # whether it has terrain data (MissionKeeper)
        return rates

    @staticmethod
    def _optional_rates(kind: str | None) -> dict[int, float]:
        """What a vehicle may not stream, asked for without waiting: the wind estimate (autopilot/wind.py)."""
        return {MsgId.WIND if kind == "ardupilot" else MsgId.WIND_COV: WIND_HZ}

    def wind(self, session: VehicleSession) -> Wind:
        """The wind to plan with now (autopilot/wind.py's rule), announced (STATUSTEXT, journal) when its reason changes."""
        st = session.state
        wind, said = self.wind_rule.choose(st.wind, st.updated_s.get("wind", -math.inf), self.clock())
        if said is not None:
            log.info("%s", said)
            self.journal.say(said, "info" if wind.source in ("WIND", "WIND_COV") else "warning")
            self.journal.event("wind", source=wind.source, north_m_s=round(wind.north_m_s, 2),
                               east_m_s=round(wind.east_m_s, 2), why=said)
        return wind
