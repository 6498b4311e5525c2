"""The service settings for flying the local SITL (the demo, lock-step flights), built as objects.

The same choices as deploy/companion-sitl.yaml: ArduPilot on the link, replans at most every
20 s, the vehicle put in AUTO, a loiter at the end.
"""

from __future__ import annotations

from pathlib import Path

from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.planners import parse_arm
from tigris_companion.service.settings import (ControlSettings, LinkSettings, ObservationSettings, ReplanSettings,
                                               Settings)


def sitl_settings(arm: str, limit: PlanningLimit, replan_period_s: float, mission_file: str, mavlink_url: str,
                  observations_url: str, data_dir: Path, reuse_tree: bool = True) -> Settings:
    """Settings flying `arm` (planners.parse_arm: a planned-once arm gets `replanning.replan` false)."""
    a = parse_arm(arm)  # the objective and the terrain are the mission's (planners.arm_mission)
    planner, replan = a.planner, a.replans
    triggers = {"period_s": replan_period_s} if replan else {}
    return Settings(
        link=LinkSettings(url=mavlink_url, autopilot="ardupilot", link_timeout_s=5.0),
        mission_file=mission_file,
        data_dir=str(data_dir.resolve()),
        observations=ObservationSettings(url=observations_url),
        replanning=ReplanSettings(planner=planner, replan=replan, **triggers, min_interval_s=20.0,
                                  planning_time_s=limit.time_s, planning_iterations=limit.iterations,
                                  upload_time_s=2.0, reuse_tree=reuse_tree, wind="estimate" if a.wind else "calm"),
        control=ControlSettings(may_set_auto=True, end_action="loiter"),
    )
