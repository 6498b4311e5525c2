"""Announcements to the ground station as STATUSTEXT: short, prefixed, rate-limited."""

from __future__ import annotations

from collections.abc import Callable

PREFIX = "TIGRIS: "
MAX_TEXT = 50  # STATUSTEXT.text is 50 bytes
SEVERITY = {"error": 3, "warning": 4, "notice": 5, "info": 6}


class Announcer:
    """Sends at most one STATUSTEXT per `min_interval_s`; the newest waiting line wins, errors first."""

    def __init__(self, send: Callable[..., bool], clock: Callable[[], float], min_interval_s: float = 1.0):
        self._send = send
        self._clock = clock
        self.min_interval_s = min_interval_s
        self._next_s = 0.0
        self._waiting: tuple[int, str] | None = None
        self.sent = 0
        self.suppressed = 0

    def say(self, text: str, level: str = "info") -> None:
        severity = SEVERITY[level]
        line = (PREFIX + text)[:MAX_TEXT]
        if self._waiting is not None:
            if self._waiting[0] < severity:
                self.suppressed += 1  # keep the more severe waiting line
                return
            self.suppressed += 1
        self._waiting = (severity, line)
        self.flush()

    def flush(self, force: bool = False) -> None:
        """Send the waiting line if the rate allows (`force`: now, for a last word before the link closes)."""
        now = self._clock()
        if self._waiting is None or (now < self._next_s and not force):
            return
        severity, line = self._waiting
        if self._send("STATUSTEXT", severity=severity, text=line.encode("ascii", "replace").decode()):
            self._waiting = None
            self._next_s = now + self.min_interval_s
            self.sent += 1
