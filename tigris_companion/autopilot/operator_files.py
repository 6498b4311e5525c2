"""The operator's files behind ``mission`` and ``upload``: their safety limits never come from the plan alone.

plan.json records the mission file it was made from (``mission_file``) and the SHA-256 of that
file (``mission_sha256``). ``load_plan_mission(plan, explicit)`` loads the mission file (the
explicit path, else the recorded path, tried as written and then beside the plan) and refuses,
with ``MissionFileError``, a plan without a hash or a file whose hash differs;
``with_mission_values`` puts the mission's origin, area, altitude band, airspeed and turn radius
in place of the plan's own copies. ``OperatorLimits`` holds the result and gives the safety
limits. The command line (``--mission``, ``--settings``) is commands/operator_args.py.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from tigris_companion.autopilot.dialect import dialect
from tigris_companion.autopilot.plan_file import PlanFile
from tigris_companion.autopilot.safety import SafetyLimits, limits_for_mission
from tigris_companion.config import Mission, load_mission
from tigris_companion.errors import ExitCode, TigrisError


class MissionFileError(TigrisError):
    """The mission file a plan was made from cannot be found or is not the one the plan was made from."""

    exit_code = ExitCode.SAFETY

    def __init__(self, plan_source: str, reason: str):
        self.reason = reason
        super().__init__(f"{plan_source}: refused, nothing sent: {reason}")


@dataclass(frozen=True)
class OperatorLimits:
    plan: PlanFile  # with the mission's origin, area, band, airspeed and turn radius
    mission: Mission
    mission_path: Path
    band_agl_m: tuple[float, float]
    margin_m: float
    max_items: int

    def safety_limits(self, kind: str, home_alt_amsl_m: float | None = None) -> SafetyLimits:
        return limits_for_mission(self.mission, band_agl_m=self.band_agl_m, margin_m=self.margin_m,
                                  max_items=self.max_items, home_alt_amsl_m=home_alt_amsl_m,
                                  skip_seq0=dialect(kind).home_at_seq0)


def _candidates(plan: PlanFile, explicit: Path | None) -> list[Path]:
    if explicit is not None:
        return [explicit]
    if plan.mission_file is None:
        return []
    recorded = Path(plan.mission_file)
    return [recorded] if recorded.is_absolute() else [recorded, Path(plan.source).parent / recorded]


def load_plan_mission(plan: PlanFile, explicit: Path | None) -> tuple[Mission, Path]:
    """The mission file the plan was made from, checked by its SHA-256; MissionFileError otherwise."""
    if plan.mission_sha256 is None:
        raise MissionFileError(plan.source, "the plan records no mission_sha256, so the mission file it was made "
                                            "from cannot be checked; make the plan again with `tigris-companion plan`")
    candidates = _candidates(plan, explicit)
    found = [p for p in candidates if p.is_file()]
    if not found:
        where = ", ".join(str(p) for p in candidates) or "no path recorded in the plan"
        raise MissionFileError(plan.source, f"mission file not found ({where}); pass --mission FILE")
    mission = load_mission(found[0])  # a ConfigError if it does not validate
    if mission.source_sha256 != plan.mission_sha256:
        raise MissionFileError(plan.source, f"{found[0]} is not the mission file the plan was made from "
                                            f"(SHA-256 {mission.source_sha256[:12]}..., the plan records "
                                            f"{plan.mission_sha256[:12]}...); make the plan again or pass the right --mission")
    return mission, found[0]


def with_mission_values(plan: PlanFile, mission: Mission) -> PlanFile:
    """``plan`` with every limit-bearing field replaced by the mission file's value."""
    band = mission.vehicle.altitude_agl_m
    return dataclasses.replace(
        plan, origin=mission.origin.geo(), polygon_en_m=mission.area_en_m, airspeed_m_s=mission.vehicle.airspeed_m_s,
        min_turn_radius_m=mission.vehicle.min_turn_radius_m, alt_min_agl_m=band.min_m, alt_max_agl_m=band.max_m,
    )
