"""The whole product on loopback: the JSBSim SITL in its own process, the service, the camera feed.

Each test flies a short search (3 km budget, the SITL at 10x) and injects one fault.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tigris_companion import geometry
from tigris_companion.config import load_mission
from tigris_companion.service.run_store import RunStore
from tigris_companion.service.planner_worker import PlannerWorker
from tigris_companion.service.settings import parse_settings
from tigris_companion.service.supervisor import State, Supervisor

from tests.service.sitl_flight import REPO, FirstPlanGate, Relay, Sitl, events, free_udp_port, settings_yaml, short_mission

pytestmark = pytest.mark.slow
WALL_LIMIT_S = 150.0


class Flight:
    """SITL + relay + an in-process Supervisor, with a hook called on every loop pass.

    The SITL starts in `fly`, once the service's planner worker has warmed up: its clock runs at
    10x the wall clock from its start, and a warm-up that outlasts the SITL's start-up (seconds
    more on a busy machine) would spend the flight loitering (4 s more let it confirm the target
    before the first plan).

    The relay repeats the service's first HEARTBEAT until the SITL answers, so the SITL, which
    answers only a peer it heard, sends its telemetry from its first simulated step on: without,
    that came at the service's next 1 Hz heartbeat, anywhere in the first 10 simulated seconds.

    `frames_from_first_plan`: the camera's frames reach the service only once the first plan was
    asked for (FirstPlanGate holds them until then). From the start the aircraft heads for the target,
    190 m ahead, and two of those frames confirm it: before the first plan, which then counts
    that likely target already and no detection triggers a replan; after it, the detection
    replan follows. Without the gate which one came first depended on the service's pace; with
    those frames dropped instead of held, on how the search's path later passed the target
    (3 of 14 flights in parallel runs went without a detection replan, one way or the other; 10
    of 10 had it, right after the first plan, with the frames held)."""

    def __init__(self, tmp_path, budget_m: float = 3000.0, frames_from_first_plan: bool = False, **settings_over):
        self.tmp = tmp_path
        self.mission_path = short_mission(tmp_path, budget_m)
        self.mission = load_mission(self.mission_path)
        self.obs_port = free_udp_port()
        self.gate = FirstPlanGate(self.obs_port) if frames_from_first_plan else None
        self.relay = Relay(repeat_until_answered=True)  # to the SITL once it runs
        self.data_dir = tmp_path / "runs"
        text = settings_yaml(self.mission_path, self.data_dir, self.relay.port, self.obs_port, **settings_over)
        self.settings = parse_settings(text, "test settings")
        self.store = RunStore.create(self.data_dir, {"mission": self.mission.name})
        self.worker = PlannerWorker(self.mission, self.settings.replanning.planner)  # warming up from now
        self.sup = Supervisor(self.settings, self.mission, store=self.store, seed=1, worker=self.worker,
                              stop_requested=lambda: time.monotonic() - self.t0 > WALL_LIMIT_S)

    def fly(self, hook=None) -> State:
        self.t0 = time.monotonic()

        def step(sup) -> None:
            if self.gate is not None and not self.gate.is_open and sup.state is not State.WAITING_FOR_VEHICLE:
                self.gate.open()  # the first plan was asked for in this pass
            if hook is not None:
                hook(sup)

        try:
            self.worker.warm.result(timeout=WALL_LIMIT_S)
            self.sitl = Sitl(self.mission_path, self.tmp, self.obs_port if self.gate is None else self.gate.port)
            self.relay.vehicle_port = self.sitl.port
            return self.sup.run(on_step=step)
        finally:
            self.sup.close()
            self.relay.close()
            if self.gate is not None:
                self.gate.close()
            if hasattr(self, "sitl"):
                self.sitl.close()

    def truth_track(self) -> np.ndarray:
        """(N, 3) east, north, vehicle Unix time of the SITL's true poses."""
        records = [json.loads(l) for l in self.sitl.truth_log.read_text().splitlines() if l.endswith("}")]
        frame = next(r for r in records if r["type"] == "frame")
        offset = frame["capture_time_unix_s"] - frame["t_s"]  # the SITL's vehicle clock: start + sim time
        return np.array([[r["east_m"], r["north_m"], r["t_s"] + offset] for r in records if r["type"] == "pose"])


def test_search_replans_after_a_detection_within_area_and_budget(tmp_path):
    flight = Flight(tmp_path, frames_from_first_plan=True)
    final = flight.fly()
    sup = flight.sup
    assert final is State.DONE, sup.summary()
    ev = events(flight.data_dir)
    replans = [e for e in ev if e["event"] == "state" and e["state"] == "REPLANNING"]
    assert any("likely target" in e["why"] for e in replans), [e["why"] for e in replans]
    assert sup.counters.uploads >= 2 and sup.counters.frames_applied > 100
    assert sup.belief.entropy_bits() < sup.prior_entropy_bits
    # Inside the area (with its margin) and within the budget, up to the moment the search ended.
    done_unix = next(e["vehicle_unix_s"] for e in ev if e["event"] == "finished")
    track = flight.truth_track()
    flown = track[track[:, 2] <= done_unix]
    outside = geometry.distance_outside_m(flight.mission.area_en_m, flown[:, 0], flown[:, 1])
    assert outside.max() <= flight.mission.area.margin_m + 30.0  # ~1.5 s of cross-track in a turn
    assert sup.odometer.flown_m <= flight.mission.vehicle.budget_m + 100.0  # one telemetry pass past the end
    assert (flight.store.run_dir / "finished.json").exists()


def test_link_cut_for_10_s_reconnects_and_reverifies(tmp_path):
    flight = Flight(tmp_path)
    cut = {"done": False}

    def hook(sup):
        if not cut["done"] and sup.state is State.SEARCHING and sup.counters.uploads >= 1:
            cut["done"] = True
            flight.relay.blackout(10.0)

    assert flight.fly(hook) is State.DONE
    kinds = [e["event"] for e in events(flight.data_dir)]
    assert "link_lost" in kinds and "link_restored" in kinds
    after = kinds[kinds.index("link_restored"):]
    assert "reverified" in after or "reverify_differs" in after
    assert flight.relay.dropped > 50


def test_operator_loiter_stops_commands_until_auto(tmp_path):
    flight = Flight(tmp_path, **{"replanning__period_s": 10.0, "replanning__min_interval_s": 2.0})
    script = {"step": 0, "t": 0.0}

    def hook(sup):
        now = time.monotonic()
        if script["step"] == 0 and sup.state is State.SEARCHING and sup.counters.uploads >= 1:
            flight.relay.gcs_set_mode(12)  # LOITER
            script.update(step=1, t=now, uploads=sup.counters.uploads)
        elif script["step"] == 1 and sup.operator_has_control and now - script["t"] > 4.0:
            assert sup.counters.uploads == script["uploads"], "uploaded while the operator had control"
            flight.relay.gcs_set_mode(10)  # back to AUTO
            script.update(step=2)

    assert flight.fly(hook) is State.DONE
    ev = events(flight.data_dir)
    kinds = [e["event"] for e in ev]
    assert "operator_took_control" in kinds and "operator_released" in kinds
    took, released = kinds.index("operator_took_control"), kinds.index("operator_released")
    assert "uploaded" not in kinds[took:released]
    assert "uploaded" in kinds[released:]  # it resumed
    assert script["step"] == 2


def test_flood_of_malformed_observations_is_counted_and_survived(tmp_path):
    flight = Flight(tmp_path)
    garbage = [b"{", b"\xff\xfe", b'{"version": 1}', json.dumps({"version": 1, "frame": {"capture_time_unix_s": "x"}}).encode(),
               json.dumps({"version": 1, "frame": {"capture_time_unix_s": float("nan"), "frame_id": 1, "camera_id": "c",
                                                   "detections": []}}).encode(), b"A" * 70000]
    sent = {"n": 0}
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def hook(sup):
        if sup.state is State.SEARCHING and sent["n"] < 3000:
            for _ in range(100):
                try:
                    sock.sendto(garbage[sent["n"] % len(garbage)], ("127.0.0.1", flight.obs_port))
                except OSError:
                    pass  # the 70 kB datagram is too large to send: the others still go
                sent["n"] += 1

    try:
        assert flight.fly(hook) is State.DONE
    finally:
        sock.close()
    counters = flight.sup.feed.counters
    assert counters.dropped_total >= 2000
    assert flight.sup.counters.frames_applied > 100  # real frames still got through


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _budget_on_disk_m(run_dir: Path) -> float:
    """The budget used as the service last wrote it (budget.json, replaced whole), 0 before any."""
    try:
        return float(json.loads((run_dir / "budget.json").read_text())["budget_used_m"])
    except (OSError, ValueError, KeyError):
        return 0.0


def test_sigkill_mid_search_restores_belief_budget_and_mission(tmp_path):
    """The service as its own process (`serve`), killed with SIGKILL and started again."""
    mission_path = short_mission(tmp_path, 4000.0)
    obs_port = free_udp_port()
    sitl = Sitl(mission_path, tmp_path, obs_port)
    data_dir = tmp_path / "runs"
    config = tmp_path / "companion.yaml"
    config.write_text(settings_yaml(mission_path, data_dir, sitl.port, obs_port))
    cmd = [sys.executable, "-m", "tigris_companion.cli", "serve", "--config", str(config)]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    try:
        with open(tmp_path / "serve1.log", "wb") as log1:
            first = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=log1)
            deadline = time.monotonic() + 90
            run_dir = None
            while time.monotonic() < deadline:  # mid-search: a verified mission, snapshots, some budget on disk
                run_dir = RunStore.current_run(data_dir)
                if (run_dir is not None and (run_dir / "verified_mission.json").exists()
                        and len(list((run_dir / "belief").glob("*.npz"))) >= 3 and _budget_on_disk_m(run_dir) > 0):
                    break
                time.sleep(0.2)
            assert run_dir is not None, "the service never verified a mission"
            children = _children(first.pid)
            assert children, "the service runs its planner in a worker process"
            first.send_signal(signal.SIGKILL)
            first.wait(10)
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline and any(_alive(pid) for pid in children):
                time.sleep(0.2)
            assert not any(_alive(pid) for pid in children), "the planner worker outlived the killed service"
        acked = [json.loads(l)["seq"] for l in (run_dir / "observations.jsonl").read_text().splitlines() if l.endswith("}")]
        with RunStore(run_dir) as reader:
            before = reader.restore()
        assert before.verified_mission is not None and before.budget_used_m > 0
        with open(tmp_path / "serve2.log", "wb") as log2:
            second = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=log2)
            try:
                code = second.wait(120)  # it finishes the search and exits by itself
            except subprocess.TimeoutExpired:
                second.send_signal(signal.SIGTERM)  # a graceful stop still exits 0
                code = second.wait(20)
        assert code == 0, (tmp_path / "serve2.log").read_text()[-2000:]
    finally:
        sitl.close()
    ev = [json.loads(l) for l in (run_dir / "events.jsonl").read_text().splitlines() if l.strip()]
    restored = [e for e in ev if e["event"] == "restored"]
    assert restored and restored[0]["flown_m"] >= before.budget_used_m - 1e-6
    # Every observation acknowledged before the kill is still in the log, with no gap in its seqs.
    seqs = [json.loads(l)["seq"] for l in (run_dir / "observations.jsonl").read_text().splitlines()]
    assert seqs[: len(acked)] == acked and seqs == list(range(len(seqs)))
    after_restart = ev[ev.index(restored[0]):]
    kinds = [e["event"] + ("" if e["event"] != "state" else ":" + e["state"]) for e in after_restart]
    assert "reverified" in kinds or "reverify_differs" in kinds, kinds[:40]
    assert any(e["event"] == "state" and e["state"] == "SEARCHING" for e in after_restart)
