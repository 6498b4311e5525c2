"""`tigris-companion demo`: the JSBSim SITL and the service on loopback, one whole search.

By default the flight is lock-step (closed_loop/lockstep.py): the SITL and the service share
one simulated clock in this process, joined by MAVLink on loopback UDP, a plan costs a fixed
simulated time and iteration count, and the same options give the same `summary.json` on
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
from tigris_companion.closed_loop.planner import DEFAULT_ITERATIONS_PER_S, DEFAULT_PLANNING_LIMIT
from tigris_companion.config import Mission
from tigris_companion.errors import ExitCode, TigrisError
from tigris_companion.free_ports import free_udp_ports
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.planners import arm_mission
from tigris_companion.progress import Progress
from tigris_companion.service.confirmed import ConfirmedTarget
from tigris_companion.service.flight_summary import near_a_target, read_truth, summarize
from tigris_companion.service.report import write_report
from tigris_companion.service.run_store import RunStore
from tigris_companion.service.settings import check_against_mission
from tigris_companion.service.sitl_settings import sitl_settings
from tigris_companion.service.supervisor import State, Supervisor

SITL_START_TIMEOUT_S = 60.0


class DemoError(TigrisError):
    exit_code = ExitCode.FAILURE


@dataclass(frozen=True)
class DemoOptions:
    mission_path: Path
    out_dir: Path
    planner: str = "tigris"  # an arm (planning/planners.py): a planner, NAME-once or NAME+find
    realtime: bool = False  # False: lock-step on the simulated clock; True: the SITL as a process at `speedup`
    speedup: str = "10"  # realtime only; planning runs on the wall clock: at "max" a plan would take minutes of flight
    seed: int = 0
    planning_limit: PlanningLimit = DEFAULT_PLANNING_LIMIT  # each plan's (lock-step: simulated; realtime: wall clock)
    iterations_per_s: float = DEFAULT_ITERATIONS_PER_S  # lock-step planner iterations per simulated second
    wall_limit_s: float = 900.0  # realtime only: give up after this long
    sim_limit_s: float | None = None  # stop the search after this much simulated time
    replan_period_s: float = 60.0
    targets: int | None = 1  # one missing hiker, drawn from the prior; None: a Bernoulli draw per cell
    aircraft: int = 1  # lock-step only: a team of this many, sharing frames and plans (closed_loop/team_flight.py)
    team_loss: float = 0.0  # each datagram between them lost with this probability
    team_delay_s: float = 0.0  # and delivered this much later [s]


def run_demo(opts: DemoOptions, mission: Mission) -> dict:
    """Fly one search in SITL; write the report folder; return the summary."""
    out = opts.out_dir
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    return (_realtime if opts.realtime else _lockstep)(opts, mission)


def _lockstep(opts: DemoOptions, mission: Mission) -> dict:
    from tigris_companion.closed_loop.lockstep import FlightOptions, FlightProgress, fly  # the SITL: [sitl] extra
    from tigris_companion.closed_loop.team_flight import TeamOptions, fly_team

    flight = FlightOptions(planner=opts.planner, seed=opts.seed, targets=opts.targets,
                           planning_limit=opts.planning_limit, iterations_per_s=opts.iterations_per_s,
                           replan_period_s=opts.replan_period_s, sim_limit_s=opts.sim_limit_s, out_dir=opts.out_dir,
                           mission_file=str(opts.mission_path.resolve()))
    wall0, cpu0 = time.monotonic(), time.process_time()
    with Progress(f"demo ({opts.planner}, lock-step)", total=mission.vehicle.budget_m, unit="m") as bar:
        def show(p: FlightProgress) -> None:
            bar.fraction(p.flown_m / p.budget_m)
            bar.describe(f"demo ({opts.planner}) {p.line()}", refresh=p.stage == "warming up")

        if opts.aircraft == 1:
            result = fly(mission, flight, on_progress=show)
        else:
            result = fly_team(mission, flight, TeamOptions(opts.aircraft, "shared", opts.team_loss, opts.team_delay_s),
                              on_progress=show)
    summary = dict(result.summary, wall_clock={"elapsed_s": round(time.monotonic() - wall0, 1),
                                               "cpu_s": round(time.process_time() - cpu0, 1)})
    if opts.aircraft > 1:
        found = {c.true_target for c in result.confirmations if c.true_target >= 0}
        first_seen = min((f.first_detection_t_s for f in result.funnels), default=float("nan"))
        summary.update(targets_found=len(found), targets_total=len(result.targets_en_m),
                       targets_detected=sum(f.true_detections > 0 for f in result.funnels),
                       likely_target_cells=int((result.final_belief >= 0.5).sum()),
                       time_to_first_detection_s=None if first_seen != first_seen else first_seen,
                       confirmed_targets=[c.__dict__ for c in result.confirmations],
                       entropy_reduction_bits=round(result.entropy_reduction_bits, 3), flown_m=round(result.flown_m, 1),
                       replans=result.replans, uploads=result.uploads, detections=len(result.detections_en_m))
    final = BeliefGrid.from_mission(mission)
    final.prob[:] = result.final_belief
    _write_outputs(opts, mission, summary, final, result.track_en_m, list(result.plans_en_m), result.detections_en_m,
                   result.targets_en_m, result.last_mission_plan, list(result.confirmed), result.tracks_en_m)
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
    settings = sitl_settings(opts.planner, opts.planning_limit, opts.replan_period_s, str(opts.mission_path.resolve()),
                             f"udpout:127.0.0.1:{mav_port}", f"udp:127.0.0.1:{obs_port}", out / "run")
    check_against_mission(settings, mission, "demo")  # on the wall clock a plan needs a planning time
    store = RunStore.create(Path(settings.data_dir), {"mission": mission.name, "planner": opts.planner, "demo": True})
    with open(out / "sitl.log", "wb") as sitl_log:
        sitl = subprocess.Popen(sitl_cmd, stdout=sitl_log, stderr=subprocess.STDOUT)
        wall0 = time.monotonic()
        sup = Supervisor(settings, arm_mission(mission, opts.planner), store=store, seed=opts.seed,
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
    summary["planner"] = opts.planner
    summary["wall_clock"] = {"elapsed_s": round(time.monotonic() - wall0, 1), "speedup": opts.speedup}
    track = np.array([[p["east_m"], p["north_m"]] for p in poses]) if poses else np.empty((0, 2))
    detections = np.array(sup.detections_en_m) if sup.detections_en_m else np.empty((0, 2))
    _write_outputs(opts, mission, summary, sup.belief, track, sup.plans, detections, targets, sup.last_mission_plan,
                   sup.beliefs.confirmed_targets())
    return summary


def _write_outputs(opts: DemoOptions, mission: Mission, summary: dict, final: BeliefGrid, track_en_m: np.ndarray,
                   plans: list[np.ndarray], detections_en_m: np.ndarray, targets_en_m: np.ndarray,
                   last_mission_plan: Path | None, confirmed: list[ConfirmedTarget],
                   tracks_en_m: tuple[np.ndarray, ...] = ()) -> None:
    """The report folder: report.png, report.geojson, last-mission.plan, summary.json."""
    out = opts.out_dir
    write_report(out, mission, BeliefGrid.from_mission(mission), final, track_en_m, plans, detections_en_m, targets_en_m,
                 f"{mission.name}: {opts.planner}{f' x{opts.aircraft}' if opts.aircraft > 1 else ''}, {summary['targets_found']}/{summary['targets_total']} targets found, "
                 f"{len(summary['confirmed_targets'])} confirmed, entropy -{summary['entropy_reduction_bits']:.0f} bit",
                 detection_true=near_a_target(detections_en_m, targets_en_m),
                 confirmed=confirmed, tracks_en_m=tracks_en_m)
    if last_mission_plan is not None:
        shutil.copy(last_mission_plan, out / "last-mission.plan")
    write_atomic(out / "summary.json", (json.dumps(summary, indent=1) + "\n").encode())
