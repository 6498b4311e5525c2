"""The whole SITL search with the run directory on a 2 MB filesystem that fills up mid-flight, then frees."""

from __future__ import annotations

import json
import os

import pytest

from tests.service.test_end_to_end import Flight
from tests.service.test_run_store_full_disk import _fill, _no_debris, tmpfs
from tigris_companion.service.supervisor import State

pytestmark = pytest.mark.slow


@pytest.fixture
def small_runs_dir(tmp_path):
    """tmp_path/runs as a 2 MB tmpfs, almost full from the start."""
    with tmpfs(tmp_path / "runs") as runs:
        filler = _fill(runs)
        with open(filler, "r+b") as f:
            f.truncate(os.path.getsize(filler) - (300 << 10))  # leave 300 kB: the disk fills during the search
        yield runs, filler


def test_search_flies_to_the_end_on_a_full_disk_and_catches_up(tmp_path, small_runs_dir):
    runs, filler = small_runs_dir
    flight = Flight(tmp_path)
    assert flight.data_dir == runs
    seen = {"degraded_at_upload": None, "freed": False}

    def hook(sup):
        if sup.store.degraded and seen["degraded_at_upload"] is None:
            seen["degraded_at_upload"] = sup.counters.uploads
        # two more uploads on the full disk, then space returns
        if seen["degraded_at_upload"] is not None and not seen["freed"] and sup.counters.uploads >= seen["degraded_at_upload"] + 2:
            filler.unlink()
            seen["freed"] = True

    final = flight.fly(hook)
    sup, store = flight.sup, flight.store
    assert final is State.DONE, sup.summary()
    assert seen["degraded_at_upload"] is not None and seen["freed"], "the disk never filled"
    assert not store.degraded  # caught up once space returned
    run = store.run_dir
    events = [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]
    changes = [e["degraded"] for e in events if e["event"] == "persistence"]  # the supervisor said so, in order
    assert changes[:2] == [True, False], changes
    assert (run / "finished.json").exists()
    observations = [json.loads(line) for line in (run / "observations.jsonl").read_text().splitlines()]
    assert [o["seq"] for o in observations] == list(range(len(observations)))  # nothing lost, nothing torn
    assert len(observations) == sup.counters.frames_applied
    events = [json.loads(line)["event"] for line in (run / "events.jsonl").read_text().splitlines()]
    assert "persistence_restored" in events and "finished" in events
    _no_debris(runs)
