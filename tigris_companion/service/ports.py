"""The service's sockets: the MAVLink link with its vehicle session, the observation feed, and the team link."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.messages import Message
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.service.observations import ObservationFeed
from tigris_companion.service.settings import Settings
from tigris_companion.team.link import TeamLink
from tigris_companion.urls import parse_feed_url


@dataclass(frozen=True)
class Ports:
    session: VehicleSession  # its `link` is the MAVLink link
    feed: ObservationFeed
    team: TeamLink | None = None  # with settings.team

    @classmethod
    def open(cls, settings: Settings, on_message: Callable[[Message], None], clock: Callable[[], float],
             team_transmit: Callable | None = None) -> Ports:
        """Open the link (from `settings.link`), the observation socket and (with `settings.team`) the team link;
        a feed flood is drained while the loop waits. `team_transmit`: the team link's radio (lock-step)."""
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
        team = None
        if settings.team is not None:
            ts = settings.team
            try:
                team = TeamLink(ts.aircraft_id, parse_feed_url(ts.url, listen=True), ts.peer_addresses(), ts.key(),
                                clock, digest_period_s=ts.digest_period_s, transmit=team_transmit)
            except BaseException:
                feed.close()
                link.close()
                raise
        return cls(session, feed, team)

    @property
    def link(self) -> Link:
        return self.session.link

    def close(self) -> None:
        if self.team is not None:
            self.team.close()
        self.feed.close()
        self.link.close()
