"""Two aircraft's belief keepers share their frames over real UDP team links (team/link.py) through a
radio that loses 30 % of datagrams, repeats some, and is cut for a stretch: after the link heals, both
hold every frame once and the same belief, to 1e-9 per cell; a restarted aircraft counts none twice."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from tigris_companion.belief.frame_update import Detection, Pose, apply_frame
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.feed.wire import Frame
from tigris_companion.service.belief_keeper import BeliefKeeper
from tigris_companion.service.journal import Journal
from tigris_companion.service.observations import PosedFrame
from tigris_companion.service.run_store import RunStore
from tigris_companion.service.settings import ObservationSettings
from tigris_companion.service.states import Counters
from tigris_companion.team.link import TeamLink

FRAMES_EACH = 60
CUT_ROUNDS = range(20, 40)  # the radio carries nothing in these rounds


class _Camera:
    """The feed's face to the keeper: one posed frame a round along a leg over the area (seeded)."""

    def __init__(self, mission, seed: int, north_offset_m: float):
        area = mission.area_en_m
        self.rng = np.random.default_rng(seed)
        self.e0, self.n0 = float(area[:, 0].min()) + 300.0, float(area[:, 1].mean()) + north_offset_m
        self.k = 0
        self.frames: list[PosedFrame] = []

    def poll(self, history):
        if self.k >= FRAMES_EACH:
            return []
        t = 1e9 + self.k
        pose = Pose(t, self.e0 + 40.0 * self.k, self.n0, 120.0, 0.0, 0.0, 0.0)
        hits = tuple(Detection(float(self.rng.uniform(-0.5, 0.5)), float(self.rng.uniform(-0.5, 0.5)), 0.9, "person")
                     for _ in range(int(self.rng.random() < 0.2)))
        self.k += 1
        self.frames.append(PosedFrame(Frame(t, self.k, "cam", hits), pose))
        return [self.frames[-1]]

    def drop(self, *args, **kw):
        raise AssertionError(f"a frame of the leg fell outside the area: {args}")


class _Radio:
    """Loss (30 %), repeats (10 %) and a cut, decided per datagram by a seeded rng; delivered at once."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(seed)
        self.cut = False

    def transmit(self, link: TeamLink, data: bytes, to) -> None:
        if self.cut or self.rng.random() < 0.3:
            return
        for _ in range(1 + int(self.rng.random() < 0.1)):
            link.sendto(data, to)


def _aircraft(tmp_path, mission, name: str, clock) -> BeliefKeeper:
    store = RunStore.create(tmp_path / name, {"mission": mission.name})
    keeper = BeliefKeeper(mission, ObservationSettings(), Journal(store, SimpleNamespace(newest_unix_s=None)), Counters())
    keeper.journal.event = lambda *a, **kw: None
    keeper.journal.say = lambda *a, **kw: None
    return keeper


def _team(names_ports, radio: _Radio, clock):
    links = {}
    for name, port in names_ports.items():
        peers = [("127.0.0.1", p) for n, p in names_ports.items() if n != name]
        links[name] = TeamLink(name, ("127.0.0.1", port), peers, b"k" * 32, clock, digest_period_s=1.0,
                               max_answer=16, transmit=radio.transmit)
    return links


def _free_ports(n: int) -> list[int]:
    import socket
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


def _two_aircraft(tmp_path, mission, seed: int):
    """(clock's time, radio, ports, links, keepers, cameras) of a1 and a2 joined by team links."""
    now = SimpleNamespace(s=0.0)
    radio = _Radio(seed=seed)
    ports = dict(zip(("a1", "a2"), _free_ports(2)))
    links = _team(ports, radio, lambda: now.s)
    keepers = {n: _aircraft(tmp_path, mission, n, lambda: now.s) for n in ports}
    cameras = {"a1": _Camera(mission, 1, -150.0), "a2": _Camera(mission, 2, 150.0)}
    for n, k in keepers.items():
        k.attach_team(links[n])
    return now, radio, ports, links, keepers, cameras


def test_two_aircraft_converge_on_every_frame_once_after_a_cut(tmp_path, default_mission):
    now, radio, ports, links, keepers, cameras = _two_aircraft(tmp_path, default_mission, 27)
    history = SimpleNamespace(newest_unix_s=None)
    diverged = 0.0
    for rnd in range(200):
        radio.cut = rnd in CUT_ROUNDS
        now.s = rnd * 0.5
        for n, k in keepers.items():
            k.fold(cameras[n], history)
        if rnd == CUT_ROUNDS[-1]:
            diverged = float(np.abs(keepers["a1"].belief.prob - keepers["a2"].belief.prob).max())
        if rnd > FRAMES_EACH and all(k.team.ledger.count() == 2 * FRAMES_EACH for k in keepers.values()):
            break
    a, b = keepers["a1"], keepers["a2"]
    assert diverged > 1e-6, "the cut kept the beliefs apart (else the test shows nothing)"
    assert a.team.ledger.count() == b.team.ledger.count() == 2 * FRAMES_EACH, (rnd, a.team.ledger.count(), b.team.ledger.count())
    assert a.counters.frames_applied == b.counters.frames_applied == 2 * FRAMES_EACH  # each once, repeats and all
    assert a.counters.peer_frames == b.counters.peer_frames == FRAMES_EACH
    assert a.team.counters.repeats + b.team.counters.repeats > 0 and a.team.counters.caught_up + b.team.counters.caught_up > 0
    np.testing.assert_allclose(a.belief.prob, b.belief.prob, rtol=0, atol=1e-9)
    # and both equal one aircraft that saw all 120 frames in order
    ref = BeliefGrid.from_mission(default_mission)
    for pf in cameras["a1"].frames + cameras["a2"].frames:
        apply_frame(ref, a.coverage, a.sensor, pf.pose, pf.frame.detections)
    np.testing.assert_allclose(a.belief.prob, ref.prob, rtol=0, atol=1e-9)
    assert math.isfinite(a.entropy_bits()) and a.entropy_bits() < a.prior_entropy_bits
    for link in links.values():
        link.close()


def test_a_restarted_aircraft_counts_no_frame_twice(tmp_path, default_mission):
    """a2 restarts from its run store (snapshot, then the records after it) while a1 keeps answering its
    digests with everything: the ledger restored from disk refuses every frame it already folded."""
    now, radio, ports, links, keepers, cameras = _two_aircraft(tmp_path, default_mission, 5)
    clock = lambda: now.s  # noqa: E731
    history = SimpleNamespace(newest_unix_s=None)
    for rnd in range(30):
        now.s = rnd * 0.5
        for n, k in keepers.items():
            k.fold(cameras[n], history)
        if rnd == 15:
            keepers["a2"].snapshot(now.s, 0.0, force=True)  # then more records after the snapshot
    before = keepers["a2"].belief.prob.copy()
    held = keepers["a2"].team.ledger.to_json()
    links["a2"].close()
    restarted = _aircraft(tmp_path / "again", default_mission, "a2", clock)
    restarted.journal.store = keepers["a2"].journal.store  # the same run directory
    restarted.restore(keepers["a2"].journal.store.restore())
    restarted.attach_team(TeamLink("a2", ("127.0.0.1", ports["a2"]), [("127.0.0.1", ports["a1"])], b"k" * 32,
                                   clock, digest_period_s=1.0, max_answer=200, transmit=radio.transmit))
    np.testing.assert_allclose(restarted.belief.prob, before, rtol=0, atol=1e-12)
    assert restarted.team.ledger.to_json() == held
    radio.rng = np.random.default_rng(0)  # a lossless stretch: a1 answers a2's digest with all it lacks
    empty = SimpleNamespace(poll=lambda history: [], drop=None)
    for rnd in range(30, 40):
        now.s = rnd * 0.5
        restarted.fold(empty, history)
        keepers["a1"].fold(empty, history)
    assert restarted.team.ledger.to_json() == keepers["a1"].team.ledger.to_json()
    assert restarted.counters.peer_frames == keepers["a1"].team.ledger.count("a1") - held["a1"][-1][1] - 1 >= 0
    np.testing.assert_allclose(restarted.belief.prob, keepers["a1"].belief.prob, rtol=0, atol=1e-9)
    for link in (links["a1"], restarted.team):
        link.close()
