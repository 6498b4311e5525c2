"""A full disk makes the run store degraded, never fatal: on a real 2 MB tmpfs (as root), and by simulated ENOSPC."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tests.service.test_run_store import HOME, Wall, small_grid
from tigris_companion.autopilot.messages import MissionItem
from tigris_companion.service import run_store as run_store_module
from tigris_companion.service.run_store import STATUSTEXT_CHARS, RunStore

ITEMS = [MissionItem(seq=0, command=16, frame=0, x=397000000, y=-746000000, z=20.0)]


@contextlib.contextmanager
def tmpfs(mountpoint: Path, size: str = "2m"):
    """``mountpoint`` (created) as a small tmpfs while the block runs (needs root: CI and the
    development machines run as root; the simulated-ENOSPC tests cover the same paths without it)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root; test_simulated_enospc_* cover the same paths without it")
    mountpoint.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mountpoint)], check=True)
    try:
        yield mountpoint
    finally:
        subprocess.run(["umount", "-l", str(mountpoint)], check=True)


@pytest.fixture
def small_fs(tmp_path):
    """A 2 MB tmpfs mounted under tmp_path."""
    with tmpfs(tmp_path / "small") as mnt:
        yield mnt


def _fill(directory: Path) -> Path:
    """Write a filler file until the filesystem says ENOSPC; returns it (delete it to free the space)."""
    filler = directory / "filler"
    with open(filler, "wb", buffering=0) as f:
        chunk = b"\0" * 4096
        try:
            while True:
                f.write(chunk)
        except OSError as err:
            assert err.errno == errno.ENOSPC
    return filler


def _no_debris(root: Path) -> None:
    assert not [p for p in root.rglob(".*.tmp")], "temporary files left behind"
    for log in root.rglob("*.jsonl"):
        data = log.read_bytes()
        assert data == b"" or data.endswith(b"\n"), f"{log} ends in a torn line"
        [json.loads(line) for line in data.splitlines()]


def _big_grid():
    return small_grid(200)  # 40,000 cells: a 320 kB snapshot


def _exercise_full_disk(data: Path, fill) -> None:
    """Everything a flight writes, on a disk that fills and frees; `fill()` returns a callable that frees it."""
    clock = Wall()
    store = RunStore.create(data, {"mission": "m"}, clock=clock)
    store.save_mission(ITEMS, kind="ardupilot", home=HOME, cruise_speed_m_s=20.0, verified=True)
    seqs = store.append_observations([{"frame": k} for k in range(3)])
    assert not store.degraded and store.health_changes() == []

    free = fill()
    belief = _big_grid()
    seqs += store.append_observations([{"frame": k, "pad": "x" * 300} for k in range(3, 50)])
    store.save_belief(belief, applied_through_seq=seqs[-1], budget_used_m=12.0)
    store.record_budget(15.0)
    store.save_plan({"plan": list(range(5000))})
    store.event("tick")
    assert store.degraded
    (change,) = store.health_changes()
    assert change.degraded and "ENOSPC" in change.text and len(change.text) <= STATUSTEXT_CHARS
    _no_debris(data)

    free()
    clock.t += 2 * run_store_module.RETRY_S
    store.event("after")
    assert not store.degraded
    (change,) = store.health_changes()
    assert not change.degraded and "caught up" in change.text
    store.close()

    r = RunStore(store.run_dir).restore()
    assert r.budget_used_m == 15.0 and r.verified_mission == ITEMS
    assert r.applied_through_seq == seqs[-1] and np.all(r.belief_prob == belief.prob)
    assert (store.run_dir / "plans" / "plan-0001.json").exists()
    events = [json.loads(line)["event"] for line in (store.run_dir / "events.jsonl").read_text().splitlines()]
    assert events == ["tick", "after", "persistence_restored"]  # the one that found space, then the note
    _no_debris(data)


def test_full_tmpfs_degrades_and_catches_up(small_fs):
    def fill():
        filler = _fill(small_fs)
        return filler.unlink

    _exercise_full_disk(small_fs / "data", fill)


def test_restart_on_a_full_tmpfs_still_runs(small_fs):
    """Both a resumed run and a brand-new run open on a disk with no byte free."""
    data = small_fs / "data"
    first = RunStore.create(data, {"mission": "m"}, clock=Wall())
    first.append_observations([{"frame": 1}])
    first.close()
    filler = _fill(small_fs)
    resumed, restored = RunStore.resume_or_create(data, {"mission": "m"}, clock=Wall())
    assert restored is not None and [o["frame"] for o in restored.observations] == [1]
    assert resumed.append_observations([{"frame": 2}]) == [1]
    resumed.save_belief(_big_grid(), applied_through_seq=1, budget_used_m=0.0)
    assert resumed.degraded
    resumed.close()  # does not raise

    clock = Wall()
    fresh = RunStore.create(small_fs / "other", {"mission": "m"}, clock=clock)  # cannot write run.json
    assert fresh.degraded and RunStore.current_run(small_fs / "other") is None
    fresh.append_observations([{"frame": 3}])
    filler.unlink()
    clock.t += 2 * run_store_module.RETRY_S
    fresh.event("space")
    assert not fresh.degraded and json.loads((fresh.run_dir / "run.json").read_text())["mission"] == "m"
    assert RunStore.current_run(small_fs / "other") == fresh.run_dir
    fresh.close()
    _no_debris(small_fs)


def simulate_enospc(monkeypatch) -> dict:
    """Every write syscall fails with ENOSPC while the returned ``{"on": ...}`` is on (no tmpfs needed)."""
    full = {"on": False}
    real_write, real_open = os.write, open

    def write(fd, data):
        if full["on"]:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)

    def open_(file, mode="r", *args, **kwargs):
        if full["on"] and "w" in mode:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_open(file, mode, *args, **kwargs)

    monkeypatch.setattr(os, "write", write)
    monkeypatch.setattr("builtins.open", open_)
    return full


def test_simulated_enospc_degrades_and_catches_up(tmp_path, monkeypatch):
    """The same flow where no tmpfs can be mounted: every write syscall fails with ENOSPC while 'full'."""
    full = simulate_enospc(monkeypatch)

    def fill():
        full["on"] = True
        return lambda: full.update(on=False)

    _exercise_full_disk(tmp_path / "data", fill)


def test_snapshots_are_pruned_but_one_per_plan_is_kept(tmp_path):
    store = RunStore.create(tmp_path, {}, clock=Wall())
    belief = small_grid()
    for k in range(1, 21):
        store.save_belief(belief, applied_through_seq=k, budget_used_m=float(k))
        if k % 5 == 0:
            store.save_plan({"k": k})
    names = sorted(p.name for p in (store.run_dir / "belief").iterdir())
    assert names == ["belief-000005.plan.npz", "belief-000010.plan.npz", "belief-000015.plan.npz",
                     "belief-000018.npz", "belief-000019.npz", "belief-000020.npz", "belief-000020.plan.npz"]
    store.close()
    reopened = RunStore(store.run_dir)
    assert reopened.restore().applied_through_seq == 20
    reopened.close()
