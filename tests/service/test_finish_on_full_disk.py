"""A search that ends DONE on a disk that stays full (issue 24, section 4): finished.json cannot be written.

What the operator gets instead: the service still exits 0 (DONE); the journal holds one ERROR
line with the run's summary as one JSON line (what finished.json would hold) and where the
events written before are; the ground station hears a STATUSTEXT saying so; and the run is not
resumed at the next start (current.json is removed, which needs no space).
"""

from __future__ import annotations

import json
import logging

import pytest

from tests.service.fake_flight import FakeFlight
from tests.service.test_run_store import Wall
from tests.service.test_run_store_full_disk import _fill, _no_debris, simulate_enospc, tmpfs
from tigris_companion.service.run_store import CURRENT, RunStore
from tigris_companion.service.supervisor import RECORD_NOT_SAVED, State


def _journal_summary(caplog, run_dir) -> dict:
    lines = [r.getMessage() for r in caplog.records
             if r.levelno == logging.ERROR and "finished.json could not be written" in r.getMessage()]
    assert len(lines) == 1, [r.getMessage() for r in caplog.records]
    assert lines[0].startswith(f"{run_dir}: the run ended") and "events.jsonl" in lines[0]
    return json.loads(lines[0].rsplit("would hold it: ", 1)[1])


@pytest.fixture
def disk_full(monkeypatch):
    """Simulated ENOSPC for every write syscall while on (the same paths as a real tmpfs, without root)."""
    return simulate_enospc(monkeypatch)


def test_a_finish_the_disk_cannot_take_goes_to_the_journal_and_is_not_resumed(tmp_path, disk_full, caplog):
    data = tmp_path / "data"
    store = RunStore.create(data, {"mission": "m"}, clock=Wall())
    store.append_observations([{"frame": 1}])
    store.event("before")
    disk_full["on"] = True
    store.event("after the disk filled")
    store.finish({"state": "DONE", "flown_m": 2999.5, "frames_applied": 1})
    assert not store.finished_on_disk
    assert not (data / CURRENT).exists()  # removed at once: a restart starts a new run
    with caplog.at_level(logging.ERROR):
        store.close()
    summary = _journal_summary(caplog, store.run_dir)
    assert summary["state"] == "DONE" and summary["flown_m"] == 2999.5 and "unix_s" in summary
    assert not (store.run_dir / "finished.json").exists()
    assert [json.loads(line)["event"] for line in (store.run_dir / "events.jsonl").read_text().splitlines()] == ["before"]
    disk_full["on"] = False
    fresh, restored = RunStore.resume_or_create(data, {"mission": "m"}, clock=Wall())
    assert restored is None and fresh.run_dir != store.run_dir
    fresh.close()
    _no_debris(data)


def test_a_finish_written_when_space_returns_at_close_is_a_normal_finish(tmp_path, disk_full, caplog):
    store = RunStore.create(tmp_path / "data", {"mission": "m"}, clock=Wall())
    disk_full["on"] = True
    store.finish({"state": "DONE"})
    assert not store.finished_on_disk
    disk_full["on"] = False
    with caplog.at_level(logging.ERROR):
        store.close()
    assert store.finished_on_disk and json.loads((store.run_dir / "finished.json").read_text())["state"] == "DONE"
    assert not [r for r in caplog.records if r.levelno >= logging.ERROR]


@pytest.mark.slow
def test_the_service_ends_done_on_a_full_disk_and_says_where_the_summary_is(tmp_path, default_mission, caplog):
    """The real service against the test vehicle, its run directory on a 2 MB tmpfs that fills up
    in FINISHING and stays full: DONE, a journal line with the summary, a STATUSTEXT, no resume."""
    area = default_mission.area_en_m
    with tmpfs(tmp_path / "runs"):
        flight = FakeFlight(tmp_path, east_m=float(area[:, 0].mean()), north_m=float(area[:, 1].mean()), budget_m=50.0)
        sent: list[str] = []
        seen = {"filled": False}

        def hook(sup):
            if sup.journal.announcer is not None and not hasattr(sup.journal.announcer, "_recording"):
                announcer, real_send = sup.journal.announcer, sup.journal.announcer._send

                def send(name, **fields):
                    if name == "STATUSTEXT":
                        sent.append(fields["text"])
                    return real_send(name, **fields)

                announcer._send, announcer._recording = send, True
            if sup.state is State.FINISHING and not seen["filled"]:
                _fill(flight.data_dir)  # and it stays full
                seen["filled"] = True

        with caplog.at_level(logging.INFO):
            final = flight.fly(until=lambda sup: False, hook=hook)
        assert final is State.DONE and seen["filled"]
        run_dir = flight.store.run_dir
        summary = _journal_summary(caplog, run_dir)
        assert summary["state"] == "DONE" and summary["budget_m"] == 50.0
        assert ("TIGRIS: " + RECORD_NOT_SAVED) in sent, sent
        assert not (run_dir / "finished.json").exists() and RunStore.current_run(flight.data_dir) is None
        _no_debris(flight.data_dir)
