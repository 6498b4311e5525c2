"""How a simulated search went: the SITL's truth log read back, and the figures a flight is judged by.

Shared by the demo (service/demo.py) and the lock-step flights (closed_loop/lockstep.py). The
truth log is the SITL's (`sitl`'s `--truth-log`): one JSON record a line, of type `targets`,
`pose` or `frame`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tigris_companion.belief.reward import CONFIDENCE_THRESHOLD
from tigris_companion.service.supervisor import Supervisor

TRUE_DETECTION_RADIUS_M = 100.0  # a placed detection this near a true target is drawn as true (1 degree of
# attitude error moves a ray meeting the ground 500 m away by up to about 50 m)


def read_truth(path: Path) -> tuple[np.ndarray, list[dict], list[dict]]:
    """(targets (K, 2) east/north, poses, frames) from the SITL's truth log."""
    targets = np.empty((0, 2))
    poses, frames = [], []
    if not path.exists():
        return targets, poses, frames
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue  # the SITL was stopped mid-line
        if rec.get("type") == "targets" and rec["east_m"]:
            targets = np.column_stack([rec["east_m"], rec["north_m"]])
        elif rec.get("type") == "pose":
            poses.append(rec)
        elif rec.get("type") == "frame":
            frames.append(rec)
    return targets, poses, frames


def summarize(sup: Supervisor, targets: np.ndarray, truth_frames: list[dict],
              start_unix_s: float | None) -> dict:
    """The numbers a search is judged by: targets found, time to first detection, entropy, distance.

    A target is *detected* when the camera reported it at least once, and *found* when a confirmed
    target of the final belief (P >= confirm_threshold) lies within TRUE_DETECTION_RADIUS_M of it:
    the service would send a team there. (Its own cell need not be the one: geolocation errs.)
    """
    detected = sorted({t["target"] for f in truth_frames for t in f.get("truth", []) if t["target"] >= 0})
    confirmed = np.array([[c.east_m, c.north_m] for c in sup.beliefs.confirmed_targets()]).reshape(-1, 2)
    found = len({int(k) for k in nearest_targets(confirmed, targets) if k >= 0})
    first = next((f for f in truth_frames if any(t["target"] >= 0 for t in f.get("truth", []))), None)
    t0 = truth_frames[0]["capture_time_unix_s"] if truth_frames else start_unix_s
    s = sup.summary()
    s.update({
        "planner": sup.settings.replanning.planner,
        "targets_total": int(len(targets)),
        "targets_detected": len(detected),
        "targets_found": found,
        "likely_target_cells": int(np.count_nonzero(sup.belief.prob[sup.belief.inside] >= CONFIDENCE_THRESHOLD)),
        "time_to_first_detection_s": None if first is None or t0 is None else round(first["capture_time_unix_s"] - t0, 1),
        "false_detections": sum(1 for f in truth_frames for t in f.get("truth", []) if t["target"] < 0),
        "true_detections": sum(1 for f in truth_frames for t in f.get("truth", []) if t["target"] >= 0),
        "plan_iterations": plan_iterations(sup.store.run_dir / "events.jsonl"),
        "entropy_reduction_bits": round(sup.prior_entropy_bits - sup.belief.entropy_bits(), 2),
        "entropy_over_time": [{"t_s": round(t - (t0 or t), 1), "entropy_bits": round(h, 2)} for t, h in sup.entropy_track],
    })
    return s


def plan_iterations(events_path: Path) -> list[int]:
    """The iteration count of each plan of the flight, in order, from the event log."""
    counts = []
    for line in events_path.read_text().splitlines() if events_path.exists() else []:
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if rec.get("event") == "planned":
            counts.append(int(rec["iterations"]))
    return counts


def nearest_targets(points_en_m: np.ndarray, targets_en_m: np.ndarray, radius_m: float = TRUE_DETECTION_RADIUS_M) -> np.ndarray:
    """Per point, the index of the nearest true target within `radius_m` [m], or -1: the truth rule of
    the report's true detections, the summary's found targets and the campaign's true confirmations."""
    points, targets = np.asarray(points_en_m, dtype=float).reshape(-1, 2), np.asarray(targets_en_m, dtype=float).reshape(-1, 2)
    if not len(points) or not len(targets):
        return np.full(len(points), -1, dtype=np.int64)
    d = np.linalg.norm(points[:, None, :] - targets[None, :, :], axis=-1)
    nearest = d.argmin(axis=1)
    return np.where(d[np.arange(len(points)), nearest] <= radius_m, nearest, -1)


def near_a_target(points_en_m: np.ndarray, targets_en_m: np.ndarray, radius_m: float = TRUE_DETECTION_RADIUS_M) -> np.ndarray:
    """Per point, whether a true target lies within `radius_m` [m]: the report's true detections."""
    return nearest_targets(points_en_m, targets_en_m, radius_m) >= 0
