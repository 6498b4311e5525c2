"""`tigris-companion upload`: upload plan.json as a mission, verify it, make it current, optionally fly AUTO."""

from __future__ import annotations

import argparse
from pathlib import Path

from tigris_companion.argtypes import positive
from tigris_companion.autopilot import safety
from tigris_companion.autopilot.dialect import ARDUPILOT, DIALECTS
from tigris_companion.autopilot.limits import ReturnClearance, check_flyable, enforce_flyable, read_limits
from tigris_companion.autopilot.mission_items import first_new_item, plan_to_items
from tigris_companion.autopilot.mission_upload import UploadConfig, upload_mission
from tigris_companion.autopilot.plan_file import load_plan
from tigris_companion.commands.operator_args import add_operator_arguments, resolve
from tigris_companion.commands.vehicle_args import (
    add_link_arguments,
    add_mission_arguments,
    add_protocol_arguments,
    mission_options,
    open_session,
    protocol_timeouts,
)
from tigris_companion.errors import ExitCode, TigrisError

HELP = "upload plan.json to the autopilot (MAVLink mission protocol), verify it by download, set it current"


class AutopilotKindError(TigrisError):
    exit_code = ExitCode.USAGE

    def __init__(self, autopilot: str):
        super().__init__(f"the vehicle's HEARTBEAT names autopilot {autopilot!r}, neither ArduPilot nor PX4; "
                         f"pass --autopilot ardupilot|px4")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("plan", type=Path, help="plan.json written by `tigris-companion plan`")
    parser.add_argument("--autopilot", choices=("auto", *DIALECTS), default="auto",
                        help="item layout and mode numbers (default: from the vehicle's HEARTBEAT)")
    parser.add_argument("--set-auto", action="store_true", help="switch to AUTO after the verified upload")
    parser.add_argument("--no-set-current", action="store_true",
                        help="leave the current item alone (by default the first new item is made current)")
    parser.add_argument("--timeout-s", type=positive(float), default=120.0, metavar="S",
                        help="deadline of the whole upload, verify, set-current and mode change (default 120)")
    parser.add_argument("--home-wait-s", type=positive(float), default=3.0, metavar="S",
                        help="how long to wait for HOME_POSITION, the datum of relative altitudes (default 3)")
    add_link_arguments(parser)
    add_mission_arguments(parser)
    add_operator_arguments(parser)
    add_protocol_arguments(parser)


def run(args: argparse.Namespace) -> int:
    operator = resolve(load_plan(args.plan), args)  # the limits come from the operator's files
    plan = operator.plan
    # a first safety pass before touching the link (home = the plan origin)
    pre_kind = ARDUPILOT.name if args.autopilot == "auto" else args.autopilot
    safety.enforce(plan_to_items(plan, mission_options(args, pre_kind, operator.mission)), operator.safety_limits(pre_kind))

    print(f"link: connecting to {args.connect}")
    session = open_session(args)
    try:
        state = session.state
        kind = state.kind if args.autopilot == "auto" else args.autopilot
        if kind not in DIALECTS:
            raise AutopilotKindError(str(state.kind))
        print(f"link: HEARTBEAT from {args.target_system}/{args.target_component}: {kind}, mode {state.mode}, "
              f"{'armed' if state.armed else 'disarmed'}")
        streams = session.request_streams()
        session.wait_for(lambda m: m.name == "HOME_POSITION", args.home_wait_s)
        home = None
        if state.home_alt_amsl_m is not None:
            home = (state.home_lat_deg, state.home_lon_deg, state.home_alt_amsl_m)
            print(f"home: {home[0]:.7f}, {home[1]:.7f}, {home[2]:.1f} m AMSL (streams via {streams})")
        else:
            print(f"home: no HOME_POSITION within {args.home_wait_s:g} s; relative altitudes assume home at the "
                  f"plan origin ({plan.origin.alt_amsl_m:.1f} m AMSL)")

        items = plan_to_items(plan, mission_options(args, kind, operator.mission, home))
        limits = operator.safety_limits(kind, None if home is None else home[2])
        safety.enforce(items, limits)
        print(f"safety: {len(items)} items and their legs inside the area (+{limits.margin_m:g} m), altitudes in "
              f"[{limits.alt_min_agl_m:g}, {limits.alt_max_agl_m:g}] m, count <= {limits.max_items} "
              f"(limits from {operator.mission_path})")
        autopilot_limits = read_limits(session, kind)
        flyable = check_flyable(autopilot_limits, turn_radius_m=plan.min_turn_radius_m,
                                airspeed_m_s=plan.airspeed_m_s, items=items,
                                rtl=ReturnClearance.of(operator.mission, None if home is None else home[2]))
        for warning in flyable.warnings:
            print(f"limits: warning: {warning}")
        enforce_flyable(flyable)
        print(f"limits: turn radius {plan.min_turn_radius_m:g} m at {plan.airspeed_m_s:g} m/s within the roll limit "
              f"{autopilot_limits.roll_limit_deg:g} deg, above the minimum airspeed "
              f"{autopilot_limits.min_airspeed_m_s:g} m/s")

        timeouts, command_timeouts = protocol_timeouts(args)
        config = UploadConfig(
            timeouts=timeouts, command_timeouts=command_timeouts,
            set_current=None if args.no_set_current else first_new_item(kind),
            set_auto=args.set_auto, timeout_s=args.timeout_s,
        )
        report = upload_mission(session, items, kind=kind, config=config, progress=print)
        for note in report.notes:
            print(f"note: {note}")
        c = session.link.counters
        print(f"done: the vehicle holds the new mission ({report.items} items, verified); link: "
              f"{c.tx_messages} sent, {c.rx_messages} received, {c.garbage_bytes} garbage bytes, {c.bad_crc} bad CRC")
    finally:
        session.link.close()
    return 0
