"""Procedures over a vehicle session, run to their end at once or stepped one loop pass at a time.

A procedure is a generator of protocol machines (``mission_protocol``, ``command_protocol``,
``Await``): each machine it yields is started and fed the vehicle's messages until it is done,
then sent back into the procedure, done. A link loss or the deadline is thrown into the
procedure as a ``LinkError`` where it stands. The generator's return value is the result.

- ``run(session, procedure)`` drives it to its end (the CLI commands, which may wait);
- ``Stepper(session, procedure)`` advances it by the messages of one pass of the caller's loop
  (``step(messages)``), so the service goes on between messages: heartbeats, telemetry,
  camera frames, the watchdog.
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from typing import Any, TypeVar

from tigris_companion.autopilot.errors import LinkError
from tigris_companion.autopilot.messages import Message
from tigris_companion.autopilot.session import VehicleSession

T = TypeVar("T")
Procedure = Generator[Any, Any, T]


class Await:
    """Send ``message`` (if any) and wait for one that ``accept`` takes; resent every ``period_s``, ``attempts`` times.

    Done with ``matched`` set to the accepted message, or None when every attempt went unanswered.
    """

    def __init__(self, message: Message | None, accept: Callable[[Message], bool], *, period_s: float,
                 attempts: int = 1):
        self.message, self.accept, self.period_s, self.attempts_left = message, accept, period_s, attempts
        self.done = False
        self.error = None
        self.matched: Message | None = None
        self.next_deadline_s = float("inf")

    def _send(self, now_s: float) -> list[Message]:
        self.attempts_left -= 1
        self.next_deadline_s = now_s + self.period_s
        return [] if self.message is None else [self.message]

    def start(self, now_s: float) -> list[Message]:
        return self._send(now_s)

    def handle(self, message: Message, now_s: float) -> list[Message]:
        if not self.done and self.accept(message):
            self.done, self.matched = True, message
        return []

    def tick(self, now_s: float) -> list[Message]:
        if self.done or now_s < self.next_deadline_s:
            return []
        if self.attempts_left <= 0:
            self.done = True
            return []
        return self._send(now_s)


def run(session: VehicleSession, procedure: Procedure[T], *, deadline_s: float | None = None) -> T:
    """Drive ``procedure`` to its end, each machine with ``session.run``; returns its result."""
    reply: Any = None
    error: LinkError | None = None
    while True:
        try:
            machine = procedure.throw(error) if error is not None else procedure.send(reply)
        except StopIteration as stop:
            return stop.value
        try:
            reply, error = session.run(machine, deadline_s=deadline_s), None
        except LinkError as err:
            reply, error = None, err


class Stepper:
    """A procedure advanced by the caller's loop: ``step(messages)`` once a pass, until ``done``.

    ``result`` is the procedure's return value; ``error`` what it raised (a LinkError it let
    through, a MissionTransferError, ...). Messages not addressed to us are not fed to it.
    """

    def __init__(self, session: VehicleSession, procedure: Procedure, *, deadline_s: float | None = None):
        self.session, self.procedure, self.deadline_s = session, procedure, deadline_s
        self.done = False
        self.result: Any = None
        self.error: BaseException | None = None
        self.machine: Any = None
        self._resume(None, None)

    def _resume(self, reply: Any, error: LinkError | None) -> None:
        try:
            machine = self.procedure.throw(error) if error is not None else self.procedure.send(reply)
        except StopIteration as stop:
            self.done, self.result, self.machine = True, stop.value, None
            return
        except Exception as err:  # noqa: BLE001 - the procedure's failure is its outcome, for the caller to read
            self.done, self.error, self.machine = True, err, None
            return
        self.machine = machine
        self.session.link.send_all(machine.start(self.session.clock()))

    def step(self, messages: list[Message]) -> None:
        """Feed this pass's messages to the machine, let it resend or time out, and move on when it is done."""
        s = self.session
        while not self.done:
            machine = self.machine
            s.advance(machine, messages)
            if machine.done:
                self._resume(machine, None)
                messages = []  # the next machine starts on the next pass's messages
                continue
            if self.deadline_s is not None and s.clock() > self.deadline_s:
                self._resume(None, LinkError(s.link.url, "operation deadline passed"))
            elif s.link_lost():
                self._resume(None, LinkError(s.link.url, f"vehicle silent for more than {s.link_timeout_s:g} s"))
            return

    def cancel(self) -> None:
        """Abandon the procedure where it stands (its generator is closed; nothing more is sent)."""
        self.procedure.close()
        self.done, self.machine = True, None
