"""`tigris-companion mission`: turn plan.json into mission items and export them for QGC / Mission Planner."""

from __future__ import annotations

import argparse
from pathlib import Path

from tigris_companion.autopilot import safety
from tigris_companion.autopilot.dialect import DIALECTS, dialect
from tigris_companion.autopilot.export import qgc_plan_text, wpl_text
from tigris_companion.autopilot.mavlink_ids import MavCmd
from tigris_companion.autopilot.mission_items import plan_to_items
from tigris_companion.autopilot.plan_file import load_plan
from tigris_companion.commands.operator_args import add_operator_arguments, resolve
from tigris_companion.commands.vehicle_args import add_mission_arguments, mission_options
from tigris_companion.errors import ExitCode, TigrisError

HELP = "turn plan.json into MAVLink mission items; write a QGC .plan or a QGC WPL 110 .waypoints file"

FORMATS = {".plan": "qgc-plan", ".waypoints": "wpl", ".txt": "wpl"}


class OutputFormatError(TigrisError):
    exit_code = ExitCode.USAGE

    def __init__(self, path: Path):
        super().__init__(f"{path}: cannot tell the format from the extension; use .plan (QGroundControl) "
                         f"or .waypoints / .txt (QGC WPL 110)")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("plan", type=Path, help="plan.json written by `tigris-companion plan`")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE",
                        help="mission.plan (QGroundControl) or mission.waypoints (QGC WPL 110, Mission Planner)")
    parser.add_argument("--autopilot", choices=tuple(DIALECTS), default="ardupilot",
                        help="item layout: ArduPilot has a home placeholder at seq 0, PX4 does not (default ardupilot)")
    add_mission_arguments(parser)
    add_operator_arguments(parser)


def run(args: argparse.Namespace) -> int:
    fmt = FORMATS.get(args.out.suffix.lower())
    if fmt is None:
        raise OutputFormatError(args.out)
    operator = resolve(load_plan(args.plan), args)
    plan = operator.plan
    items = plan_to_items(plan, mission_options(args, args.autopilot, operator.mission))
    safety.enforce(items, operator.safety_limits(args.autopilot))
    home = (plan.origin.lat_deg, plan.origin.lon_deg, plan.origin.alt_amsl_m)
    if fmt == "qgc-plan":
        text = qgc_plan_text(items, kind=args.autopilot, home=home, cruise_speed_m_s=plan.airspeed_m_s)
    else:
        text = wpl_text(items, kind=args.autopilot, home=home)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text, encoding="utf-8")
    waypoints = sum(1 for i in dialect(args.autopilot).flown(items) if i.command == MavCmd.NAV_WAYPOINT)
    print(f"{len(items)} items ({waypoints} waypoints from {len(plan.poses_enu)} poses, "
          f"chord deviation <= {args.max_deviation_m:g} m), safety checks passed")
    print(f"wrote {args.out} ({'QGroundControl plan' if fmt == 'qgc-plan' else 'QGC WPL 110'})")
    return 0
