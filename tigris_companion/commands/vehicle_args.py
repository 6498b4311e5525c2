"""Argument groups and builders shared by the ``mission``, ``upload`` and ``status`` commands."""

from __future__ import annotations

import argparse

from tigris_companion.autopilot.command_protocol import CommandTimeouts
from tigris_companion.autopilot.errors import LinkError
from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.mavlink_ids import COMP_ID_ONBOARD_COMPUTER
from tigris_companion.autopilot.mission_items import ALTITUDE_FRAMES, MissionOptions, over_ground
from tigris_companion.autopilot.mission_protocol import Timeouts
from tigris_companion.config import Mission
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.argtypes import non_negative, positive


def add_mission_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("mission items")
    g.add_argument("--frame", choices=tuple(ALTITUDE_FRAMES), default="relative",
                   help="altitude frame of the waypoints (default: relative to home)")
    g.add_argument("--max-deviation-m", type=positive(float), default=5.0, metavar="M",
                   help="largest distance of the planned curve from the waypoint chords (default 5)")
    g.add_argument("--acceptance-radius-m", type=non_negative(float), default=None, metavar="M",
                   help="waypoint acceptance radius, param2 (default: ArduPilot 0, its own turn anticipation; "
                        "PX4 10)")
    g.add_argument("--loiter-radius-m", type=positive(float), metavar="M",
                   help="radius of the final NAV_LOITER_UNLIM (default 1.2 x the plan's min turn radius)")
    s = parser.add_argument_group("safety checks (a violation is an error; nothing is sent)")
    s.add_argument("--margin-m", type=positive(float), metavar="M",
                   help="how far outside the search area a waypoint or leg may lie, at most the mission "
                        "file's area.margin_m (default: that margin)")
    s.add_argument("--max-items", type=positive(int), default=700, metavar="N",
                   help="the autopilot's mission size limit (default 700; --settings' limits.max_items if smaller)")


def add_link_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("link")
    g.add_argument("--connect", required=True, metavar="URL",
                   help="serial:/dev/ttyAMA0:921600, udpin:0.0.0.0:14550, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT")
    g.add_argument("--target-system", type=int, default=1, metavar="ID",
                   help="the autopilot's system id; the companion uses it too (default 1)")
    g.add_argument("--target-component", type=int, default=1, metavar="ID", help="the autopilot's component id (default 1)")
    g.add_argument("--heartbeat-timeout-s", type=positive(float), default=10.0, metavar="S",
                   help="how long to wait for the autopilot's first HEARTBEAT (default 10)")


def add_protocol_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("mission protocol (defaults from the MAVLink spec; raise them on slow radios)")
    spec = Timeouts()
    g.add_argument("--default-timeout-ms", type=positive(float), default=spec.default_s * 1000, metavar="MS",
                   help=f"resend MISSION_COUNT / MISSION_REQUEST_LIST after this silence (default {spec.default_s * 1000:g})")
    g.add_argument("--item-timeout-ms", type=positive(float), default=spec.item_s * 1000, metavar="MS",
                   help="download: re-request an item after this; upload: slack on top of the autopilot's own "
                        f"re-request period (ArduPilot 1 s, PX4 0.25 s) per expected request (default {spec.item_s * 1000:g})")
    g.add_argument("--retries", type=non_negative(int), default=spec.retries, metavar="N",
                   help=f"resends, or missed autopilot re-requests during an upload, before giving up (default {spec.retries})")


def mission_options(args: argparse.Namespace, kind: str, mission: Mission, home=None) -> MissionOptions:
    """``home`` is (lat_deg, lon_deg, alt_amsl_m) from HOME_POSITION, or None; over the mission's terrain the
    items follow the ground."""
    return MissionOptions(
        kind=kind,
        altitude_frame=args.frame,
        max_deviation_m=args.max_deviation_m,
        acceptance_radius_m=args.acceptance_radius_m,
        loiter_radius_m=args.loiter_radius_m,
        home_lat_deg=None if home is None else home[0],
        home_lon_deg=None if home is None else home[1],
        home_alt_amsl_m=None if home is None else home[2],
        **over_ground(mission),
    )


def protocol_timeouts(args: argparse.Namespace) -> tuple[Timeouts, CommandTimeouts]:
    return (
        Timeouts(default_s=args.default_timeout_ms / 1000.0, item_s=args.item_timeout_ms / 1000.0, retries=args.retries),
        CommandTimeouts(ack_s=args.default_timeout_ms / 1000.0, retries=args.retries),
    )


def open_session(args: argparse.Namespace) -> VehicleSession:
    """Open the link as the companion (vehicle's sysid, compid 191) and wait for the HEARTBEAT."""
    link = Link.open(args.connect, source_system=args.target_system, source_component=COMP_ID_ONBOARD_COMPUTER,
                     accept=(args.target_system, args.target_component))
    session = VehicleSession(link, target_system=args.target_system, target_component=args.target_component)
    try:
        session.wait_heartbeat(args.heartbeat_timeout_s)
    except LinkError:
        link.close()
        raise
    return session
