"""A campaign or bench stopped by SIGTERM (or killed) leaves no worker flying trials for nobody
(bench/execute.py `_exit_with_parent`): the spawned workers end within a few seconds of their parent."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_pool_workers_end_when_their_parent_is_stopped(tmp_path):
    parent = subprocess.Popen([sys.executable, "-m", "tests.bench.pool_child", str(tmp_path)], cwd=REPO)
    try:
        deadline = time.monotonic() + 60.0
        while len(list(tmp_path.glob("worker-*"))) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        workers = [int(p.name.split("-")[1]) for p in tmp_path.glob("worker-*")]
        assert len(workers) == 2 and all(_alive(pid) for pid in workers)
        parent.send_signal(signal.SIGTERM)
        parent.wait(timeout=10.0)
        deadline = time.monotonic() + 15.0
        while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not any(_alive(pid) for pid in workers), "a worker outlived its parent"
    finally:
        parent.kill()
        for p in tmp_path.glob("worker-*"):
            try:
                os.kill(int(p.name.split("-")[1]), signal.SIGKILL)
            except ProcessLookupError:
                pass
