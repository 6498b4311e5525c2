"""Shared fixtures: the default mission, and the planner's compiled kernels warmed once."""

from __future__ import annotations

import pytest

from tigris_companion.bench.trial import TrialSpec, warm_up
from tigris_companion.config import load_mission
from tigris_companion.planning.limit import PlanningLimit


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels() -> None:
    """Compile the planner's numba kernels (or load them from the on-disk cache, about 1.5 s) before
    the first test, so a cold cache's compile (a minute on two busy cores) is not counted in
    whichever test touches a kernel first. Child processes (the service, the bench's workers) then
    load them from the same cache."""
    warm_up(TrialSpec("iros2022", seed=0, planner="tigris", limit=PlanningLimit(iterations=2), checkpoints=()))


@pytest.fixture(scope="session")
def default_mission():
    return load_mission()
