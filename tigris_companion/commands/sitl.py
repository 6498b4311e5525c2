"""`tigris-companion sitl`: fly the project's JSBSim aircraft as an ArduPlane-like MAVLink vehicle."""

from __future__ import annotations

import argparse
import math
import os
import signal
from pathlib import Path

from tigris_companion.access import read_key_file
from tigris_companion.argtypes import non_negative, positive, wind_en_m_s
from tigris_companion.config import DEFAULT_MISSION, load_mission
from tigris_companion.extras import require_extra
from tigris_companion.sitl.arduplane import AIRFRAME, PROFILES
from tigris_companion.sitl.flight import StartPose
from tigris_companion.sitl.params import SPECS, ParameterError, parse_assignment
from tigris_companion.sitl.runner import SitlSession, SitlSettings
from tigris_companion.urls import parse_feed_url, parse_url

MAX_SPEED_NICE = 10  # --speedup max runs at a lower CPU priority than the companion it feeds

HELP = "software-in-the-loop: a JSBSim fixed-wing with an ArduPlane-like MAVLink autopilot and a simulated camera"


def _speedup(text: str) -> float | None:
    if text == "max":
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or 'max', got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def _start(text: str) -> StartPose:
    try:
        east, north, alt, heading = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected EAST_M,NORTH_M,ALT_AGL_M,HEADING_DEG, got {text!r}") from None
    if not all(math.isfinite(v) for v in (east, north, alt, heading)) or alt <= 0:
        raise argparse.ArgumentTypeError(f"start values must be finite and the height positive, got {text!r}")
    return StartPose(east_m=east, north_m=north, alt_agl_m=alt, heading_rad=math.radians(heading % 360.0))


def _param(text: str) -> tuple[str, float]:
    try:
        return parse_assignment(text)
    except ParameterError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _mavlink_url(text: str) -> str:
    endpoint = parse_url(text)  # UrlError: _url_type makes it argparse's own type
    if endpoint.scheme not in ("udpin", "tcpin", "udpout", "tcp"):
        raise argparse.ArgumentTypeError(f"use udpin:HOST:PORT or tcpin:HOST:PORT, got {text!r}")
    return text


def _udp_url(text: str) -> str:
    parse_feed_url(text, listen=False)  # the SITL sends its frames there
    return text


def _url_type(check):
    def parse(text: str):
        try:
            return check(text)
        except argparse.ArgumentTypeError:
            raise
        except Exception as err:  # noqa: BLE001 - any parse failure is a usage error here
            raise argparse.ArgumentTypeError(str(err)) from None

    return parse



def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mission", type=Path, default=DEFAULT_MISSION,
                        help=f"mission file (default: the embedded {DEFAULT_MISSION.name}); the aircraft starts at its vehicle.start")
    parser.add_argument("--start", type=_start, metavar="E,N,ALT,HDG",
                        help="start pose instead of the mission's: east_m,north_m,alt_agl_m,compass heading in degrees (write --start=-100,... when it begins with a minus)")
    parser.add_argument("--mavlink", type=_url_type(_mavlink_url), default="udpin:0.0.0.0:14550", metavar="URL",
                        help="where the vehicle listens: udpin:0.0.0.0:14550 (default) or tcpin:127.0.0.1:5760")
    parser.add_argument("--speedup", type=_speedup, default=1.0, metavar="K|max",
                        help="simulated seconds per wall second (default 1); 'max' runs as fast as the CPU allows")
    parser.add_argument("--seed", type=non_negative(int), default=0, help="seed of the targets and the camera (default 0)")
    parser.add_argument("--wind-m-s", type=wind_en_m_s, default=(0.0, 0.0), metavar="E,N",
                        help="constant wind: the air's velocity east,north [m/s] (5,0 blows toward the east; write --wind-m-s=-3,2 when it begins with a minus)")
    parser.add_argument("--turbulence-m-s", type=non_negative(float), default=0.0, metavar="W",
                        help="Dryden turbulence scaled by a wind of W m/s at 20 ft above ground (default 0: none)")
    parser.add_argument("--observations", type=_url_type(_udp_url), metavar="udp:HOST:PORT",
                        help="send camera frames as JSON datagrams here (docs/observation-feed.md)")
    parser.add_argument("--observations-key", type=Path, metavar="FILE",
                        help="tag every frame with this feed key (the service's observations.key_file)")
    parser.add_argument("--truth-log", type=Path, metavar="FILE", help="write the ground truth (JSON lines) here")
    parser.add_argument("--frame-rate-hz", type=positive(float), default=2.0, help="camera frames per simulated second (default 2)")
    parser.add_argument("--targets", type=non_negative(int), metavar="N",
                        help="place exactly N targets in proportion to the prior (default: a Bernoulli draw per cell)")
    parser.add_argument("--request-int", action="store_true",
                        help="request mission items with MISSION_REQUEST_INT (ArduPilot uses MISSION_REQUEST)")
    parser.add_argument("--param", type=_param, action="append", default=[], metavar="NAME=VALUE",
                        help=f"set an autopilot parameter by its ArduPlane name (repeatable): {', '.join(SPECS)}")
    parser.add_argument("--profile", choices=PROFILES, default=AIRFRAME,
                        help="autopilot profile: airframe (the project's loops, the default) or arduplane "
                             "(ArduPlane 4.7 SITL's plane.parm, 10 Hz navigation, its roll controller and servo "
                             "model; docs/sitl.md); --param values apply on top")
    parser.add_argument("--duration-s", type=positive(float), metavar="S", help="stop after this much simulated time")


def run(args: argparse.Namespace) -> int:
    require_extra("sitl")
    mission = load_mission(args.mission)
    settings = SitlSettings(
        mavlink_url=args.mavlink,
        speedup=args.speedup,
        seed=args.seed,
        wind_en_m_s=args.wind_m_s,
        turbulence_m_s=args.turbulence_m_s,
        observations_url=args.observations,
        observations_key=None if args.observations_key is None else read_key_file(args.observations_key),
        truth_log=args.truth_log,
        frame_rate_hz=args.frame_rate_hz,
        targets=args.targets,
        request_int=args.request_int,
        start=args.start,
        params=tuple(args.param),
        profile=args.profile,
    )
    niceness = _lower_priority() if args.speedup is None else None
    stopping = []
    previous = signal.signal(signal.SIGTERM, lambda *_: stopping.append(True))
    try:
        with SitlSession(mission, settings) as session:
            session.endpoint.statustext(f"tigris SITL: {mission.name}, {len(session.targets)} targets, seed {args.seed}")
            try:
                session.run(stop=lambda: bool(stopping), duration_s=args.duration_s)
            finally:
                print(f"sitl: {session.aircraft.time_s:.1f} s simulated at {session.real_time_factor:.1f}x real time, "
                      f"{session.frames_sent} camera frames, {len(session.targets)} targets", flush=True)
    finally:
        signal.signal(signal.SIGTERM, previous)
        if niceness is not None:
            _restore_priority(niceness)
    return 0


def _lower_priority() -> int | None:
    """--speedup max: as fast as the CPU allows, but below a companion on the same machine, whose
    UDP sockets would otherwise overflow while it plans. Returns the niceness to restore."""
    try:
        old = os.getpriority(os.PRIO_PROCESS, 0)
        os.setpriority(os.PRIO_PROCESS, 0, min(old + MAX_SPEED_NICE, 19))
        return old
    except (AttributeError, OSError):
        return None


def _restore_priority(niceness: int) -> None:
    try:
        os.setpriority(os.PRIO_PROCESS, 0, niceness)
    except OSError:  # lowering niceness back needs privileges; the process is ending anyway
        pass
