"""The ``--mission`` / ``--settings`` arguments of ``mission`` and ``upload``, resolved into the operator's limits.

``resolve(plan, args)`` returns the plan with the mission file's values (autopilot/operator_files.py)
and the safety limits: the mission's, tightened by the settings' ``limits`` (the same as serve
applies) when ``--settings`` is given, and by the command-line margin and item count (which can
only tighten them).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tigris_companion.autopilot.operator_files import OperatorLimits, load_plan_mission, with_mission_values
from tigris_companion.autopilot.plan_file import PlanFile
from tigris_companion.service.settings import area_margin_m, check_against_mission, load_settings, safety_band_m


def add_operator_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("operator files (the source of the safety limits)")
    g.add_argument("--mission", type=Path, metavar="FILE",
                   help="the mission file the plan was made from (default: the one recorded in the plan); "
                        "it must hash to the plan's mission_sha256")
    g.add_argument("--settings", type=Path, metavar="FILE",
                   help="serve's settings file: its limits (altitude band, area margin, item count) apply too")


def resolve(plan: PlanFile, args: argparse.Namespace) -> OperatorLimits:
    """The operator's limits for ``plan`` from ``args.mission`` / ``args.settings`` / ``args.margin_m`` / ``args.max_items``."""
    mission, path = load_plan_mission(plan, args.mission)
    band = (mission.vehicle.altitude_agl_m.min_m, mission.vehicle.altitude_agl_m.max_m)
    margin = mission.area.margin_m
    max_items = args.max_items
    if args.settings is not None:
        settings = load_settings(args.settings)
        check_against_mission(settings, mission, str(args.settings))
        band, margin = safety_band_m(settings, mission), area_margin_m(settings, mission)
        max_items = min(max_items, settings.limits.max_items)
    return OperatorLimits(plan=with_mission_values(plan, mission), mission=mission, mission_path=path,
                          band_agl_m=band, margin_m=margin if args.margin_m is None else min(margin, args.margin_m),
                          max_items=max_items)
