"""Confirmed targets: cells at or above `observations.confirm_threshold`, with WGS84 positions,
and the STATUSTEXT line each one sends (STATUSTEXT.text is 50 characters at most)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.errors import ConfigError
from tigris_companion.service.confirmed import ConfirmedTarget, confirmed_targets
from tigris_companion.service.settings import parse_settings
from tigris_companion.service.statustext import MAX_TEXT, PREFIX


def test_cells_at_or_above_the_threshold_most_certain_first(default_mission):
    belief = BeliefGrid.from_mission(default_mission)
    inside = np.flatnonzero(belief.inside)
    a, b, c = inside[10], inside[500], inside[900]
    belief.prob[[a, b, c]] = [0.93, 0.97, 0.89]
    origin = default_mission.origin.geo()
    found = confirmed_targets(belief, origin, 0.9)
    assert [t.cell for t in found] == [b, a], "0.89 is not confirmed; 0.97 comes first"
    lat, lon, _ = origin.to_geodetic(belief.centres_east_m[a], belief.centres_north_m[a], 0.0)
    assert (found[1].lat_deg, found[1].lon_deg) == (pytest.approx(float(lat)), pytest.approx(float(lon)))
    assert found[1].status_line() == f"target {float(lat):.5f} {float(lon):.5f} P 0.93"
    outside = np.flatnonzero(~belief.inside)
    if len(outside):
        belief.prob[outside[0]] = 0.99
        assert outside[0] not in [t.cell for t in confirmed_targets(belief, origin, 0.9)], "only the search area"


def test_neighbouring_confirmed_cells_are_one_target_at_the_most_certain_cell(default_mission):
    belief = BeliefGrid.from_mission(default_mission)
    g = belief.geometry
    hiker, beside, diagonal, far = (g.cell_index(0.0, 0.0), g.cell_index(50.0, 0.0), g.cell_index(50.0, 50.0),
                                    g.cell_index(400.0, 0.0))
    belief.prob[[hiker, beside, diagonal, far]] = [0.95, 0.99, 0.93, 0.91]
    origin = default_mission.origin.geo()
    assert [t.cell for t in confirmed_targets(belief, origin, 0.9, merge_m=100.0)] == [beside, far]
    assert len(confirmed_targets(belief, origin, 0.9, merge_m=0.0)) == 4, "0 m: every cell is its own target"
    # What was announced stays the target: a more certain neighbour later is not news; a new place is.
    announced = confirmed_targets(belief, origin, 0.9, merge_m=100.0)[:1]
    belief.prob[hiker] = 0.999
    later = confirmed_targets(belief, origin, 0.9, merge_m=100.0, announced=announced)
    assert [t.cell for t in later] == [far]


@pytest.mark.parametrize("lat,lon", [(39.70123, -74.60345), (-89.99999, -179.99999), (0.0, 0.0)])
def test_the_status_line_fits_statustext(lat, lon):
    line = PREFIX + ConfirmedTarget(0, 0.0, 0.0, lat, lon, 0.999999).status_line()
    assert len(line) <= MAX_TEXT
    assert re.fullmatch(r"TIGRIS: target -?\d+\.\d{5} -?\d+\.\d{5} P \d\.\d\d", line), line


def test_confirm_threshold_setting():
    minimal = "link:\n  url: udpin:127.0.0.1:14551\nmission_file: m.yaml\ndata_dir: runs\n"
    assert parse_settings(minimal).observations.confirm_threshold == 0.9
    assert parse_settings(minimal + "observations: {confirm_threshold: 0.95}\n").observations.confirm_threshold == 0.95
    assert parse_settings(minimal).observations.confirm_merge_m == 100.0
    with pytest.raises(ConfigError, match="confirm_merge_m"):
        parse_settings(minimal + "observations: {confirm_merge_m: -1}\n")
    for bad in ("0.5", "1.0", "nan", "high"):
        with pytest.raises(ConfigError, match="confirm_threshold"):
            parse_settings(minimal + f"observations: {{confirm_threshold: {bad}}}\n")
