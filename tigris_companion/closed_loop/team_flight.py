"""A search by several aircraft in lock-step: N SITL aircraft and N services on one simulated clock.

Each aircraft is what `lockstep.fly` flies (its own JSBSim SITL, MAVLink link with its own sysid,
observation feed and service), with its share of the budget, its own altitude band and start. The
SITLs hide the same targets (one world). The services talk over real UDP team links
(team/link.py) through `TeamRadio`, which loses and delays datagrams on simulated time, seeded.

One pass steps every SITL once, then runs a loop pass of each service whose sockets are readable
or whose wait has run out, as `lockstep._Lockstep.wait` would have returned for one aircraft; so
the flight is the same on any machine, under any load.

Coordination (`COORDINATIONS`):
- ``shared``: the services share frames and plans (docs/team.md);
- ``independent``: each plans on its own frames only and knows nothing of the others;
- ``split``: the area cut into N strips of equal prior mass, one each (how teams split sectors).
"""

from __future__ import annotations

import heapq
import math
import select
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.closed_loop.clock import SimClock
from tigris_companion.closed_loop.lockstep import (
    Confirmation,
    FlightError,
    FlightOptions,
    FlightProgress,
    FlightResult,
    _Lockstep,
    in_out_dir,
    target_funnels,
)
from tigris_companion.closed_loop.planner import LockstepPlanner
from tigris_companion.config import Mission
from tigris_companion.errors import TigrisError
from tigris_companion.geometry import contains
from tigris_companion.planning.planners import arm_mission
from tigris_companion.service.flight_summary import read_truth
from tigris_companion.service.run_store import RunStore
from tigris_companion.service.settings import SeparationSettings, TeamSettings
from tigris_companion.service.sitl_settings import sitl_settings
from tigris_companion.service.supervisor import State, Supervisor
from tigris_companion.sitl.flight import StartPose
from tigris_companion.sitl.runner import SitlSession, SitlSettings
from tigris_companion.team.link import TeamLink

COORDINATIONS = ("shared", "independent", "split")
BAND_GAP_M = 20.0  # between the aircraft's altitude bands [m]: their vertical separation by construction
START_SPACING_M = 300.0  # between the aircraft's starts, across the mission's start heading [m]


@dataclass(frozen=True)
class TeamOptions:
    aircraft: int = 2
    coordination: str = "shared"
    loss: float = 0.0  # each team datagram is lost with this probability
    delay_s: float = 0.0  # and delivered this much simulated time later

    def __post_init__(self):
        if not 1 <= self.aircraft <= 8:
            raise ValueError(f"aircraft must be 1 to 8, got {self.aircraft}")
        if self.coordination not in COORDINATIONS:
            raise ValueError(f"coordination {self.coordination!r} is not one of {', '.join(COORDINATIONS)}")
        if not (0.0 <= self.loss < 1.0 and 0.0 <= self.delay_s <= 60.0):
            raise ValueError(f"loss must be in [0, 1) and delay_s in [0, 60], got {self.loss}, {self.delay_s}")


def team_arm(name: str) -> tuple[str, TeamOptions | None]:
    """`NAME@N:COORDINATION` (e.g. tigris@2:shared) -> (NAME, its TeamOptions); a plain arm -> (NAME, None)."""
    arm, sep, team = name.partition("@")
    if not sep:
        return name, None
    n, _, coordination = team.partition(":")
    if not n.isdigit():
        raise ValueError(f"{name!r}: a team arm is NAME@N:COORDINATION, e.g. tigris@2:shared")
    return arm, TeamOptions(int(n), coordination or "shared")


def altitude_bands(lo_m: float, hi_m: float, n: int) -> list[tuple[float, float]]:
    """N disjoint bands in [lo, hi], BAND_GAP_M apart (or as far as the band allows), lowest first."""
    gap = min(BAND_GAP_M, (hi_m - lo_m) / max(n, 1) / 2) if n > 1 else 0.0
    width = (hi_m - lo_m - (n - 1) * gap) / n
    return [(lo_m + k * (width + gap), lo_m + k * (width + gap) + width) for k in range(n)]


def _clip(poly: np.ndarray, axis: int, lo: float, hi: float) -> np.ndarray:
    """The polygon's part with lo <= coordinate `axis` <= hi (Sutherland-Hodgman against two half-planes)."""
    for bound, keep in ((lo, lambda x: x >= lo), (hi, lambda x: x <= hi)):
        out = []
        for a, b in zip(poly, np.roll(poly, -1, axis=0)):
            if keep(a[axis]):
                out.append(a)
            if keep(a[axis]) != keep(b[axis]):
                t = (bound - a[axis]) / (b[axis] - a[axis])
                out.append(a + t * (b - a))
        poly = np.array(out)
    return poly


def sectors(mission: Mission, n: int) -> list[np.ndarray]:
    """The area cut across its longer extent into N strips of equal prior mass (polygons, east/north [m])."""
    area = mission.area_en_m
    axis = int(np.ptp(area[:, 1]) > np.ptp(area[:, 0]))
    grid = BeliefGrid.from_mission(mission)
    x = (grid.centres_east_m, grid.centres_north_m)[axis][grid.inside]
    order = np.argsort(x)
    mass = np.cumsum(grid.prob[grid.inside][order])
    cuts = [float(area[:, axis].min())] + [float(x[order][np.searchsorted(mass, mass[-1] * k / n)]) for k in range(1, n)]
    cuts.append(float(area[:, axis].max()))
    return [_clip(area, axis, cuts[k], cuts[k + 1]) for k in range(n)]


def aircraft_missions(mission: Mission, team: TeamOptions) -> list[tuple[Mission, StartPose]]:
    """Each aircraft's mission (its share of the budget, its band, with `split` its sector) and start."""
    v, n = mission.vehicle, team.aircraft
    bands = altitude_bands(v.altitude_agl_m.min_m, v.altitude_agl_m.max_m, n)
    heading = math.radians(v.start.heading_deg)
    areas = sectors(mission, n) if team.coordination == "split" else [None] * n
    total = BeliefGrid.from_mission(mission).prob.sum()
    out = []
    for k, (lo, hi) in enumerate(bands):
        offset = (k - (n - 1) / 2) * START_SPACING_M
        start = StartPose(v.start.east_m - offset * math.cos(heading), v.start.north_m + offset * math.sin(heading),
                          (lo + hi) / 2, heading)
        vehicle = v.model_copy(update={
            "budget_m": v.budget_m / n, "budget_s": None if v.budget_s is None else v.budget_s / n,
            "altitude_agl_m": v.altitude_agl_m.model_copy(update={"min_m": lo, "max_m": hi}),
            "start": v.start.model_copy(update={"east_m": start.east_m, "north_m": start.north_m,
                                                "alt_agl_m": start.alt_agl_m})})
        m = mission.model_copy(update={"vehicle": vehicle})
        if areas[k] is not None:
            m = _in_sector(m, areas[k], total)
        out.append((m, start))
    return out


def _in_sector(mission: Mission, polygon: np.ndarray, total_mass: float) -> Mission:
    """The mission over one sector; its prior keeps the mass it had there (expected_targets scaled by it)."""
    grid = BeliefGrid.from_mission(mission)
    inside = np.array([contains(polygon, e, n) for e, n in zip(grid.centres_east_m, grid.centres_north_m)]) & grid.inside
    area = mission.area.model_copy(update={"polygon_en_m": [[float(e), float(n)] for e, n in polygon],
                                           "polygon_latlon_deg": None})
    update = {"area": area}
    wanted = mission.prior.expected_targets
    if wanted is not None:
        update["prior"] = mission.prior.model_copy(update={"expected_targets": wanted * grid.prob[inside].sum() / total_mass})
    return mission.model_copy(update=update)


class TeamRadio:
    """The radios between the aircraft: each datagram lost with `loss`, the rest delivered `delay_s` of
    simulated time later (seeded: the same losses on any machine)."""

    def __init__(self, clock: SimClock, loss: float, delay_s: float, seed: int):
        self.clock, self.loss, self.delay_s = clock, loss, delay_s
        self.rng = np.random.default_rng([seed, 27])
        self._due: list[tuple[float, int, TeamLink, bytes, tuple[str, int]]] = []
        self._n = 0
        self.sent = self.lost = 0

    def transmit(self, link: TeamLink, data: bytes, to: tuple[str, int]) -> None:
        self.sent += 1
        if self.rng.random() < self.loss:
            self.lost += 1
            return
        if self.delay_s == 0.0:
            link.sendto(data, to)
            return
        self._n += 1
        heapq.heappush(self._due, (self.clock() + self.delay_s, self._n, link, data, to))

    def release(self) -> None:
        now = self.clock()
        while self._due and self._due[0][0] <= now:
            _, _, link, data, to = heapq.heappop(self._due)
            link.sendto(data, to)


class _Aircraft:
    """One aircraft of the team: its SITL, service and lock-step bookkeeping."""

    def __init__(self, sitl: SitlSession, sup: Supervisor, lock: _Lockstep, planner: LockstepPlanner, world):
        self.sitl, self.sup, self.lock, self.planner, self.world = sitl, sup, lock, planner, world
        self.running = True

    def wait(self, fds: list[int], wait_s: float) -> list[int]:
        """The link's wait: the readable sockets, after one step of the whole team if none is yet (the
        link asks again until its own wait has run out)."""
        readable = select.select(fds, [], [], 0.0)[0]
        if readable or self.world.over():
            return readable
        self.world.step()
        return select.select(fds, [], [], 0.0)[0]


class _World:
    """Every SITL stepped together (the clock follows the first), the planners released, the radio's due sent."""

    def __init__(self, radio: TeamRadio):
        self.radio = radio
        self.fleet: list[_Aircraft] = []

    def over(self) -> bool:
        return self.fleet[0].lock.crash is not None

    def step(self) -> None:
        for a in self.fleet:
            if a.lock.crash is None:
                a.lock.step_sitl()
            a.planner.release(a.lock.clock())
        self.radio.release()


def fly_team(mission: Mission, options: FlightOptions, team: TeamOptions,
             on_progress: Callable[[FlightProgress], None] | None = None) -> FlightResult:
    """Fly one search with `team.aircraft` aircraft in lock-step (bounded as `lockstep.fly`)."""
    return in_out_dir(options, "tigris-team-", lambda out, keep: _fly_team(mission, options, team, out, on_progress, keep))


def _fly_team(world: Mission, options: FlightOptions, team: TeamOptions, out: Path, on_progress, keep: bool):
    clock = SimClock()
    radio = TeamRadio(clock, team.loss, team.delay_s, options.seed)
    team_world = _World(radio)
    fleet = team_world.fleet
    try:
        for k, (mission, start) in enumerate(aircraft_missions(arm_mission(world, options.planner), team)):
            fleet.append(_open_aircraft(world, mission, start, k, options, team, out, clock, team_world, on_progress))
        clock.follow(fleet[0].sitl.aircraft)
        links = [a.sup.ports.team for a in fleet]
        for a, link in zip(fleet, links):
            if link is not None:
                link.set_peers([other.address for other in links if other is not link])
        for a in fleet:
            a.sup.begin()
        _loop(team_world, on_progress)
    except TigrisError as err:
        raise FlightError(f"{options.planner} x{team.aircraft} {team.coordination} seed {options.seed}: {err}") from err
    finally:
        for a in fleet:
            a.sup.close()
            a.sitl.close()
    lead = fleet[0]
    if any(a.sup.state is not State.DONE for a in fleet) and all(a.lock.crash is None for a in fleet):
        why = "; ".join(f"a{k + 1} in {a.sup.state.value}: {a.lock.why_stopped}" for k, a in enumerate(fleet))
        raise FlightError(f"{options.planner} x{team.aircraft} seed {options.seed}: the flight stopped ({why})")
    return _team_result(fleet, lead, world, options, team, radio, keep)


def _open_aircraft(world, mission, start, k, options, team, out, clock, team_world: _World, on_progress) -> _Aircraft:
    sitl = SitlSession(world, SitlSettings(
        mavlink_url="udpin:127.0.0.1:0", speedup=None, seed=options.seed + 1000 * k,
        target_seed=options.seed if k else None, truth_log=out / f"truth-{k + 1}.jsonl", targets=options.targets,
        wind_en_m_s=options.wind_en_m_s, start=start, system_id=k + 1), wall_clock=clock, unix_clock=clock.unix_s)
    try:
        settings = sitl_settings(options.planner, options.plan_cost, options.replan_period_s,
                                 options.mission_file or mission.name, sitl.link.local_url(), "udp:127.0.0.1:0",
                                 out / f"run-{k + 1}", reuse_tree=False)
        link = settings.link.model_copy(update={"autopilot_system_id": k + 1})
        shared = team.coordination == "shared" and team.aircraft > 1
        bands = altitude_bands(world.vehicle.altitude_agl_m.min_m, world.vehicle.altitude_agl_m.max_m, team.aircraft)
        gap_m = bands[1][0] - bands[0][1] if team.aircraft > 1 else BAND_GAP_M
        # the bands are the vertical separation (docs/team.md: bands at least vertical_m apart); the plan
        # check then refuses only what the bands do not separate
        team_settings = TeamSettings(aircraft_id=f"a{k + 1}", url="udp:127.0.0.1:0", peers=["127.0.0.1:9"],
                                     separation=SeparationSettings(vertical_m=gap_m)) if shared else None
        settings = settings.model_copy(update={"link": link, "team": team_settings})
        if on_progress is not None and k == 0:
            on_progress(FlightProgress("warming up"))
        planner = LockstepPlanner(mission, settings.replanning.planner, clock)
        lock = _Lockstep(sitl, clock, planner, mission, options)
        store = RunStore.create(Path(settings.data_dir), {"mission": mission.name, "planner": options.planner,
                                                          "lockstep": True, "seed": options.seed, "aircraft": k + 1},
                                clock=clock.unix_s)
        sup = Supervisor(settings, mission, store=store, clock=clock, seed=options.seed + 1000 * k, worker=planner,
                         stop_requested=lock.stop, team_transmit=team_world.radio.transmit)
        aircraft = _Aircraft(sitl, sup, lock, planner, team_world)
        sup.open()
        sup.link.wait = aircraft.wait
        host, port = sup.feed.address
        sitl.send_frames_to(f"udp:{host}:{port}")
        return aircraft
    except BaseException:
        sitl.close()
        raise


def _loop(world: _World, on_progress) -> None:
    """Loop passes of each service in turn; a service waiting for its sockets steps the team (`_Aircraft.wait`)."""
    while any(a.running for a in world.fleet) and not world.over():
        for k, a in enumerate(world.fleet):
            if a.running:
                show = on_progress if k == 0 else None
                a.running = a.sup.run_once(lambda s, a=a, show=show: a.lock.on_step(s, show)) and a.sup.state is not State.DONE


def _team_flown_at(fleet: list[_Aircraft], t_s: float) -> float:
    return sum(a.lock.flown_at(t_s) for a in fleet)


def _team_result(fleet: list[_Aircraft], lead: _Aircraft, world: Mission, options: FlightOptions, team: TeamOptions,
                 radio: TeamRadio, keep: bool) -> FlightResult:
    targets, _, _ = read_truth(lead.sitl.settings.truth_log)
    frames, tracks, times = [], [], []
    for a in fleet:
        _, poses, f = read_truth(a.sitl.settings.truth_log)
        frames += f
        tracks.append(np.array([[p["east_m"], p["north_m"]] for p in poses]).reshape(-1, 2))
        times.append(np.array([p["t_s"] for p in poses], dtype=float))
    frames.sort(key=lambda f: f["t_s"])
    merge_m = lead.sup.settings.observations.confirm_merge_m
    confirmations: list[Confirmation] = []
    for c in sorted((c for a in fleet for c in a.lock.confirmations), key=lambda c: c.t_s):
        if all(math.hypot(c.east_m - o.east_m, c.north_m - o.north_m) > merge_m for o in confirmations):
            confirmations.append(replace(c, flown_m=round(_team_flown_at(fleet, c.t_s), 1)))
    max_posterior = np.max([a.lock.max_posterior for a in fleet], axis=0)
    sups = [a.sup for a in fleet]
    summary = {"aircraft": team.aircraft, "coordination": team.coordination, "loss": team.loss,
               "delay_s": team.delay_s, "planner": options.planner, "seed": options.seed,
               "radio": {"sent": radio.sent, "lost": radio.lost},
               "per_aircraft": [{"flown_m": round(s.odometer.flown_m, 1), "frames": s.counters.frames_applied,
                                 "peer_frames": s.counters.peer_frames, "plans": s.counters.plans,
                                 "plan_conflicts": s.counters.plan_conflicts, "state": s.state.value,
                                 "crash": a.lock.crash} for s, a in zip(sups, fleet)],
               "crash": next((a.lock.crash for a in fleet if a.lock.crash is not None), None),
               "lowest_agl_m": None}
    frames_own = sum(s.counters.frames_applied - s.counters.peer_frames for s in sups)
    return FlightResult(
        summary=summary, targets_en_m=targets.reshape(-1, 2), confirmations=tuple(confirmations),
        track_en_m=tracks[0], track_s=times[0], flown_m=sum(s.odometer.flown_m for s in sups),
        sim_s=lead.lock.clock(), replans=sum(s.counters.replans for s in sups),
        uploads=sum(s.counters.uploads for s in sups), frames=frames_own,
        entropy_reduction_bits=lead.sup.prior_entropy_bits - lead.sup.belief.entropy_bits(),
        prior=BeliefGrid.from_mission(world).prob, final_belief=lead.sup.belief.prob.copy(),
        plans_en_m=tuple(p for s in sups for p in s.plans),
        detections_en_m=np.array([d for s in sups for d in s.detections_en_m], dtype=float).reshape(-1, 2),
        iterations=(), run_dir=lead.sup.store.run_dir.parent if keep else None,
        confirmed=tuple(lead.sup.beliefs.confirmed_targets()),
        funnels=target_funnels(frames, len(targets), lambda t: _team_flown_at(fleet, t), max_posterior),
        tracks_en_m=tuple(tracks), tracks_s=tuple(times))
