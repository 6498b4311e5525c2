"""Per-trial peak memory: a reset forgets an earlier, larger peak of the same process."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from tigris_companion.bench import memory


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc/self/clear_refs is Linux's")
def test_reset_starts_a_new_window_that_still_counts_allocations():
    block = np.ones(200 * 2**20 // 8)  # 200 MB, touched, then given back to the system
    high = memory.peak_mb()
    del block
    assert memory.reset_peak()
    low = memory.peak_mb()
    assert low < high - 150
    block = np.ones(40 * 2**20 // 8)
    assert memory.peak_mb() > low + 35
    del block
