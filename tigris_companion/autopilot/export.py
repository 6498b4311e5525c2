"""Export mission items as a QGroundControl ``.plan`` file or a ``QGC WPL 110`` file (pure).

QGC ``.plan`` (QGroundControl's JSON plan format, mission version 2): home goes into
``plannedHomePosition``, not into ``items``. ``QGC WPL 110`` (Mission Planner's text format):
one tab-separated line per item, seq 0 is home; positions in plain degrees with the non-INT
frame numbers, as those tools write them.
"""

from __future__ import annotations

import json

from tigris_companion.autopilot.dialect import dialect
from tigris_companion.autopilot.mavlink_ids import FRAME_TO_NON_INT, GLOBAL_FRAMES, MavFrame
from tigris_companion.autopilot.messages import MissionItem

QGC_VEHICLE_FIXED_WING = 1  # MAV_TYPE_FIXED_WING
QGC_ALTITUDE_MODE = {  # QGC's AltitudeMode: 1 relative, 2 AMSL, 3 terrain-frame
    MavFrame.GLOBAL_RELATIVE_ALT: 1,
    MavFrame.GLOBAL: 2,
    MavFrame.GLOBAL_TERRAIN_ALT: 3,
}


def _non_int(frame: int) -> int:
    return int(FRAME_TO_NON_INT.get(frame, frame))


def qgc_plan(items: list[MissionItem], *, kind: str, home: tuple[float, float, float], cruise_speed_m_s: float) -> dict:
    """The ``.plan`` JSON object. ``home`` is (lat_deg, lon_deg, alt_amsl_m)."""
    out = []
    for jump_id, item in enumerate(dialect(kind).flown(items), start=1):
        frame = _non_int(item.frame)
        positional = item.frame in GLOBAL_FRAMES
        params = [item.param1, item.param2, item.param3, item.param4,
                  item.lat_deg if positional else 0, item.lon_deg if positional else 0, item.z if positional else 0]
        entry = {
            "type": "SimpleItem",
            "autoContinue": bool(item.autocontinue),
            "command": item.command,
            "doJumpId": jump_id,
            "frame": frame,
            "params": params,
        }
        if positional:
            entry["Altitude"] = item.z
            entry["AltitudeMode"] = QGC_ALTITUDE_MODE.get(frame, 1)
            entry["AMSLAltAboveTerrain"] = None
        out.append(entry)
    global_mode = next((e["AltitudeMode"] for e in out if "AltitudeMode" in e), 1)
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "tigris-companion",
        "mission": {
            "version": 2,
            "firmwareType": dialect(kind).qgc_firmware,
            "vehicleType": QGC_VEHICLE_FIXED_WING,
            "cruiseSpeed": cruise_speed_m_s,
            "hoverSpeed": cruise_speed_m_s,
            "globalPlanAltitudeMode": global_mode,
            "plannedHomePosition": list(home),
            "items": out,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }


def qgc_plan_text(items: list[MissionItem], **kwargs) -> str:
    return json.dumps(qgc_plan(items, **kwargs), indent=2) + "\n"


def _fmt(value: float) -> str:
    return f"{value:.8f}".rstrip("0").rstrip(".") if value != int(value) else f"{int(value)}"


def wpl_text(items: list[MissionItem], *, kind: str, home: tuple[float, float, float]) -> str:
    """The ``QGC WPL 110`` text. Seq 0 is home; ``home`` is (lat_deg, lon_deg, alt_amsl_m)."""
    lines = ["QGC WPL 110"]
    lat, lon, alt = home
    lines.append("\t".join(["0", "1", str(int(MavFrame.GLOBAL)), "16", "0", "0", "0", "0",
                            f"{lat:.8f}", f"{lon:.8f}", f"{alt:.3f}", "1"]))
    for seq, item in enumerate(dialect(kind).flown(items), start=1):
        positional = item.frame in GLOBAL_FRAMES
        fields = [
            str(seq), "0", str(_non_int(item.frame)), str(item.command),
            _fmt(item.param1), _fmt(item.param2), _fmt(item.param3), _fmt(item.param4),
            f"{item.lat_deg:.8f}" if positional else "0",
            f"{item.lon_deg:.8f}" if positional else "0",
            f"{item.z:.3f}" if positional else "0",
            str(item.autocontinue),
        ]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def parse_wpl(text: str) -> list[MissionItem]:
    """Read a ``QGC WPL 110`` file back into items (seq 0 = home), frames as written."""
    rows = [line.split("\t") for line in text.splitlines() if line.strip()]
    if not rows or rows[0][0].strip() != "QGC WPL 110":
        raise ValueError("not a QGC WPL 110 file")
    items = []
    for row in rows[1:]:
        seq, current, frame, command, p1, p2, p3, p4, x, y, z, auto = row
        frame_i = int(frame)
        positional = frame_i in GLOBAL_FRAMES
        items.append(MissionItem(
            seq=int(seq), command=int(command), frame=frame_i, current=int(current),
            param1=float(p1), param2=float(p2), param3=float(p3), param4=float(p4),
            x=round(float(x) * 1e7) if positional else int(float(x)),
            y=round(float(y) * 1e7) if positional else int(float(y)),
            z=float(z), autocontinue=int(auto),
        ))
    return items
