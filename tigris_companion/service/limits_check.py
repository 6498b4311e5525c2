"""The autopilot's limits against the mission: read once the vehicle is known, re-read while they refuse it."""

from __future__ import annotations

import logging
from collections.abc import Callable

from tigris_companion.autopilot.dialect import Dialect
from tigris_companion.autopilot.errors import LinkError
from tigris_companion.autopilot.limits import (AutopilotLimits, Flyability, ReturnClearance, check_flyable,
                                               reading_limits)
from tigris_companion.autopilot.param_protocol import ParamTimeouts
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.config import Mission
from tigris_companion.service.journal import Journal
from tigris_companion.service.vehicle_jobs import VehicleJobs

log = logging.getLogger("tigris_companion.service")

LIMITS_RECHECK_S = 30.0  # a mission the autopilot's limits refuse is checked again this often
LIMITS_RETRY_S = 5.0  # a reading the link cut is tried again after this long
PARAM_TIMEOUTS = ParamTimeouts(timeout_s=1.0, retries=3)  # PARAM_REQUEST_READ resends at vehicle_known


class LimitsCheck:
    """`allows(session, dialect)`: once the limits allow the mission, never read again; `check(items)` per upload.

    The reading is a job of the service's vehicle exchanges (service/vehicle_jobs.py), stepped by its loop.
    """

    def __init__(self, mission: Mission, journal: Journal, clock: Callable[[], float], jobs: VehicleJobs):
        self.mission = mission
        self.journal = journal
        self.clock = clock
        self.jobs = jobs
        self.limits: AutopilotLimits | None = None  # the last reading
        self._check_at_s = 0.0  # when to read (again)
        self._flyable = False
        self._warned: set[str] = set()  # warnings already logged once

    def allows(self, session: VehicleSession, dialect: Dialect) -> bool:
        """Read the autopilot's limits; False while they are read, or refuse the mission (read again every
        LIMITS_RECHECK_S). An operator may change the parameter, or the mission file and restart.
        """
        now = self.clock()
        if self._flyable or now < self._check_at_s or self.jobs.running("limits"):
            return self._flyable
        got = self.jobs.take("limits")
        if got is None:
            self.jobs.run("limits", lambda: reading_limits(session, dialect.name, PARAM_TIMEOUTS),
                          lambda stepper: stepper.error if stepper.error is not None else stepper.result)
            return False
        if isinstance(got, LinkError):
            log.warning("reading the autopilot's limits failed (trying again in %.0f s): %s", LIMITS_RETRY_S, got)
            self._check_at_s = now + LIMITS_RETRY_S
            return False
        if isinstance(got, BaseException):
            raise got
        self._check_at_s = now + LIMITS_RECHECK_S
        limits = got
        self.limits = limits
        self.journal.store.save_autopilot_limits(limits.to_json())
        self.journal.event("autopilot_limits", **limits.to_json())
        result = self._check(limits, home_alt_amsl_m=session.state.home_alt_amsl_m)
        if result.refusals:
            for refusal in result.refusals:
                log.error("mission refused by the autopilot's limits (checking again in %.0f s): %s",
                          LIMITS_RECHECK_S, refusal)
            self.journal.event("mission_not_flyable", refusals=result.refusals)
            self.journal.say("MISSION NOT FLYABLE: see the log", "error")
            return False
        self._flyable = True
        return True

    def check(self, items: list, dialect: Dialect, home_alt_amsl_m: float | None = None) -> Flyability:
        """The items against the limits read (the documented defaults if none were); warnings logged once."""
        return self._check(self.limits or AutopilotLimits.from_params(dialect.name, {}), items, home_alt_amsl_m)

    def _check(self, limits: AutopilotLimits, items: list = (), home_alt_amsl_m: float | None = None) -> Flyability:
        v = self.mission.vehicle
        result = check_flyable(limits, turn_radius_m=v.min_turn_radius_m, airspeed_m_s=v.airspeed_m_s, items=items,
                               rtl=ReturnClearance.of(self.mission, home_alt_amsl_m))
        for text in result.warnings:
            if text not in self._warned:
                self._warned.add(text)
                log.warning("autopilot limits: %s", text)
                self.journal.event("autopilot_warning", warning=text)
        return result
