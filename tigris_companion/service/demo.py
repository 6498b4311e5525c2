"""`tigris-companion demo`: the JSBSim SITL and the service on loopback, one whole search.

By default the flight is lock-step (closed_loop/lockstep.py): the SITL and the service share
one simulated clock in this process, joined by MAVLink on loopback UDP, a plan costs a fixed
simulated time and iteration budget, and the same options give the same `summary.json` on
any machine, as fast as the CPU allows. With `realtime` the SITL runs as its own process
(`tigris-companion sitl --speedup K`), exactly as an ArduPlane would run beside the service,
and planning takes wall-clock time. When the search is done the report folder gets the
pictures, a GeoJSON, the last mission as a `.plan` and `summary.json`, with the ground truth
of the SITL's truth log for comparison; wall-clock figures go under its `wall_clock` key.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tigris_companion.atomic import write_atomic
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.belief.reward import CONFIDENCE_THRESHOLD
from tigris_companion.closed_loop.planner import DEFAULT_ITERATIONS_PER_S, DEFAULT_PLANNING_LIMIT
from tigris_companion.config import Mission
from tigris_companion.errors import ExitCode, TigrisError
from tigris_companion.free_ports import free_udp_ports
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.progress import Progress
from tigris_companion.service.confirmed import ConfirmedTarget
from tigris_companion.service.report import write_report
from tigris_companion.service.run_store import RunStore
from tigris_companion.service.settings import parse_settings
from tigris_companion.service.supervisor import State, Supervisor

SITL_START_TIMEOUT_S = 60.0
TRUE_DETECTION_RADIUS_M = 100.0  # a placed detection this near a true target is drawn as true (1 degree of
# attitude error moves a ray meeting the ground 500 m away by up to about 50 m)


class DemoError(TigrisError):
    exit_code = ExitCode.FAILURE


@dataclass(frozen=True)
class DemoOptions:
    mission_path: Path
    out_dir: Path
    planner: str = "tigris"
    realtime: bool = False  # False: lock-step on the simulated clock; True: the SITL as a process at `speedup`
    speedup: str = "10"  # realtime only; planning runs on the wall clock: at "max" a plan would take minutes of flight
    seed: int = 0
    planning_limit: PlanningLimit = DEFAULT_PLANNING_LIMIT  # each plan's (lock-step: simulated; realtime: wall clock)
    iterations_per_s: float = DEFAULT_ITERATIONS_PER_S  # lock-step planner iterations per simulated second
    wall_limit_s: float = 900.0  # realtime only: give up after this long
    sim_limit_s: float | None = None  # stop the search after this much simulated time
    replan_period_s: float = 60.0
    targets: int | None = 1  # one missing hiker, drawn from the prior; None: a Bernoulli draw per cell


PLANNED_ONCE = ("lawnmower", "survey", "tigris-once")  # flown as planned at take-off, never replanned


def settings_text(planner: str, limit: PlanningLimit, replan_period_s: float, mission_file: str, mavlink_url: str,
                  observations_url: str, data_dir: Path, reuse_tree: bool = True) -> str:
    """Service settings for flying the local SITL (like deploy/companion-sitl.yaml).

    `tigris-once` is TIGRIS with every replan trigger off (what replanning on observations is worth).
    """
    once = planner in PLANNED_ONCE
    return f"""
link:
  url: {mavlink_url}
  autopilot: ardupilot
  link_timeout_s: 5.0
mission_file: {json.dumps(mission_file)}
data_dir: {json.dumps(str(data_dir.resolve()))}
observations:
  url: {observations_url}
replanning:
  planner: {"tigris" if planner == "tigris-once" else planner}
  period_s: {"null" if once else replan_period_s}
  min_interval_s: 20.0
  on_detection: {"false" if once else "true"}
  entropy_drop_bits: {"null" if once else 25.0}
  planning_time_s: {json.dumps(limit.time_s)}
  planning_iterations: {json.dumps(limit.iterations)}
  upload_time_s: 2.0
  reuse_tree: {"true" if reuse_tree else "false"}
control:
  may_set_auto: true
  end_action: loiter
"""


def read_truth(path: Path) -> tuple[np.ndarray, list[dict], list[dict]]:
    """(targets (K, 2) east/north, poses, frames) from the SITL's truth log."""
    targets = np.empty((0, 2))
    poses, frames = [], []
    if not path.exists():
        return targets, poses, frames
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue  # the SITL was stopped mid-line
        if rec.get("type") == "targets" and rec["east_m"]:
            targets = np.column_stack([rec["east_m"], rec["north_m"]])
        elif rec.get("type") == "pose":
            poses.append(rec)
        elif rec.get("type") == "frame":
            frames.append(rec)
    return targets, poses, frames


def summarize(sup: Supervisor, targets: np.ndarray, truth_frames: list[dict],
              start_unix_s: float | None) -> dict:
    """The numbers a search is judged by: targets found, time to first detection, entropy, distance.

    A target is *detected* when the camera reported it at least once, and *found* when a confirmed
    target of the final belief (P >= confirm_threshold) lies within TRUE_DETECTION_RADIUS_M of it:
    the service would send a team there. (Its own cell need not be the one: geolocation errs.)
    """
    detected = sorted({t["target"] for f in truth_frames for t in f.get("truth", []) if t["target"] >= 0})
    confirmed = np.array([[c.east_m, c.north_m] for c in sup.beliefs.confirmed_targets()]).reshape(-1, 2)
    found = len({int(k) for k in nearest_targets(confirmed, targets) if k >= 0})
    first = next((f for f in truth_frames if any(t["target"] >= 0 for t in f.get("truth", []))), None)
    t0 = truth_frames[0]["capture_time_unix_s"] if truth_frames else start_unix_s
    s = sup.summary()
    s.update({
        "planner": sup.settings.replanning.planner,
        "targets_total": int(len(targets)),
        "targets_detected": len(detected),
        "targets_found": found,
        "likely_target_cells": int(np.count_nonzero(sup.belief.prob[sup.belief.inside] >= CONFIDENCE_THRESHOLD)),
        "time_to_first_detection_s": None if first is None or t0 is None else round(first["capture_time_unix_s"] - t0, 1),
        "false_detections": sum(1 for f in truth_frames for t in f.get("truth", []) if t["target"] < 0),
        "true_detections": sum(1 for f in truth_frames for t in f.get("truth", []) if t["target"] >= 0),
        "plan_iterations": plan_iterations(sup.store.run_dir / "events.jsonl"),
        "entropy_reduction_bits": round(sup.prior_entropy_bits - sup.belief.entropy_bits(), 2),
        "entropy_over_time": [{"t_s": round(t - (t0 or t), 1), "entropy_bits": round(h, 2)} for t, h in sup.entropy_track],
    })
    return s


def plan_iterations(events_path: Path) -> list[int]:
    """The iteration count of each plan of the flight, in order, from the event log."""
    counts = []
    for line in events_path.read_text().splitlines() if events_path.exists() else []:
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if rec.get("event") == "planned":
            counts.append(int(rec["iterations"]))
    return counts


def nearest_targets(points_en_m: np.ndarray, targets_en_m: np.ndarray, radius_m: float = TRUE_DETECTION_RADIUS_M) -> np.ndarray:
    """Per point, the index of the nearest true target within `radius_m` [m], or -1: the truth rule of
    the report's true detections, the summary's found targets and the campaign's true confirmations."""
    points, targets = np.asarray(points_en_m, dtype=float).reshape(-1, 2), np.asarray(targets_en_m, dtype=float).reshape(-1, 2)
    if not len(points) or not len(targets):
        return np.full(len(points), -1, dtype=np.int64)
    d = np.linalg.norm(points[:, None, :] - targets[None, :, :], axis=-1)
    nearest = d.argmin(axis=1)
    return np.where(d[np.arange(len(points)), nearest] <= radius_m, nearest, -1)


def near_a_target(points_en_m: np.ndarray, targets_en_m: np.ndarray, radius_m: float = TRUE_DETECTION_RADIUS_M) -> np.ndarray:
    """Per point, whether a true target lies within `radius_m` [m]: the report's true detections."""
    return nearest_targets(points_en_m, targets_en_m, radius_m) >= 0


def run_demo(opts: DemoOptions, mission: Mission) -> dict:
    """Fly one search in SITL; write the report folder; return the summary."""
    out = opts.out_dir
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    return (_realtime if opts.realtime else _lockstep)(opts, mission)


def _lockstep(opts: DemoOptions, mission: Mission) -> dict:
    from tigris_companion.closed_loop.lockstep import FlightOptions, fly  # imports the SITL: the [sitl] extra

    flight = FlightOptions(planner=opts.planner, seed=opts.seed, targets=opts.targets,
                           planning_limit=opts.planning_limit, iterations_per_s=opts.iterations_per_s,
                           replan_period_s=opts.replan_period_s, sim_limit_s=opts.sim_limit_s, out_dir=opts.out_dir,
                           mission_file=str(opts.mission_path.resolve()))
    wall0, cpu0 = time.monotonic(), time.process_time()
    with Progress(f"demo ({opts.planner}, lock-step)", total=mission.vehicle.budget_m, unit="m") as bar:
        result = fly(mission, flight, on_progress=bar.fraction)
    summary = dict(result.summary, wall_clock={"elapsed_s": round(time.monotonic() - wall0, 1),
                                               "cpu_s": round(time.process_time() - cpu0, 1)})
    final = BeliefGrid.from_mission(mission)
    final.prob[:] = result.final_belief
    _write_outputs(opts, mission, summary, final, result.track_en_m, list(result.plans_en_m), result.detections_en_m,
                   result.targets_en_m, result.last_mission_plan, list(result.confirmed))
    return summary


def _realtime(opts: DemoOptions, mission: Mission) -> dict:
    out = opts.out_dir
    mav_port, obs_port = free_udp_ports(2)
    truth_log = out / "truth.jsonl"
    sitl_cmd = [sys.executable, "-m", "tigris_companion.cli", "sitl", "--mission", str(opts.mission_path),
                "--mavlink", f"udpin:127.0.0.1:{mav_port}", "--observations", f"udp:127.0.0.1:{obs_port}",
                "--speedup", opts.speedup, "--seed", str(opts.seed), "--truth-log", str(truth_log)]
    if opts.targets is not None:
        sitl_cmd += ["--targets", str(opts.targets)]
    settings = parse_settings(settings_text(opts.planner, opts.planning_limit, opts.replan_period_s,
                                            str(opts.mission_path.resolve()), f"udpout:127.0.0.1:{mav_port}",
                                            f"udp:127.0.0.1:{obs_port}", out / "run"), source="demo settings")
    store = RunStore.create(Path(settings.data_dir), {"mission": mission.name, "planner": opts.planner, "demo": True})
    with open(out / "sitl.log", "wb") as sitl_log:
        sitl = subprocess.Popen(sitl_cmd, stdout=sitl_log, stderr=subprocess.STDOUT)
        wall0 = time.monotonic()
        sup = Supervisor(settings, mission, store=store, seed=opts.seed,
                         stop_requested=lambda: time.monotonic() - wall0 > opts.wall_limit_s or sitl.poll() is not None)
        start_unix: list[float] = []
        try:
            with Progress(f"demo ({opts.planner})", total=mission.vehicle.budget_m, unit="m") as bar:
                def show(s: Supervisor) -> None:
                    newest = s.history.newest_unix_s
                    if newest is not None and not start_unix:
                        start_unix.append(newest)
                    sim = 0.0 if newest is None else newest - start_unix[0]
                    bar.fraction(s.odometer.flown_m / mission.vehicle.budget_m)
                    bar.describe(f"demo ({opts.planner}) t={sim:6.0f}s {s.state.value:<11} det={s.counters.detections}")
                    if opts.sim_limit_s is not None and sim > opts.sim_limit_s and s.state is State.SEARCHING:
                        s.finish("simulated time limit")
                final = sup.run(on_step=show)
        finally:
            sup.close()
            sitl.terminate()
            try:
                sitl.wait(10)
            except subprocess.TimeoutExpired:
                sitl.kill()
    if final is not State.DONE:
        raise DemoError(f"the search stopped in {final.value} (see {out / 'sitl.log'} and {store.run_dir / 'events.jsonl'})")
    targets, poses, frames = read_truth(truth_log)
    summary = summarize(sup, targets, frames, start_unix[0] if start_unix else None)
    if opts.planner == "tigris-once":
        summary["planner"] = opts.planner
    summary["wall_clock"] = {"elapsed_s": round(time.monotonic() - wall0, 1), "speedup": opts.speedup}
    track = np.array([[p["east_m"], p["north_m"]] for p in poses]) if poses else np.empty((0, 2))
    detections = np.array(sup.detections_en_m) if sup.detections_en_m else np.empty((0, 2))
    _write_outputs(opts, mission, summary, sup.belief, track, sup.plans, detections, targets, sup.last_mission_plan,
                   sup.beliefs.confirmed_targets())
    return summary


def _write_outputs(opts: DemoOptions, mission: Mission, summary: dict, final: BeliefGrid, track_en_m: np.ndarray,
                   plans: list[np.ndarray], detections_en_m: np.ndarray, targets_en_m: np.ndarray,
                   last_mission_plan: Path | None, confirmed: list[ConfirmedTarget]) -> None:
    """The report folder: report.png, report.geojson, last-mission.plan, summary.json."""
    out = opts.out_dir
    write_report(out, mission, BeliefGrid.from_mission(mission), final, track_en_m, plans, detections_en_m, targets_en_m,
                 f"{mission.name}: {opts.planner}, {summary['targets_found']}/{summary['targets_total']} targets found, "
                 f"{len(summary['confirmed_targets'])} confirmed, entropy -{summary['entropy_reduction_bits']:.0f} bit",
                 detection_true=near_a_target(detections_en_m, targets_en_m),
                 confirmed=confirmed)
    if last_mission_plan is not None:
        shutil.copy(last_mission_plan, out / "last-mission.plan")
    write_atomic(out / "summary.json", (json.dumps(summary, indent=1) + "\n").encode())
