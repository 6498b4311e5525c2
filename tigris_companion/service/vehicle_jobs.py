"""The service's exchanges with the vehicle, one at a time, stepped from its loop.

Each job is a procedure (autopilot/procedure.py): an upload, a stretch, a re-verification, a
mode command, the autopilot's limits. `run` queues one; `step` (once a loop pass, with the
pass's messages) advances the running one and starts the next; a finished job's result waits
under its kind until `take`n. The mission protocol allows one transfer at a time, and one
slot keeps a mode command from interleaving with a transfer's own commands.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from tigris_companion.autopilot.procedure import Procedure, Stepper
from tigris_companion.autopilot.session import VehicleSession


@dataclass
class _Job:
    kind: str
    stepper: Stepper
    finish: Callable[[Stepper], Any]  # the done stepper -> the job's result


class VehicleJobs:
    def __init__(self, timeout_s: float):
        self.timeout_s = timeout_s  # a job's deadline from its start [s]
        self.job: _Job | None = None
        self.results: dict[str, Any] = {}
        self._queued: list[tuple[str, Callable[[], Procedure], Callable[[Stepper], Any]]] = []

    @property
    def busy(self) -> bool:
        return self.job is not None or bool(self._queued)

    def running(self, kind: str) -> bool:
        return (self.job is not None and self.job.kind == kind) or any(k == kind for k, _, _ in self._queued)

    def run(self, kind: str, procedure: Callable[[], Procedure], finish: Callable[[Stepper], Any]) -> None:
        """Queue a job: `procedure()` makes its procedure when it starts; `finish(stepper)` its result."""
        self._queued.append((kind, procedure, finish))

    def step(self, session: VehicleSession, messages: list) -> None:
        if self.job is None and self._queued:
            kind, procedure, finish = self._queued.pop(0)
            self.job = _Job(kind, Stepper(session, procedure(), deadline_s=session.clock() + self.timeout_s), finish)
        if self.job is None:
            return
        self.job.stepper.step(messages)
        if self.job.stepper.done:
            job, self.job = self.job, None
            self.results[job.kind] = job.finish(job.stepper)

    def take(self, kind: str) -> Any:
        """The finished job's result (once), or None."""
        return self.results.pop(kind, None)

    def cancel(self) -> None:
        """Abandon the running job and the queue: nothing more is sent."""
        if self.job is not None:
            self.job.stepper.cancel()
        self.job, self._queued = None, []
