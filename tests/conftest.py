"""Shared fixtures: the default mission, and the planner's compiled kernels warmed once."""

from __future__ import annotations

import fcntl
from contextlib import contextmanager

import pytest

from tigris_companion import jit
from tigris_companion.bench.trial import TrialSpec, warm_up
from tigris_companion.config import load_mission
from tigris_companion.planning.limit import PlanningLimit


@contextmanager
def _one_compiler_at_a_time():
    """An exclusive lock on the kernel cache while this process warms it.

    The suite runs in several processes (pytest-xdist), all warming the same on-disk cache. numba
    writes each cache file atomically, but it saves a function's index (signature -> data file)
    by read-modify-write without a lock: two processes compiling two signatures of one function
    (tigris._reserve has three) can both name their code `.1.nbc`, and the index then maps one
    signature to the other's machine code. Under the lock the first process compiles every
    signature in turn; the others wait, then load them (no compile: no write at all).
    """
    if jit.CACHE_DIR is None:  # nothing is cached: every process compiles its own
        yield
        return
    with open(jit.CACHE_DIR / "warm-up.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The `own_kernel_cache` tests first, then the `slow` ones, each group in its collected order
    (every xdist worker sorts alike).

    pyproject.toml's addopts hand the workers one test at a time in this order, so the minute-long
    ones start while there are short ones left to balance the workers' ends. On a cold cache the
    first test compiles its own kernels while another worker compiles the shared ones (the others
    wait for those), so both cores compile."""
    items.sort(key=lambda item: (item.get_closest_marker("own_kernel_cache") is None,
                                 item.get_closest_marker("slow") is None))


@pytest.fixture(scope="session")
def _warm_kernel_cache() -> None:
    with _one_compiler_at_a_time():
        warm_up(TrialSpec("iros2022", seed=0, planner="tigris", limit=PlanningLimit(iterations=2), checkpoints=()))


@pytest.fixture(autouse=True)
def compiled_kernels(request: pytest.FixtureRequest) -> None:
    """Compile the planner's numba kernels (or load them from the on-disk cache, about 1.5 s) before
    this process's first test, so a cold cache's compile (a minute on two busy cores) is not
    counted in whichever test touches a kernel first. Child processes (the service, the bench's
    workers) then load them from the same cache. With pytest-xdist each worker process does this
    once; the first compiles, the others load (`_one_compiler_at_a_time`). A test marked
    `own_kernel_cache` compiles into a cache of its own and does not wait for it."""
    if request.node.get_closest_marker("own_kernel_cache") is None:
        request.getfixturevalue("_warm_kernel_cache")


@pytest.fixture(scope="session")
def default_mission():
    return load_mission()
