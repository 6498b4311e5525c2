"""The team link: one UDP socket per aircraft, sharing posed frames and plans with its peers (docs/team.md).

Every aircraft sends each frame it folds to every peer once, as it folds it, and every
`digest_period_s` its digest (the runs of frame seqs it holds per origin, team/ledger.py) and
its current plan. An aircraft that hears a digest answers with up to `max_answer` of the frames
it holds that the digest lacks, whoever took them. So frames lost on the way, or sent while a
link was down, are caught up once the link is back, by anti-entropy and without a reliable
transport; the ledger makes every frame count once, however often it arrives.

Never raises on what the network does: a datagram that does not open under the team key, does
not parse, or comes from an address that is not a peer is counted and dropped; a send that fails
(no route, refused) is counted. `transmit(link, data, to)` replaces
`TeamLink.sendto` (the lock-step team flight's radio model: loss and delay on simulated time).
"""

from __future__ import annotations

import logging
import socket
from collections.abc import Callable
from dataclasses import dataclass, field

from tigris_companion.belief.frame_update import Pose
from tigris_companion.feed.wire import Frame, Rejected, open_datagram, sign_datagram
from tigris_companion.team.ledger import Ledger
from tigris_companion.team.wire import (
    Digest,
    Message,
    PeerPlan,
    TeamFrame,
    encode,
    parse_message,
)

log = logging.getLogger(__name__)

Address = tuple[str, int]


@dataclass
class TeamCounters:
    sent: int = 0
    send_errors: int = 0
    received: int = 0
    rejected: dict[str, int] = field(default_factory=dict)  # reason -> datagrams
    repeats: int = 0  # frames already held
    caught_up: int = 0  # frames sent in answer to a digest

    def to_json(self) -> dict:
        return {"sent": self.sent, "send_errors": self.send_errors, "received": self.received,
                "rejected": dict(self.rejected), "repeats": self.repeats, "caught_up": self.caught_up}


class TeamLink:
    def __init__(self, own_id: str, bind: Address, peers: list[Address], key: bytes | None,
                 clock: Callable[[], float], *, digest_period_s: float = 2.0, max_answer: int = 64,
                 max_datagrams_per_poll: int = 2000,
                 transmit: Callable[["TeamLink", bytes, Address], None] | None = None):
        self.own_id = own_id
        self.peers = list(peers)
        self.key = key
        self.clock = clock
        self.digest_period_s = digest_period_s
        self.max_answer = max_answer
        self.max_datagrams_per_poll = max_datagrams_per_poll
        self.ledger = Ledger()
        self.counters = TeamCounters()
        self.plans: dict[str, PeerPlan] = {}  # the newest plan heard from each peer
        self.own_plan: PeerPlan | None = None
        self._held: dict[tuple[str, int], TeamFrame] = {}  # every frame held, for answers
        self._peer_hosts = {host for host, _ in self.peers}
        self._next_digest_s = -float("inf")
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind(bind)
        except OSError:
            self._sock.close()
            raise
        self._sock.setblocking(False)
        self._transmit = transmit or TeamLink.sendto

    def set_peers(self, peers: list[Address]) -> None:
        """The peers' team links (settings give them; the lock-step team flight binds port 0 first)."""
        self.peers = list(peers)
        self._peer_hosts = {host for host, _ in self.peers}

    @property
    def address(self) -> Address:
        return self._sock.getsockname()[:2]

    def fileno(self) -> int:
        return self._sock.fileno()

    def close(self) -> None:
        self._sock.close()

    # --- what this aircraft gives ------------------------------------------------------------

    def name_own(self, frame: Frame, pose: Pose) -> TeamFrame:
        """Name a frame this aircraft folded with its next seq and hold it. `share` it once it is on disk:
        a seq sent but lost in a crash would be given again, to another frame, after the restart."""
        tf = TeamFrame(self.own_id, self.ledger.next_seq(self.own_id), frame, pose)
        self.hold(tf)
        return tf

    def share(self, frames: list[TeamFrame]) -> None:
        """Send frames to every peer (once: the digests catch up what is lost)."""
        for tf in frames:
            self._send_all(tf)

    def hold(self, tf: TeamFrame) -> bool:
        """Record a frame as held (restored from the run store, or just folded); True if it was new."""
        if not self.ledger.add(tf.origin, tf.seq):
            return False
        self._held[(tf.origin, tf.seq)] = tf
        return True

    def publish_plan(self, plan: PeerPlan) -> None:
        """This aircraft's current plan: sent now and with every digest."""
        self.own_plan = plan
        self._send_all(plan)

    # --- what it hears -----------------------------------------------------------------------

    def poll(self) -> list[TeamFrame]:
        """Read what arrived: new frames from peers (held from now on, in arrival order); plans and
        digests are taken in (a digest answered). Sends the digest and plan when due."""
        new: list[TeamFrame] = []
        for _ in range(self.max_datagrams_per_poll):
            try:
                data, source = self._sock.recvfrom(65_535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as err:  # e.g. ECONNREFUSED from an earlier ICMP error
                log.debug("team socket: %s", err)
                break
            self.counters.received += 1
            message = self._open(data, source)
            if isinstance(message, TeamFrame):
                if self.hold(message):
                    new.append(message)
                else:
                    self.counters.repeats += 1
            elif isinstance(message, PeerPlan):
                old = self.plans.get(message.origin)
                if message.origin != self.own_id and (old is None or message.plan_id >= old.plan_id):
                    self.plans[message.origin] = message
            elif isinstance(message, Digest) and message.origin != self.own_id:
                self._answer(message, source)
        self._tick()
        return new

    def _open(self, data: bytes, source: Address) -> Message | None:
        if self._peer_hosts and source[0] not in self._peer_hosts:
            return self._reject("not_a_peer")
        opened = open_datagram(self.key, data)
        if isinstance(opened, Rejected):
            return self._reject(opened.reason.value)
        message = parse_message(opened)
        if isinstance(message, Rejected):
            return self._reject(message.reason.value)
        return message

    def _reject(self, reason: str) -> None:
        self.counters.rejected[reason] = self.counters.rejected.get(reason, 0) + 1
        return None

    def _answer(self, digest: Digest, source: Address) -> None:
        for name in self.ledger.missing(digest.held)[:self.max_answer]:
            self._send(self._held[name], source)
            self.counters.caught_up += 1

    def _tick(self) -> None:
        now = self.clock()
        if now < self._next_digest_s:
            return
        self._next_digest_s = now + self.digest_period_s
        self._send_all(Digest(self.own_id, self.ledger.held_ranges()))
        if self.own_plan is not None:
            self._send_all(self.own_plan)

    # --- sending -----------------------------------------------------------------------------

    def _send_all(self, message: Message) -> None:
        for peer in self.peers:
            self._send(message, peer)

    def _send(self, message: Message, to: Address) -> None:
        data = encode(message)
        if self.key is not None:
            data = sign_datagram(self.key, data)
        self._transmit(self, data, to)

    def sendto(self, data: bytes, to: Address) -> None:
        """Send bytes from this link's socket (what `transmit` does, or a radio model's last step)."""
        try:
            self._sock.sendto(data, to)
            self.counters.sent += 1
        except OSError as err:  # no route, refused, buffer full: the digest catches it up later
            self.counters.send_errors += 1
            log.debug("team send to %s:%d: %s", to[0], to[1], err)
