"""Compare a downloaded mission with the one uploaded, through the autopilot's storage model (pure).

Each uploaded item is first turned into what the autopilot stores and sends back
(``Dialect.read_back``, the table in docs/mavlink.md): ArduPlane returns DO_CHANGE_SPEED with
frame 0 and x = y = z = 0, truncates altitudes to centimetres and radii to whole metres, answers
with the non-INT frame numbers; PX4 drops a waypoint's pass radius and wraps its yaw. A
difference the table predicts is therefore not a difference; every other one is, on every field
(frame, params 1-4, x, y, z, autocontinue) of every item. The home at seq 0 (ArduPilot) comes
back as the vehicle's current home and is not compared.
"""

from __future__ import annotations

import math

from tigris_companion.autopilot.dialect import Dialect, ItemRefused, dialect
from tigris_companion.autopilot.messages import MissionItem

FLOAT32_REL_TOL = 1e-6  # params and z travel as float32
FLOAT_ABS_TOL = 1e-6


def _same(a: float, b: float, resolution: float = 0.0) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= resolution + max(FLOAT_ABS_TOL, FLOAT32_REL_TOL * max(abs(a), abs(b)))


def _expected(model: Dialect, item: MissionItem) -> tuple[MissionItem, str]:
    try:
        return model.read_back(item), ""
    except ItemRefused as refused:
        return item, f" ({model.name} would refuse it: {refused})"


def item_differences(model: Dialect, sent: MissionItem, got: MissionItem) -> list[str]:
    """Every field of ``got`` that differs from what ``model`` predicts for ``sent``."""
    where = f"seq {sent.seq}"
    if sent.command != got.command:
        return [f"{where}: command is {got.command}, expected {sent.command}"]
    want, note = _expected(model, sent)
    out = []
    for name in ("frame", "x", "y", "autocontinue"):
        w, g = getattr(want, name), getattr(got, name)
        if w != g:
            out.append(f"{where}: {name} is {g}, expected {w} (sent {getattr(sent, name)}){note}")
    for name in ("param1", "param2", "param3", "param4", "z"):
        w, g = getattr(want, name), getattr(got, name)
        if not _same(w, g, model.z_resolution_m if name == "z" else 0.0):
            out.append(f"{where}: {name} is {g:g}, expected {w:g} (sent {getattr(sent, name):g}){note}")
    return out


def differences(expected: list[MissionItem], got: list[MissionItem], *, kind: str | Dialect) -> list[str]:
    """Readable differences, one per field and item ("seq 1: frame is 2, expected 0 (sent 2)");
    empty when the vehicle holds ``expected``. ``kind`` names the dialect whose storage model applies.
    """
    model = dialect(kind)
    out: list[str] = []
    if len(expected) != len(got):
        out.append(f"count: uploaded {len(expected)} items, vehicle holds {len(got)}")
    for sent, held in zip(expected, got):
        if model.home_at_seq0 and sent.seq == 0:
            continue
        out += item_differences(model, sent, held)
    return out


def known_differences(known: list[MissionItem], got: list[MissionItem], *, kind: str | Dialect) -> list[str]:
    """``differences`` for the items the companion knows the vehicle holds, each at its own seq
    (a mission of two regions, one of them partly written by a failed transfer); empty when
    every known item is held."""
    model = dialect(kind)
    by_seq = {item.seq: item for item in got}
    out: list[str] = []
    for sent in known:
        if model.home_at_seq0 and sent.seq == 0:
            continue
        held = by_seq.get(sent.seq)
        out += [f"seq {sent.seq}: missing (vehicle holds {len(got)} items)"] if held is None else \
            item_differences(model, sent, held)
    return out
