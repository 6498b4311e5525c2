"""One SITL session: the aircraft, its MAVLink endpoint, the camera feed and the truth log.

Time: the vehicle's clock is simulated time; its Unix time (SYSTEM_TIME, and every frame's
capture time) is the injected Unix clock at start (the wall clock's; a fixed epoch in a
lock-step flight, closed_loop/) plus the simulated time, so telemetry and frames agree at any
speed-up (docs/observation-feed.md, "Time").

The loop is lock-step: every controller step (1/40 s of simulated time) the airframe
advances, the endpoint handles what arrived and sends what is due, and the camera captures
when a frame is due. With a speed-up K the loop sleeps so that simulated time runs K times
the wall clock; with ``speedup=None`` ("max") it never sleeps. A lock-step flight does not
call ``run``: it calls ``step()`` whenever the service waits (closed_loop/lockstep.py).
"""

from __future__ import annotations

import dataclasses
import json
import math
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np

from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.mission_protocol import ReceiverOptions
from tigris_companion.autopilot.limits import ReturnClearance
from tigris_companion.belief.frame_update import Detection
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.config import Mission
from tigris_companion.errors import TigrisError
from tigris_companion.feed.wire import Frame, sign_datagram
from tigris_companion.sitl.arduplane import AIRFRAME, ARDUPLANE, PLANE_PARM, PROFILES
from tigris_companion.sitl.flight_controller import AutopilotParams
from tigris_companion.sitl.flight import Aircraft, StartPose
from tigris_companion.sitl.jsbsim_model import AirframeError
from tigris_companion.sitl.params import with_assignments
from tigris_companion.sitl.vehicle import COMPID, SYSID, VehicleEndpoint
from tigris_companion.sitl.world import CameraPose, CameraSim, SimulatedDetection, draw_targets
from tigris_companion.urls import UrlError, parse_feed_url

CAMERA_ID = "sitl-forward"
MAV_SEVERITY_CRITICAL = 2


class SitlError(TigrisError):
    """The SITL could not start (bad observation URL, cannot write the truth log)."""


@dataclass(frozen=True)
class SitlSettings:
    """Everything a session needs besides the mission."""

    mavlink_url: str = "udpin:0.0.0.0:14550"
    speedup: float | None = 1.0  # None: as fast as the CPU allows
    seed: int = 0
    wind_en_m_s: tuple[float, float] = (0.0, 0.0)  # air-mass velocity east, north [m/s]
    turbulence_m_s: float = 0.0  # Dryden turbulence scaled by this wind speed at 20 ft AGL (0: off)
    observations_url: str | None = None  # udp:HOST:PORT
    observations_key: bytes | None = None  # feed key: each frame carries its HMAC tag (docs/observation-feed.md)
    truth_log: Path | None = None
    frame_rate_hz: float = 2.0  # camera frames per simulated second
    targets: int | None = None  # None: Bernoulli per cell; N: a fixed count (see world.py)
    request_int: bool = False  # ask for mission items with MISSION_REQUEST_INT (ArduPilot: False)
    truth_pose_rate_hz: float = 10.0
    autopilot: AutopilotParams | None = None  # None: from the mission's vehicle section
    params: tuple[tuple[str, float], ...] = ()  # ArduPlane-named overrides on top (sitl/params.py)
    start: StartPose | None = None  # None: the mission's vehicle.start
    profile: str = AIRFRAME  # the autopilot profile when autopilot is None: "airframe" or "arduplane" (sitl/arduplane.py)
    system_id: int = SYSID  # its MAVLink sysid (several aircraft: one each)
    target_seed: int | None = None  # draw the hidden targets from this seed (several aircraft, one world); None: `seed`


def autopilot_params(mission: Mission, profile: str = AIRFRAME) -> AutopilotParams:
    """The SITL's parameters for a mission: AIRSPEED_CRUISE the vehicle's airspeed, RTL_ALTITUDE
    the start height (over terrain, at least what clears its highest ground by the clearance, in whole
    ten metres), WP_LOITER_RAD 1.2 x the minimum turn radius (at least 120 m).

    ``profile="arduplane"``: the same RTL_ALTITUDE, then ``plane.parm``'s values (``PLANE_PARM``,
    AIRSPEED_CRUISE and WP_LOITER_RAD among them) and ArduPlane's loops (sitl/arduplane.py)."""
    if profile not in PROFILES:
        raise ValueError(f"profile {profile!r} is not one of {', '.join(PROFILES)}")
    v = mission.vehicle
    rtl = ReturnClearance.of(mission, None)
    params = AutopilotParams(
        airspeed_m_s=v.airspeed_m_s,
        rtl_alt_m=v.start.alt_agl_m if rtl is None else max(v.start.alt_agl_m, 10.0 * math.ceil(rtl.needed_m / 10)),
        loiter_radius_m=max(120.0, v.min_turn_radius_m * 1.2),
    )
    if profile == ARDUPLANE:
        params = with_assignments(dataclasses.replace(params, profile=ARDUPLANE), PLANE_PARM)
    return params


def frame_json(frame_id: int, capture_time_unix_s: float, detections: list[SimulatedDetection]) -> dict:
    """The observation-feed datagram (docs/observation-feed.md), version 1; the truth fields are not sent."""
    return Frame(round(capture_time_unix_s, 6), frame_id, CAMERA_ID,
                 tuple(Detection(round(d.u, 5), round(d.v, 5), round(d.score, 4), d.label) for d in detections)
                 ).datagram_json()


class SitlSession:
    """Build with a mission and settings; ``step()`` once or ``run(stop)`` until stop() is true."""

    def __init__(self, mission: Mission, settings: SitlSettings, wall_clock: Callable[[], float] = time.monotonic,
                 unix_clock: Callable[[], float] = time.time):
        self.mission = mission
        self.settings = settings
        self._wall = wall_clock
        self._unix = unix_clock
        origin = mission.origin.geo()
        s = mission.vehicle.start
        start = settings.start or StartPose(east_m=s.east_m, north_m=s.north_m, alt_agl_m=s.alt_agl_m,
                                            heading_rad=math.radians(s.heading_deg))
        params = with_assignments(settings.autopilot or autopilot_params(mission, settings.profile), settings.params)
        east, north = settings.wind_en_m_s
        self.aircraft = Aircraft(origin, start, params=params, wind_ne_m_s=(north, east),
                                 turbulence_m_s=settings.turbulence_m_s, seed=settings.seed, ground=mission.ground)
        self.rng = np.random.default_rng(settings.seed)
        self.grid = BeliefGrid.from_mission(mission)
        target_rng = self.rng if settings.target_seed is None else np.random.default_rng(settings.target_seed)
        self.targets = draw_targets(self.grid, target_rng, settings.targets)
        self.camera = CameraSim(mission, self.grid, self.targets)
        self._obs_sock: socket.socket | None = None
        self._obs_addr: tuple[str, int] | None = None
        self._log: IO[str] | None = None
        self.link: Link | None = None
        self.endpoint: VehicleEndpoint | None = None
        self.frames_sent = 0
        self._next_frame_s = 0.0
        self._next_pose_s = 0.0
        self._wall_start: float | None = None
        self._sim_start = 0.0
        self._open(settings)

    def _open(self, settings: SitlSettings) -> None:
        try:
            if settings.observations_url:
                self.send_frames_to(settings.observations_url)
            if settings.truth_log is not None:
                path = Path(settings.truth_log)
                path.parent.mkdir(parents=True, exist_ok=True)
                self._log = path.open("w", encoding="utf-8")
                self._write_truth_header()
            self.link = Link.open(settings.mavlink_url, source_system=settings.system_id, source_component=COMPID,
                                  clock=self._wall)
        except OSError as err:
            self.close()
            raise SitlError(f"cannot start: {err}") from err
        except TigrisError:
            self.close()
            raise
        self.endpoint = VehicleEndpoint(self.link, self.aircraft,
                                        ReceiverOptions.ardupilot(request_int=settings.request_int),
                                        boot_unix_s=self._unix())

    def send_frames_to(self, url: str) -> None:
        """Send the camera's frames to ``udp:HOST:PORT`` from now on (SitlError if malformed)."""
        try:
            self._obs_addr = parse_feed_url(url, listen=False)
        except UrlError as err:
            raise SitlError(f"observation feed URL: {err}") from None
        if self._obs_sock is None:
            self._obs_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def close(self) -> None:
        if self.link is not None:
            self.link.close()
        if self._obs_sock is not None:
            self._obs_sock.close()
        if self._log is not None:
            self._log.close()
            self._log = None

    def __enter__(self) -> SitlSession:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- truth log (JSON lines) ------------------------------------------------------------

    def _write(self, record: dict) -> None:
        if self._log is not None:
            self._log.write(json.dumps(record, separators=(",", ":")) + "\n")

    def _write_truth_header(self) -> None:
        o = self.mission.origin
        self._write({"type": "session", "mission": self.mission.name, "seed": self.settings.seed,
                     "origin": {"lat_deg": o.lat_deg, "lon_deg": o.lon_deg, "alt_amsl_m": o.alt_amsl_m},
                     "wind_en_m_s": list(self.settings.wind_en_m_s), "turbulence_m_s": self.settings.turbulence_m_s,
                     "camera_id": CAMERA_ID,
                     "target_rule": "bernoulli_per_cell" if self.settings.targets is None else f"count:{self.settings.targets}"})
        self._write({"type": "targets", "east_m": [round(x, 2) for x in self.targets.east_m.tolist()],
                     "north_m": [round(x, 2) for x in self.targets.north_m.tolist()],
                     "cell": self.targets.cell.tolist()})

    def _write_pose(self) -> None:
        t, n, c = self.aircraft.truth, self.aircraft.nav, self.aircraft.controller
        pose = {"type": "pose", "t_s": round(t.time_s, 3), "east_m": round(n.east_m, 2),
                "north_m": round(n.north_m, 2), "up_m": round(n.up_m, 2), "lat_deg": t.lat_deg,
                "lon_deg": t.lon_deg, "roll_rad": round(t.roll_rad, 5), "pitch_rad": round(t.pitch_rad, 5),
                "heading_rad": round(t.heading_rad, 5), "airspeed_m_s": round(t.airspeed_m_s, 3),
                "mode": int(c.mode), "seq": c.current_seq, "crosstrack_m": round(c.crosstrack_m, 2)}
        if self.aircraft.ground is not None:  # over terrain, the height above it (up is above the origin)
            pose["agl_m"] = round(t.alt_agl_m, 2)
        self._write(pose)

    # --- the loop -------------------------------------------------------------------------

    def camera_pose(self) -> CameraPose:
        t, n = self.aircraft.truth, self.aircraft.nav
        return CameraPose(n.east_m, n.north_m, t.alt_agl_m, t.roll_rad, t.pitch_rad, t.heading_rad)

    def _capture(self) -> None:
        detections, in_view = self.camera.capture_and_view(self.camera_pose(), self.rng)
        frame_id = self.frames_sent
        self.frames_sent += 1
        frame = frame_json(frame_id, self.endpoint.vehicle_unix_s(), detections)
        if self._obs_sock is not None:
            try:
                data = json.dumps(frame, separators=(",", ":")).encode()
                key = self.settings.observations_key
                self._obs_sock.sendto(data if key is None else sign_datagram(key, data), self._obs_addr)
            except OSError:
                pass  # nobody listening yet: UDP drops it, as a real camera feed would
        if self._log is not None:
            record = dict(frame["frame"], type="frame", t_s=round(self.aircraft.time_s, 3),
                          truth=[{"target": d.target, "range_m": round(d.range_m, 1)} for d in detections],
                          in_view=[{"target": k, "range_m": round(r, 1)} for k, r in in_view])
            self._write(record)

    def step(self) -> None:
        """One controller step of simulated time, with I/O."""
        self.aircraft.control_step()
        sim_s = self.aircraft.time_s
        if sim_s >= self._next_frame_s and self.settings.frame_rate_hz > 0:
            self._next_frame_s += 1.0 / self.settings.frame_rate_hz
            self._capture()
        if self._log is not None and sim_s >= self._next_pose_s:
            self._next_pose_s += 1.0 / self.settings.truth_pose_rate_hz
            self._write_pose()
        self.endpoint.service(sim_s)

    def run(self, stop: Callable[[], bool], duration_s: float | None = None) -> None:
        """Step until stop() is true (checked every step) or duration_s of simulated time."""
        k = self.settings.speedup
        self._wall_start = self._wall()
        self._sim_start = self.aircraft.time_s
        end = math.inf if duration_s is None else self._sim_start + duration_s
        while not stop() and self.aircraft.time_s < end:
            try:
                self.step()
            except AirframeError as err:
                self.endpoint.statustext(f"SITL: {err}"[:50], severity=MAV_SEVERITY_CRITICAL)
                raise
            if k is not None:
                ahead = (self.aircraft.time_s - self._sim_start) / k - (self._wall() - self._wall_start)
                if ahead > 0.002:
                    time.sleep(ahead)
        if self._log is not None:
            self._log.flush()

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second since run() started."""
        if self._wall_start is None:
            return math.nan
        wall = self._wall() - self._wall_start
        return (self.aircraft.time_s - self._sim_start) / wall if wall > 0 else math.nan
