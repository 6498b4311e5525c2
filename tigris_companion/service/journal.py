"""What the service tells: the event log (stamped with the vehicle's time) and the ground station."""

from __future__ import annotations

from collections.abc import Callable

from tigris_companion.service.pose_history import PoseHistory
from tigris_companion.service.run_store import RunStore
from tigris_companion.service.statustext import Announcer


class Journal:
    """`event(name, **data)` to `events.jsonl`; `say(text, level)` as STATUSTEXT once the link is open."""

    def __init__(self, store: RunStore, history: PoseHistory):
        self.store = store
        self.history = history
        self.announcer: Announcer | None = None  # `connect` makes it when the link opens

    def connect(self, send: Callable[..., bool], clock: Callable[[], float]) -> None:
        self.announcer = Announcer(send, clock)

    def event(self, name: str, **data) -> None:
        self.store.event(name, vehicle_unix_s=self.history.newest_unix_s, **data)

    def say(self, text: str, level: str = "info") -> None:
        self.announcer.say(text, level)

    def announce_store_health(self) -> None:
        """Say when persistence degrades (a full disk) or catches up; the run store logs the journal line."""
        for change in self.store.health_changes():
            self.say(change.text, "warning" if change.degraded else "info")
            self.event("persistence", degraded=change.degraded, detail=change.detail)
