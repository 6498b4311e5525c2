"""Deconfliction (team/separation.py) and the team datagrams' parser (team/wire.py)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from tigris_companion.feed.wire import Rejected
from tigris_companion.team.ledger import MAX_RANGES_PER_ORIGIN, Ledger
from tigris_companion.team.link import TeamLink
from tigris_companion.team.separation import Separation, first_conflict
from tigris_companion.team.wire import PeerPlan, encode, parse_message

SEP = Separation(horizontal_m=150.0, vertical_m=30.0, time_s=30.0)


def _line(origin, start_en, end_en, up_m, start_s, speed=20.0):
    """A straight plan from dense poses every 5 m (kept every 25 m by PeerPlan.along)."""
    f = np.linspace(0.0, 1.0, int(np.hypot(end_en[0] - start_en[0], end_en[1] - start_en[1]) / 5) + 1)[:, None]
    poses = np.column_stack([np.array(start_en) + f * (np.array(end_en) - np.array(start_en)), np.full(len(f), up_m)])
    return PeerPlan.along(origin, 1, poses, start_s, speed, (up_m - 5, up_m + 5))


def test_two_plans_crossing_at_the_same_place_and_time_conflict_where_they_cross():
    own = _line("a1", (-1000, 0), (1000, 0), 120.0, 1000.0)  # east at 20 m/s: at x = 0 after 50 s
    other = _line("a2", (0, -1000), (0, 1000), 125.0, 1000.0)  # north: at y = 0 after 50 s
    c = first_conflict(own, [other], SEP)
    assert c is not None and c.origin == "a2"
    assert 40.0 < c.after_s < 50.0 and c.horizontal_m < 150.0 and c.vertical_m == pytest.approx(5.0)
    assert abs(c.north_m) < 1.0 and -200.0 < c.east_m < 1.0  # just before the crossing: the earliest pair
    assert "crosses a2's" in c.line()


@pytest.mark.parametrize("what", ["bands", "time", "apart"])
def test_no_conflict_in_distinct_bands_at_other_times_or_far_apart(what):
    own = _line("a1", (-1000, 0), (1000, 0), 120.0, 1000.0)
    other = {"bands": _line("a2", (0, -1000), (0, 1000), 155.0, 1000.0),  # 35 m above
             "time": _line("a2", (0, -1000), (0, 1000), 120.0, 1100.0),  # there 100 s later
             "apart": _line("a2", (0, 500), (2000, 500), 120.0, 1000.0)}[what]  # parallel, 500 m north
    assert first_conflict(own, [other], SEP) is None


def test_the_time_window_is_the_separation_in_time():
    own = _line("a1", (-1000, 0), (1000, 0), 120.0, 1000.0)
    late = _line("a2", (0, -1000), (0, 1000), 120.0, 1020.0)  # 20 s later: inside the 30 s window
    assert first_conflict(own, [late], SEP) is not None
    assert first_conflict(own, [late], Separation(150.0, 30.0, 10.0)) is None


def test_plans_and_digests_round_trip_and_bad_ones_are_named():
    plan = _line("a1", (0, 0), (900, 0), 120.0, 1e9)
    back = parse_message(encode(plan))
    assert isinstance(back, PeerPlan) and back.origin == "a1" and len(back.poses_enu_m) == len(plan.poses_enu_m) > 30
    np.testing.assert_allclose(back.times_s(), plan.times_s(), atol=0.01)
    doc = plan.to_json()
    for bad, why in [({**doc, "speed_m_s": float("nan")}, "not_finite"), ({**doc, "poses": [[0, 0, 1]]}, "schema"),
                     ({**doc, "extra": 1}, "schema"), ({**doc, "v": 2}, "wrong_version"),
                     ({**doc, "kind": "frame"}, "schema"), ({**doc, "band_m": [1]}, "schema")]:
        got = parse_message(json.dumps(bad).encode())
        assert isinstance(got, Rejected) and got.reason.value == why, (bad, got)
    for junk in (b"", b"\xff\xfe", b"[1,2]", b'{"v":1,"kind":"digest","origin":"a","held":{"b":[[1]]}}', b"9" * 70_000):
        assert isinstance(parse_message(junk), Rejected)


def test_the_ledger_says_what_a_digest_lacks_and_a_cut_digest_says_nothing_before_it():
    mine, theirs = Ledger(), Ledger()
    for s in range(10):
        mine.add("a1", s)
    for s in (0, 1, 2, 5, 9):
        theirs.add("a1", s)
    assert mine.missing(theirs.held_ranges()) == [("a1", 3), ("a1", 4), ("a1", 6), ("a1", 7), ("a1", 8)]
    assert not mine.add("a1", 3) and mine.next_seq("a1") == 10
    assert Ledger.from_json(mine.to_json()).to_json() == mine.to_json() == {"a1": [[0, 9]]}
    sparse = Ledger()
    for s in range(0, 4 * MAX_RANGES_PER_ORIGIN, 2):  # more runs than a digest carries: the oldest are cut
        sparse.add("a2", s)
    digest = sparse.held_ranges()
    assert len(digest["a2"]) == MAX_RANGES_PER_ORIGIN
    full = Ledger()
    for s in range(4 * MAX_RANGES_PER_ORIGIN):
        full.add("a2", s)
    lacks = full.missing(digest)
    assert lacks and min(s for _, s in lacks) > digest["a2"][0][0]  # nothing below what the digest covers


def test_the_team_link_drops_what_does_not_open_or_parse_and_never_raises():
    """Real sockets: unsigned, wrongly signed, garbled and strangers' datagrams are counted by reason."""
    import socket

    from tigris_companion.feed.wire import sign_datagram

    key = b"k" * 32
    link = TeamLink("a1", ("127.0.0.1", 0), [("127.0.0.1", 9)], key, lambda: 0.0)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        to = link.address
        good = encode(_line("a2", (0, 0), (500, 0), 120.0, 1e9))
        for data in (good, sign_datagram(b"x" * 32, good), sign_datagram(key, b"{not json"), b"",
                     sign_datagram(key, b'{"v":1,"kind":"plan"}'), sign_datagram(key, good)):
            sender.sendto(data, to)
        time.sleep(0.05)
        assert link.poll() == [] and list(link.plans) == ["a2"]  # only the last, signed and whole, counts
        assert link.counters.rejected == {"unauthenticated": 3, "malformed_json": 1, "schema": 1}, link.counters.rejected
        stranger = TeamLink("a3", ("127.0.0.1", 0), [("127.0.0.2", 9)], key, lambda: 0.0)  # hears only 127.0.0.2
        try:
            sender.sendto(sign_datagram(key, good), stranger.address)
            time.sleep(0.05)
            assert stranger.poll() == [] and stranger.counters.rejected == {"not_a_peer": 1} and not stranger.plans
        finally:
            stranger.close()
    finally:
        sender.close()
        link.close()


def test_the_check_is_bounded_whatever_a_plan_holds():
    """A peer's plan of 10,000 km (what the parser lets through) is checked over the next 600 s only."""
    own = _line("a1", (-1000, 0), (1000, 0), 120.0, 1000.0)
    far = PeerPlan("a2", 1, 1000.0, 20.0, (110, 130), np.array([[0.0, -1000.0, 120.0], [0.0, 1e7, 120.0]]))
    c = first_conflict(own, [far], SEP)
    assert c is not None and 40.0 < c.after_s < 50.0  # still found where they cross
    late = PeerPlan("a2", 1, 1000.0 + 1e5, 20.0, (110, 130), far.poses_enu_m)  # flown a day later: no conflict
    assert first_conflict(own, [late], SEP) is None


def test_the_committed_part_is_not_checked():
    """A crossing in the first 60 s, the stretch already committed, refuses nothing; the check starts after it."""
    own = _line("a1", (-1000, 0), (1000, 0), 120.0, 1000.0)  # crosses the other at 50 s
    other = _line("a2", (0, -1000), (0, 1000), 125.0, 1000.0)
    assert first_conflict(own, [other], SEP, after_s=60.0) is None
    assert first_conflict(own, [other], SEP, after_s=30.0) is not None
