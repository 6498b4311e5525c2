"""The service's sockets: the MAVLink link with its vehicle session, and the observation feed."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.messages import Message
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.service.observations import ObservationFeed
from tigris_companion.service.settings import Settings


@dataclass(frozen=True)
class Ports:
    session: VehicleSession  # its `link` is the MAVLink link
    feed: ObservationFeed

    @classmethod
    def open(cls, settings: Settings, on_message: Callable[[Message], None], clock: Callable[[], float]) -> Ports:
        """Open the link (from `settings.link`) and the observation socket; a feed flood is drained while the loop waits."""
        ls = settings.link
        link = Link.open(ls.url, source_system=ls.autopilot_system_id, source_component=ls.own_component_id,
                         accept=(ls.autopilot_system_id, ls.autopilot_component_id), clock=clock, **ls.security())
        session = VehicleSession(link, target_system=ls.autopilot_system_id, target_component=ls.autopilot_component_id,
                                 link_timeout_s=ls.link_timeout_s, on_message=on_message)
        host, port = settings.observation_address
        try:
            feed = ObservationFeed(host, port, pending_timeout_s=settings.observations.pending_timeout_s,
                                   policy=settings.observations.policy(), clock=clock)
        except BaseException:
            link.close()
            raise
        link.watch(feed.fileno(), feed.receive)
        return cls(session, feed)

    @property
    def link(self) -> Link:
        return self.session.link

    def close(self) -> None:
        self.feed.close()
        self.link.close()
