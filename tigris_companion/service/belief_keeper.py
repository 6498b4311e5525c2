"""Keeping the belief: camera frames folded in and logged, confirmed targets, snapshots, the entropy track."""

from __future__ import annotations

import logging
from collections.abc import Iterable

import numpy as np

from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.belief.reward import CONFIDENCE_THRESHOLD
from tigris_companion.belief.sensing import Sensing
from tigris_companion.config import Mission
from tigris_companion.feed.wire import DropReason
from tigris_companion.belief.frame_update import apply_frame
from tigris_companion.service.confirmed import ConfirmedTarget, confirmed_targets
from tigris_companion.service.journal import Journal
from tigris_companion.service.observations import ObservationFeed, replayable
from tigris_companion.service.pose_history import PoseHistory
from tigris_companion.service.run_store import Restored
from tigris_companion.service.settings import ObservationSettings
from tigris_companion.service.states import Counters
from tigris_companion.team.ledger import Ledger
from tigris_companion.team.link import TeamLink
from tigris_companion.team.wire import TeamFrame

log = logging.getLogger("tigris_companion.service")

BELIEF_SNAPSHOT_S = 1.0  # at most one belief snapshot per wall second (the observation log covers the rest)
ENTROPY_TRACK_S = 1.0  # one entropy sample per this much vehicle time [s]


class BeliefKeeper:
    """The belief map and what it has been told: every acknowledged frame is on disk before it counts.

    With a `team` link, the frames the other aircraft folded are folded too, each once (its name,
    origin and seq, in the team's ledger), and this aircraft's own go to them once on disk.
    """

    def __init__(self, mission: Mission, observations: ObservationSettings, journal: Journal, counters: Counters):
        self.mission = mission
        self.observations = observations
        self.journal = journal
        self.counters = counters
        self.belief = BeliefGrid.from_mission(mission)
        _, self.sensor, self.coverage = Sensing.of(mission, self.belief)
        self.prior_entropy_bits = self.belief.entropy_bits()
        self.detections_en_m: list[tuple[float, float]] = []
        self.detections_t_en_m: list[tuple[float, float, float]] = []  # (vehicle Unix time [s], east, north)
        self.entropy_track: list[tuple[float, float]] = []  # (vehicle Unix time [s], belief entropy [bit])
        self.confirmed: dict[int, ConfirmedTarget] = {}  # cell -> target, announced once each (one per hiker)
        self.applied_seq = -1  # the last acknowledged observation folded into the belief
        self._dirty = False  # the belief changed since the last snapshot
        self._next_snapshot_s = 0.0
        self._measures: tuple[float, int] | None = None  # (entropy [bit], likely targets) of the belief as it is
        self.team: TeamLink | None = None
        self._team_restored: tuple[dict | None, list[TeamFrame]] = (None, [])  # (snapshot's ledger, frames after)

    def restore(self, restored: Restored) -> tuple[int, int]:
        """The snapshot, then every acknowledged frame after it; returns (frames replayed, damaged records skipped)."""
        restored.apply_to(self.belief)
        self._measures = None
        self.applied_seq = restored.applied_through_seq
        frames, skipped = replayable(restored.observations)
        if skipped:
            log.warning("restore: %d damaged observation records in %s skipped", skipped, restored.run_dir)
        names = {int(r["seq"]): (r["origin"], r["origin_seq"]) for r in restored.observations
                 if isinstance(r.get("origin"), str) and isinstance(r.get("origin_seq"), int)}
        self._team_restored = (restored.team_ledger, [])
        for seq, pf in frames:
            apply_frame(self.belief, self.coverage, self.sensor, pf.pose, pf.frame.detections,
                        min_score=self.observations.min_score)
            self.applied_seq = seq
            if seq in names:
                self._team_restored[1].append(TeamFrame(*names[seq], pf.frame, pf.pose))
        self._dirty = bool(frames)
        return len(frames), skipped

    def attach_team(self, team: TeamLink) -> None:
        """Share frames over `team` from now on; it holds what the restored run had folded (`restore`)."""
        ledger, frames = self._team_restored
        if ledger is not None:
            team.ledger = Ledger.from_json(ledger)
        for tf in frames:
            team.hold(tf)
        self.team = team

    def fold(self, feed: ObservationFeed, history: PoseHistory) -> None:
        """Fold the posed frames into the belief, then log them in one fsynced batch before they count."""
        records, points, own = [], [], []
        team = self.team
        for pf in feed.poll(history):
            self._measures = None
            summary = apply_frame(self.belief, self.coverage, self.sensor, pf.pose, pf.frame.detections,
                                  min_score=self.observations.min_score)
            if summary.outside_area:
                feed.drop(DropReason.OUTSIDE_AREA, "footprint outside the search area", pf.frame)
                continue
            record = pf.to_json()
            if team is not None:
                own.append(team.name_own(pf.frame, pf.pose))
                record.update(origin=own[-1].origin, origin_seq=own[-1].seq)
            records.append(record)
            points += [[round(d.east_m, 1), round(d.north_m, 1)] for d in summary.placed]
            self.detections_t_en_m += [(pf.frame.capture_time_unix_s, d.east_m, d.north_m) for d in summary.placed]
        for tf in team.poll() if team is not None else ():  # (a peer's detections: its own confirming pass)
            self._measures = None
            summary = apply_frame(self.belief, self.coverage, self.sensor, tf.pose, tf.frame.detections,
                                  min_score=self.observations.min_score)
            self.counters.peer_frames += 1
            if not summary.outside_area:
                records.append({"frame": tf.frame.to_json(), "pose": tf.pose.to_json(), "origin": tf.origin,
                                "origin_seq": tf.seq})
                points += [[round(d.east_m, 1), round(d.north_m, 1)] for d in summary.placed]
        if not records:
            return
        self.applied_seq = self.journal.store.append_observations(records)[-1]  # acknowledged: on disk
        if own:
            team.share(own)
        self.counters.frames_applied += len(records)
        if points:
            self.counters.detections += len(points)
            self.detections_en_m.extend((e, n) for e, n in points)
            self.journal.event("detections", frames=len(records), points_en_m=points)
        self._dirty = True
        if points:
            self._announce_confirmed()
        newest = history.newest_unix_s
        if newest is not None and (not self.entropy_track or newest - self.entropy_track[-1][0] >= ENTROPY_TRACK_S):
            self.entropy_track.append((newest, self.entropy_bits()))

    def confirmed_targets(self, announced: Iterable[ConfirmedTarget] = ()) -> list[ConfirmedTarget]:
        """The belief's confirmed targets, one per `confirm_merge_m` cluster, leaving out `announced` ones."""
        obs = self.observations
        return confirmed_targets(self.belief, self.mission.origin.geo(), obs.confirm_threshold, obs.confirm_merge_m,
                                 announced)

    def _announce_confirmed(self) -> None:
        """Each newly confirmed target once, to the ground station and the event log."""
        for target in self.confirmed_targets(announced=list(self.confirmed.values())):
            self.confirmed[target.cell] = target
            self.journal.event("target_confirmed", **target.to_json())
            self.journal.say(target.status_line(), "notice")

    def _measured(self) -> tuple[float, int]:
        """The belief's entropy and likely targets, computed once per change (the loop asks every pass)."""
        if self._measures is None:
            inside = self.belief.prob[self.belief.inside]
            self._measures = (self.belief.entropy_bits(), int(np.count_nonzero(inside >= CONFIDENCE_THRESHOLD)))
        return self._measures

    def entropy_bits(self) -> float:
        """Total Shannon entropy of the belief inside the area [bit]."""
        return self._measured()[0]

    def likely_targets(self) -> int:
        """Cells whose belief is at or above the confidence threshold (0.5): confirmed detections."""
        return self._measured()[1]

    def snapshot(self, now_s: float, flown_m: float, force: bool = False) -> None:
        """Save the belief (and the budget used) when it changed, at most every BELIEF_SNAPSHOT_S; `force`: now."""
        if (self._dirty or force) and (force or now_s >= self._next_snapshot_s):
            store = self.journal.store
            store.save_belief(self.belief, applied_through_seq=self.applied_seq, budget_used_m=flown_m,
                              team_ledger=None if self.team is None else self.team.ledger.to_json())
            store.record_budget(flown_m)
            self._dirty = False
            self._next_snapshot_s = now_s + BELIEF_SNAPSHOT_S
