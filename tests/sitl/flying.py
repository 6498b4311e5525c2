"""Helpers for flight tests: fly an Aircraft and record its local track."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tigris_companion.bench.flight_check import turn_radius_m
from tigris_companion.geo import Origin
from tigris_companion.sitl.flight_controller import AutopilotParams, Mode, MissionStep, StepKind
from tigris_companion.sitl.flight import Aircraft, StartPose

ORIGIN = Origin(39.64, -74.65, 20.0)


@dataclass
class Track:
    """Samples at the controller rate: time, position, height, airspeed, ground velocity, seq,
    mode, roll [rad] and the controller's bank demand [rad]."""

    t: np.ndarray
    north: np.ndarray
    east: np.ndarray
    up: np.ndarray
    airspeed: np.ndarray
    v_north: np.ndarray
    v_east: np.ndarray
    seq: np.ndarray
    mode: np.ndarray
    roll: np.ndarray
    bank_demand: np.ndarray

    def turn_radius_m(self, window_s: float = 1.0) -> np.ndarray:
        """Ground-track radius of curvature over sliding windows [m]."""
        return turn_radius_m(self.t, self.v_north, self.v_east, window_s)


def fly(aircraft: Aircraft, seconds: float, until=None) -> Track:
    """Step the aircraft for `seconds` (or until `until(aircraft)` is true) and record the track."""
    rows = []
    end = aircraft.time_s + seconds
    while aircraft.time_s < end:
        aircraft.control_step()
        n = aircraft.nav
        rows.append((aircraft.time_s, n.north_m, n.east_m, n.up_m, n.airspeed_m_s, n.north_m_s, n.east_m_s,
                     aircraft.controller.current_seq, int(aircraft.controller.mode), n.roll_rad,
                     aircraft.controller.bank_demand_rad))
        if until is not None and until(aircraft):
            break
    return Track(*np.array(rows).T)


def waypoint(north_m: float, east_m: float, alt_m: float, acceptance_radius_m: float = 0.0) -> MissionStep:
    return MissionStep(StepKind.WAYPOINT, north_m=north_m, east_m=east_m, alt_m=alt_m,
                       acceptance_radius_m=acceptance_radius_m)


def airborne(start=StartPose(east_m=0.0, north_m=0.0, alt_agl_m=100.0, heading_rad=0.0),
             wind_ne_m_s=(0.0, 0.0), params: AutopilotParams = AutopilotParams()) -> Aircraft:
    return Aircraft(ORIGIN, start, params=params, wind_ne_m_s=wind_ne_m_s)


def start_auto(aircraft: Aircraft, steps: list[MissionStep]) -> None:
    aircraft.controller.set_mission([MissionStep(StepKind.HOME)] + steps)
    aircraft.controller.set_mode(Mode.AUTO)


def crosstrack_m(track: Track, a, b, mask) -> np.ndarray:
    """Signed distance of the masked samples from the line a -> b ((north, east)) [m]."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = (b - a) / np.linalg.norm(b - a)
    rel = np.c_[track.north[mask], track.east[mask]] - a
    return rel[:, 0] * d[1] - rel[:, 1] * d[0]


def along_m(track: Track, a, b) -> np.ndarray:
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = (b - a) / np.linalg.norm(b - a)
    return (np.c_[track.north, track.east] - a) @ d
