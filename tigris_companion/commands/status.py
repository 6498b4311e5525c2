"""`tigris-companion status`: a live one-screen view of the vehicle state."""

from __future__ import annotations

import argparse
import math
import sys

from tigris_companion.argtypes import positive
from tigris_companion.autopilot.dialect import DIALECTS
from tigris_companion.autopilot.limits import AutopilotLimits, read_limits
from tigris_companion.autopilot.param_protocol import ParamTimeouts
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.commands.vehicle_args import add_link_arguments, open_session

HELP = "show a live one-screen view of the vehicle (mode, position, attitude, airspeed, mission, limits, link)"
PARAM_TIMEOUTS = ParamTimeouts(timeout_s=0.5, retries=2)  # the limits are read once, at the start

_CLEAR = "\x1b[H\x1b[2J"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--once", action="store_true", help="print one snapshot after --gather-s and exit")
    parser.add_argument("--gather-s", type=positive(float), default=2.0, metavar="S",
                        help="with --once: how long to listen before printing (default 2)")
    parser.add_argument("--duration-s", type=positive(float), metavar="S", help="stop the live view after S seconds")
    parser.add_argument("--refresh-hz", type=positive(float), default=2.0, metavar="HZ")
    add_link_arguments(parser)


def _age(session: VehicleSession, group: str, now: float) -> str:
    age = session.state.age_s(group, now)
    return "never" if math.isinf(age) else f"{age:.1f} s ago"


def _fmt(value, spec: str, unit: str = "") -> str:
    return "-" if value is None else f"{format(value, spec)}{unit}"


def _limits_line(limits: AutopilotLimits | None) -> str:
    if limits is None:
        return "limits    - (not read: unknown autopilot)"
    v = limits.values
    text = (f"limits    roll {v['roll_limit_deg']:g} deg  cruise {v['cruise_airspeed_m_s']:g} m/s"
            f"  min {v['min_airspeed_m_s']:g} m/s  waypoint radius {v['waypoint_radius_m']:g} m"
            f"  loiter radius {v['loiter_radius_m']:g} m")
    if "l1_period_s" in v:
        text += f"  L1 period {v['l1_period_s']:g} s"
    if limits.defaulted:
        text += f"  (defaults, no answer: {', '.join(limits.defaulted.values())})"
    return text


def render(session: VehicleSession, limits: AutopilotLimits | None = None) -> str:
    """The screen: one line per group, each with its age; `limits` as read at the start."""
    s = session.state
    now = session.clock()
    c = session.link.counters
    lost = "LOST" if session.link_lost() else "ok"
    lines = [
        f"tigris-companion status  {session.link.url}  link {lost}, last message {session.link.silent_for_s():.1f} s ago",
        f"vehicle   {s.kind or '-'}  mode {s.mode or '-'}  {'ARMED' if s.armed else 'disarmed' if s.armed is not None else '-'}"
        f"   (heartbeat {_age(session, 'heartbeat', now)})",
        f"position  {_fmt(s.lat_deg, '.7f')}, {_fmt(s.lon_deg, '.7f')}  alt {_fmt(s.alt_amsl_m, '.1f', ' m AMSL')}"
        f" / {_fmt(s.alt_rel_m, '.1f', ' m rel')}   ({_age(session, 'position', now)})",
        f"attitude  roll {_fmt(None if s.roll_rad is None else math.degrees(s.roll_rad), '.1f', ' deg')}"
        f"  pitch {_fmt(None if s.pitch_rad is None else math.degrees(s.pitch_rad), '.1f', ' deg')}"
        f"  yaw {_fmt(None if s.yaw_rad is None else math.degrees(s.yaw_rad) % 360, '.1f', ' deg')}"
        f"   ({_age(session, 'attitude', now)})",
        f"speed     airspeed {_fmt(s.airspeed_m_s, '.1f', ' m/s')}  ground {_fmt(s.groundspeed_m_s, '.1f', ' m/s')}"
        f"  climb {_fmt(s.climb_m_s, '.1f', ' m/s')}  throttle {_fmt(s.throttle_pct, '.0f', ' %')}"
        f"   ({_age(session, 'vfr_hud', now)})",
        f"home      {_fmt(s.home_lat_deg, '.7f')}, {_fmt(s.home_lon_deg, '.7f')}  {_fmt(s.home_alt_amsl_m, '.1f', ' m AMSL')}"
        f"   ({_age(session, 'home', now)})",
        f"mission   current {_fmt(s.mission_seq, 'd')} of {_fmt(s.mission_total, 'd')}  last reached "
        f"{_fmt(s.last_item_reached, 'd')}   ({_age(session, 'mission_current', now)})",
        _limits_line(limits),
        f"link      rx {c.rx_messages}  tx {c.tx_messages}  garbage {c.garbage_bytes} B  bad CRC {c.bad_crc}"
        f"  unknown {c.unknown}  NaN {c.nan_fields}  filtered {c.filtered}  reconnects {c.reconnects}",
    ]
    for t, severity, text in list(s.statustexts)[-5:]:
        lines.append(f"text      [{severity}] {text}  ({now - t:.0f} s ago)")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    session = open_session(args)
    try:
        session.request_streams()
        kind = session.state.kind
        limits = read_limits(session, kind, PARAM_TIMEOUTS) if kind in DIALECTS else None
        clock = session.clock
        if args.once:
            end = clock() + args.gather_s
            while clock() < end:
                session.pump(0.05)
            print(render(session, limits))
            return 0
        end = math.inf if args.duration_s is None else clock() + args.duration_s
        period = 1.0 / args.refresh_hz
        live = sys.stdout.isatty()
        while clock() < end:
            next_draw = clock() + period
            while clock() < next_draw:
                session.pump(0.05)
            print((_CLEAR if live else "") + render(session, limits) + ("" if live else "\n"), flush=True)
    finally:
        session.link.close()
    return 0
