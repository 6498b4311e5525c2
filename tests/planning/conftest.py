"""Fixtures of the planning tests."""

from __future__ import annotations

import pytest

from tigris_companion.planning.problem import Problem


@pytest.fixture(scope="module")
def problem(default_mission) -> Problem:
    """The default mission's planning problem (a module may override it)."""
    return Problem.from_mission(default_mission)
