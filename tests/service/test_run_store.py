"""Run store: atomic snapshots, fsynced logs, and restore after a real SIGKILL mid-write."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.service.run_store_child import ITEMS, SHAPE, fill
from tigris_companion.autopilot.messages import MissionItem
from tigris_companion.belief.grid import BeliefGrid, GridGeometry
from tigris_companion.service.run_store import RunStore, RunStoreError

CHILD = Path(__file__).with_name("run_store_child.py")
HOME = (39.7, -74.6, 20.0)


def small_grid(n=4) -> BeliefGrid:
    geom = GridGeometry((0.0, 0.0), 10.0, (n, n))
    east, north = geom.centres_en_m()
    return BeliefGrid(geom, np.ones(geom.size, dtype=bool), np.full(geom.size, 0.2), east, north)


class Wall:
    def __init__(self):
        self.t = 1_765_609_200.0

    def __call__(self):
        self.t += 1.0
        return self.t


def test_layout_and_restore_in_process(tmp_path):
    data = tmp_path / "data"
    store = RunStore.create(data, {"mission_name": "m"}, clock=Wall())
    assert RunStore.current_run(data) == store.run_dir
    assert json.loads((store.run_dir / "run.json").read_text())["mission_name"] == "m"
    b = small_grid()
    assert store.append_observations([{"a": 1}, {"a": 2}]) == [0, 1]
    b.prob[3] = 0.9
    store.save_belief(b, applied_through_seq=1, budget_used_m=120.0)
    assert store.append_observation({"a": 3}) == 2
    store.record_budget(150.0)
    plan = store.save_plan({"format": "tigris-companion/plan", "planner": "tigris"})
    items = [MissionItem(seq=0, command=16, x=397000000, y=-746000000, z=0.0),
             MissionItem(seq=1, command=16, x=397010000, y=-746010000, z=120.0)]
    unverified = store.save_mission(items[:1], kind="ardupilot", home=HOME, cruise_speed_m_s=20.0, verified=False)
    mission = store.save_mission(items, kind="ardupilot", home=HOME, cruise_speed_m_s=20.0, verified=True)
    store.save_mission(items[:1], kind="ardupilot", home=HOME, cruise_speed_m_s=20.0, verified=False)  # failed upload
    store.event("state", to="SEARCHING")
    store.close()
    assert plan.name == "plan-0001.json" and unverified.name == "mission-0001.plan"
    assert json.loads(mission.read_text())["mission"]["items"][0]["command"] == 16  # QGC .plan via export.py

    store2, r = RunStore.resume_or_create(data, {"mission_name": "m"})
    assert store2.run_dir == store.run_dir
    assert r.snapshot == 1 and r.applied_through_seq == 1 and r.belief_prob[3] == 0.9
    assert r.budget_used_m == 150.0  # budget.json is newer than the snapshot
    assert r.verified_mission == items and r.verified_mission_file == mission
    assert [o["seq"] for o in r.observations] == [2] and r.observations[0]["a"] == 3
    assert (r.plans, r.missions, r.events) == (1, 3, 1)
    fresh = small_grid()
    assert r.apply_to(fresh) and fresh.prob[3] == 0.9
    with pytest.raises(RunStoreError, match="does not match"):
        r.apply_to(small_grid(5))
    assert store2.append_observation({"a": 4}) == 3  # seqs continue
    store2.finish({"targets_found": 1})
    store2.close()
    assert RunStore.current_run(data) is None
    store3, r3 = RunStore.resume_or_create(data, {"mission_name": "m"})  # a finished run is not resumed
    assert r3 is None and store3.run_dir != store.run_dir
    store3.close()


def test_torn_tail_and_leftover_tmp_are_ignored(tmp_path):
    store = RunStore.create(tmp_path, {}, clock=Wall())
    store.append_observations([{"a": 1}, {"a": 2}])
    store.save_belief(small_grid(), applied_through_seq=-1, budget_used_m=0.0)
    store.close()
    with open(store.run_dir / "observations.jsonl", "ab") as f:
        f.write(b'{"seq": 2, "a": ')  # the crash hit mid-line
    tmp = store.run_dir / "belief" / ".belief-000002.npz.tmp"
    tmp.write_bytes(b"PK\x03\x04 half a zip")
    store2, r = RunStore.resume_or_create(tmp_path, {})
    assert [o["seq"] for o in r.observations] == [0, 1]
    assert r.snapshot == 1
    assert not tmp.exists()  # crash debris is removed on reopening
    assert store2.append_observation({"a": 3}) == 2
    store2.close()
    lines = (store.run_dir / "observations.jsonl").read_text().splitlines()
    assert [json.loads(line)["seq"] for line in lines] == [0, 1, 2]


def test_restore_of_an_empty_run(tmp_path):
    store = RunStore.create(tmp_path, {})
    r = store.restore()
    assert r.belief_prob is None and r.applied_through_seq == -1 and r.budget_used_m == 0.0
    assert r.verified_mission is None and r.observations == []
    assert not r.apply_to(small_grid())
    store.close()


def test_unwritable_data_dir_is_a_named_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.raises(RunStoreError, match="cannot create"):
        RunStore.create(blocker / "data", {})


def _run_child_until(data: Path, acks_wanted: int, mid_snapshot: bool) -> dict:
    """Start the child, SIGKILL it once it has acknowledged `acks_wanted` batches; return what it printed.

    mid_snapshot: kill while the child is writing an 8 MB snapshot: once it says it starts one,
    wait for its temporary file to appear.
    """
    old_tmps = set(data.glob("*/belief/.belief-*.tmp"))
    proc = subprocess.Popen([sys.executable, str(CHILD), str(data)], stdout=subprocess.PIPE, text=True)
    seen = {"ack": [], "budget": [], "snap": [], "snapping": [], "start": []}
    deadline = time.monotonic() + 60.0
    try:
        for line in proc.stdout:
            kind, value = line.split()
            seen[kind].append(float(value) if kind == "budget" else int(value))
            due = len(seen["ack"]) >= acks_wanted and (not mid_snapshot or kind == "snapping")
            if due or time.monotonic() > deadline:
                break
        if mid_snapshot:
            while not set(data.glob("*/belief/.belief-*.tmp")) - old_tmps and time.monotonic() < deadline:
                pass
        os.kill(proc.pid, signal.SIGKILL)
        rest, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    for line in rest.splitlines():  # printed (so acknowledged) before the kill landed
        kind, value = line.split()
        seen[kind].append(float(value) if kind == "budget" else int(value))
    assert proc.returncode == -signal.SIGKILL
    return seen


def test_sigkill_mid_write_loses_nothing_acknowledged(tmp_path):
    data = tmp_path / "data"
    expected_next = 0
    cut_snapshots = 0
    for acks_wanted, mid_snapshot in ((9, False), (23, True), (14, False), (8, True)):
        seen = _run_child_until(data, acks_wanted, mid_snapshot)
        assert seen["start"] == [expected_next]  # the child resumed with the next seq
        run_dir = RunStore.current_run(data)
        cut_snapshots += bool(list(run_dir.glob("belief/.belief-*.tmp")))
        store = RunStore(run_dir)
        r = store.restore()
        store.close()
        acked = max(seen["ack"])
        # Every acknowledged observation is in the snapshot or replayable after it, in order, without holes.
        replay = [o["seq"] for o in r.observations]
        assert replay == list(range(r.applied_through_seq + 1, r.applied_through_seq + 1 + len(replay)))
        assert acked <= (replay[-1] if replay else r.applied_through_seq)
        # The snapshot is whole and is the one it claims to be.
        if seen["snap"]:
            assert r.applied_through_seq >= max(seen["snap"])
            assert r.belief_prob.shape == (SHAPE[0] * SHAPE[1],)
            assert np.all(r.belief_prob == fill(r.applied_through_seq))
        assert r.budget_used_m >= max(seen["budget"])
        assert r.verified_mission == ITEMS
        expected_next = (replay[-1] if replay else r.applied_through_seq) + 1
    assert cut_snapshots >= 1  # at least one kill really landed inside a snapshot write
