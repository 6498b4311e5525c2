"""Confirmed targets: the belief's cells at or above the service's `confirm_threshold` (pure numpy).

Each confirmed target is one entry, at its most certain cell's centre, with its WGS84 position
and its belief (cells within `confirm_merge_m` of it are the same target); the ground station
hears of each once (`status_line`, at most 50 characters with the prefix).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.geo import Origin


@dataclass(frozen=True)
class ConfirmedTarget:
    cell: int  # flat BeliefGrid index
    east_m: float  # cell centre in the mission's local frame [m]
    north_m: float
    lat_deg: float
    lon_deg: float
    prob: float  # P(target in cell)

    def status_line(self) -> str:
        """'target 39.70123 -74.60345 P 0.93': 42 characters at most, 50 with the TIGRIS prefix."""
        return f"target {self.lat_deg:.5f} {self.lon_deg:.5f} P {self.prob:.2f}"

    def to_json(self) -> dict:
        return {"cell": self.cell, "lat_deg": round(self.lat_deg, 7), "lon_deg": round(self.lon_deg, 7),
                "east_m": round(self.east_m, 1), "north_m": round(self.north_m, 1), "p": round(self.prob, 4)}


def confirmed_targets(belief: BeliefGrid, origin: Origin, threshold: float, merge_m: float = 0.0,
                      announced: Iterable[ConfirmedTarget] = ()) -> list[ConfirmedTarget]:
    """The search area's cells with P >= `threshold`, most certain first, one per target.

    A cell within `merge_m` of a more certain one, or of one in `announced`, is the same target
    (a hiker's detections spread over neighbouring cells) and is left out; so are the announced cells.
    """
    cells = np.flatnonzero(belief.inside & (belief.prob >= threshold))
    cells = cells[np.argsort(-belief.prob[cells], kind="stable")]
    east, north = belief.centres_east_m[cells], belief.centres_north_m[cells]
    lat, lon, _ = origin.to_geodetic(east, north, np.zeros_like(east))
    lat, lon = np.atleast_1d(lat), np.atleast_1d(lon)
    kept = [(t.east_m, t.north_m) for t in announced]
    found = []
    for k, c in enumerate(cells):
        if any(math.hypot(east[k] - e, north[k] - n) <= merge_m for e, n in kept):
            continue
        kept.append((east[k], north[k]))
        found.append(ConfirmedTarget(int(c), float(east[k]), float(north[k]), float(lat[k]), float(lon[k]),
                                     float(belief.prob[c])))
    return found
