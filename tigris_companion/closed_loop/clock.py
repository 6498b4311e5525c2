"""The simulated clock of a lock-step flight: the SITL aircraft's time, and nothing else.

It has no setter: it reads the aircraft's simulated time [s], which moves only when the SITL
steps (`SitlSession.step`, 1/40 s each). Every timer of the service (link timeouts, command
and upload retries, the observation feed, STATUSTEXT pacing, the replan period) reads it, so
a flight's course does not depend on how fast the machine runs it.
"""

from __future__ import annotations

from typing import Protocol

EPOCH_UNIX_S = 1_767_225_600.0  # 2026-01-01 00:00 UTC: the simulated vehicle's Unix time at t = 0


class _TimeSource(Protocol):
    @property
    def time_s(self) -> float: ...


class SimClock:
    """`clock()` -> simulated seconds since the flight began; `unix_s()` -> EPOCH_UNIX_S + that."""

    def __init__(self) -> None:
        self._source: _TimeSource | None = None

    def follow(self, source: _TimeSource) -> None:
        """Read the time of `source` (the SITL's aircraft) from now on; before that it reads 0."""
        self._source = source

    def __call__(self) -> float:
        return 0.0 if self._source is None else float(self._source.time_s)

    def unix_s(self) -> float:
        return EPOCH_UNIX_S + self()
