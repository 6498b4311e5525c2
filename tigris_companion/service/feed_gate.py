"""Which datagrams the observation feed spends an HMAC on, with a feed key (docs/observation-feed.md, "Floods").

A forged datagram costs the receiver its read (a syscall) and, if checked, an HMAC. `TagGate`
decides before the HMAC, from the source address (host, port) alone, cheapest first:

- too short for a tag, or *blocked* (BAD_TAGS_TO_BLOCK bad tags in a row: ignored for BLOCK_S):
  unauthenticated, no HMAC;
- *trusted* (it sent a valid tag, and has not been blocked since; the MAX_TRUSTED most recent
  such addresses): always checked, so a real camera keeps its share whatever other addresses send;
- *struck* (it sent a bad tag, fewer than BAD_TAGS_TO_BLOCK in a row; the MAX_STRUCK most recent
  such addresses): checked while the struck pool has checks left (STRUCK_CHECKS_PER_S), else shed;
- anything else, *fresh*: checked while the fresh pool has checks left (FRESH_CHECKS_PER_S), else shed.

A shed datagram is dropped unread (`shed`): nothing unauthenticated is ever applied, and the
HMACs a flood can cause are bounded by the two pools whatever it sends. A flood that rotates its
source port or address makes each of its addresses struck after one check, so the fresh pool stays
free for a camera that has not yet been heard; only a flood over more than MAX_STRUCK addresses
shares the fresh pool with such a camera (pin the camera's port in `allow_from` against that).
"""

from __future__ import annotations

from collections import OrderedDict
from enum import Enum

BAD_TAGS_TO_BLOCK = 64  # datagrams in a row without a valid tag from one address: it is ignored for BLOCK_S
BLOCK_S = 10.0  # [s]
MAX_BLOCKED = 256  # addresses blocked at once
MAX_TRUSTED = 32  # addresses that sent a valid tag (camera_ids holds at most 16 cameras)
MAX_STRUCK = 4096  # addresses with bad tags remembered (about 0.5 MB)
FRESH_CHECKS_PER_S = 1000.0  # HMACs per second for fresh addresses, all together (about 0.3 % of a core)
STRUCK_CHECKS_PER_S = 500.0  # HMACs per second for struck addresses, all together
BURST_CHECKS = 64  # either pool holds at most this many checks


class Gate(Enum):
    CHECK = "check"  # compute the HMAC
    REFUSE = "refuse"  # unauthenticated without an HMAC: too short for a tag, or a blocked address
    SHED = "shed"  # not checked: its pool has no checks left


class _Pool:
    """A token bucket of tag checks, refilled once per `refill(now_s)`."""

    def __init__(self, per_s: float, burst: int):
        self.per_s = per_s
        self.burst = burst
        self.left = float(burst)
        self._at_s: float | None = None

    def refill(self, now_s: float) -> None:
        if self._at_s is not None and now_s > self._at_s:
            self.left = min(float(self.burst), self.left + (now_s - self._at_s) * self.per_s)
        self._at_s = now_s if self._at_s is None else max(self._at_s, now_s)

    def take(self) -> bool:
        if self.left >= 1.0:
            self.left -= 1.0
            return True
        return False


class TagGate:
    """Per source address: check the tag, refuse it unchecked, or shed it (see the module docstring)."""

    def __init__(self, min_bytes: int):
        self.min_bytes = min_bytes  # a datagram must be longer than this to hold a message and its tag
        self._trusted: OrderedDict[tuple[str, int], None] = OrderedDict()
        self._strikes: OrderedDict[tuple[str, int], int] = OrderedDict()  # bad tags in a row per address
        self.blocked: dict[tuple[str, int], float] = {}  # address -> ignored until [s, clock] (read inline by the feed)
        self._fresh = _Pool(FRESH_CHECKS_PER_S, BURST_CHECKS)
        self._struck = _Pool(STRUCK_CHECKS_PER_S, BURST_CHECKS)

    def refill(self, now_s: float) -> None:
        """Top up both pools for the time since the last call (once per receive)."""
        self._fresh.refill(now_s)
        self._struck.refill(now_s)

    def admit(self, source: tuple[str, int], size: int, now_s: float) -> Gate:
        """What to do with a datagram of ``size`` bytes from ``source``: no HMAC is spent on REFUSE or SHED."""
        blocked = self.blocked
        if blocked and source in blocked:
            if now_s < blocked[source]:
                return Gate.REFUSE
            del blocked[source]
        if size <= self.min_bytes:
            self.failed(source, now_s)
            return Gate.REFUSE
        if source in self._trusted:
            return Gate.CHECK
        pool = self._struck if source in self._strikes else self._fresh
        return Gate.CHECK if pool.take() else Gate.SHED

    def passed(self, source: tuple[str, int]) -> None:
        """``source`` sent a valid tag: trusted from now on."""
        self._strikes.pop(source, None)
        trusted = self._trusted
        if source in trusted:
            trusted.move_to_end(source)
            return
        trusted[source] = None
        if len(trusted) > MAX_TRUSTED:
            trusted.popitem(last=False)

    def failed(self, source: tuple[str, int], now_s: float) -> None:
        """One more datagram without a valid tag from ``source``; blocked at BAD_TAGS_TO_BLOCK in a row."""
        strikes = self._strikes
        count = strikes.pop(source, 0) + 1
        if count < BAD_TAGS_TO_BLOCK:
            strikes[source] = count  # now the newest
            if len(strikes) > MAX_STRUCK:
                strikes.popitem(last=False)
            return
        self._trusted.pop(source, None)
        blocked = self.blocked
        if len(blocked) >= MAX_BLOCKED:
            for address in [a for a, until_s in blocked.items() if until_s <= now_s]:
                del blocked[address]
            if len(blocked) >= MAX_BLOCKED:
                return
        blocked[source] = now_s + BLOCK_S
