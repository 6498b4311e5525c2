"""A parent for tests/bench/test_pool_orphans.py: runs `run_pool` with workers that record their pid and sleep."""

from __future__ import annotations

import os
import sys
import time
from functools import partial
from pathlib import Path

from tigris_companion.bench.execute import run_pool


def sleeper(folder: str, task: int) -> int:
    (Path(folder) / f"worker-{os.getpid()}").write_text(str(task))
    time.sleep(120.0)
    return task


if __name__ == "__main__":
    list(run_pool(list(range(4)), 2, fn=partial(sleeper, sys.argv[1]), warm=None))
