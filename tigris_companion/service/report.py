"""A flight's report: a picture and a GeoJSON of the prior, final belief, track, plans, detections
and confirmed targets.

Detections are the service's placed ones (where their rays met the ground). When the caller
knows which are true (the demo, from the SITL's truth) they are drawn and listed apart: true
ones as green plus signs, false ones as red crosses; otherwise all as orange dots.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tigris_companion.atomic import write_atomic
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.config import Mission
from tigris_companion.planning.plot import draw_belief, pyplot
from tigris_companion.service.confirmed import ConfirmedTarget


def _lonlat(mission: Mission, east_m, north_m) -> list[list[float]]:
    origin = mission.origin.geo()
    e = np.asarray(east_m, dtype=float)
    n = np.asarray(north_m, dtype=float)
    lat, lon, _ = origin.to_geodetic(e, n, np.zeros_like(e))
    return np.column_stack([np.round(np.atleast_1d(lon), 7), np.round(np.atleast_1d(lat), 7)]).tolist()


def geojson(mission: Mission, track_en_m: np.ndarray, plans: list[np.ndarray], detections_en_m: np.ndarray,
            targets_en_m: np.ndarray | None, detection_true: np.ndarray | None = None,
            confirmed: list[ConfirmedTarget] = ()) -> dict:
    """A FeatureCollection (WGS84 lon/lat): area, flown track, planned paths, detections (with `true`
    when known), true targets, confirmed targets (with P)."""
    area = mission.area_en_m
    ring = _lonlat(mission, area[:, 0], area[:, 1])
    features = [{"type": "Feature", "properties": {"kind": "search_area", "name": mission.name},
                 "geometry": {"type": "Polygon", "coordinates": [ring + ring[:1]]}}]
    if len(track_en_m) >= 2:
        features.append({"type": "Feature", "properties": {"kind": "flown_track"},
                         "geometry": {"type": "LineString", "coordinates": _lonlat(mission, track_en_m[:, 0], track_en_m[:, 1])}})
    for k, poses in enumerate(plans):
        features.append({"type": "Feature", "properties": {"kind": "planned_path", "plan": k},
                         "geometry": {"type": "LineString", "coordinates": _lonlat(mission, poses[:, 0], poses[:, 1])}})
    def point(props: dict, lon_lat: list[float]) -> dict:
        return {"type": "Feature", "properties": props, "geometry": {"type": "Point", "coordinates": lon_lat}}

    if len(detections_en_m):
        for k, lon_lat in enumerate(_lonlat(mission, detections_en_m[:, 0], detections_en_m[:, 1])):
            truth = {} if detection_true is None else {"true": bool(detection_true[k])}
            features.append(point({"kind": "detection", **truth}, lon_lat))
    if targets_en_m is not None and len(targets_en_m):
        features += [point({"kind": "target_truth"}, ll) for ll in _lonlat(mission, targets_en_m[:, 0], targets_en_m[:, 1])]
    features += [point({"kind": "confirmed_target", "p": round(t.prob, 4), "cell": t.cell},
                       [round(t.lon_deg, 7), round(t.lat_deg, 7)]) for t in confirmed]
    return {"type": "FeatureCollection", "features": features}


def _draw_detections(ax, detections_en_m: np.ndarray, detection_true: np.ndarray | None) -> None:
    if not len(detections_en_m):
        return
    if detection_true is None:
        ax.plot(detections_en_m[:, 0], detections_en_m[:, 1], ".", color="orange", ms=4,
                label=f"detections ({len(detections_en_m)})")
        return
    true = np.asarray(detection_true, dtype=bool)
    for mask, marker, colour, what in ((~true, "x", "red", "false"), (true, "+", "springgreen", "true")):
        if mask.any():
            ax.plot(detections_en_m[mask, 0], detections_en_m[mask, 1], marker, color=colour, ms=6, mew=1.2,
                    label=f"{what} detections ({int(mask.sum())})")


def _draw_terrain(ax, ground) -> None:
    """Contours of a mission's ground every 50 m (labelled every 100 m) over a belief picture."""
    rows, cols = ground.heights_amsl_m.shape
    e = ground.south_west_en_m[0] + ground.step_m * np.arange(cols)
    n = ground.south_west_en_m[1] + ground.step_m * np.arange(rows)
    h = ground.heights_amsl_m
    lo, hi = np.floor(np.nanmin(h) / 50) * 50, np.ceil(np.nanmax(h) / 50) * 50
    lines = ax.contour(e, n, h, levels=np.arange(lo, hi + 1, 50), colors="white", linewidths=0.5, alpha=0.45)
    ax.clabel(lines, levels=[v for v in lines.levels if v % 100 == 0], fmt="%.0f m", fontsize=6, inline=True)


TEAM_COLOURS = ("deepskyblue", "orange", "lime", "magenta", "white", "yellow", "red", "cyan")


def write_report(out_dir: Path, mission: Mission, prior: BeliefGrid, final: BeliefGrid, track_en_m: np.ndarray,
                 plans: list[np.ndarray], detections_en_m: np.ndarray, targets_en_m: np.ndarray | None,
                 title: str, *, detection_true: np.ndarray | None = None,
                 confirmed: list[ConfirmedTarget] = (), tracks_en_m: tuple[np.ndarray, ...] = ()) -> list[Path]:
    """Write `report.png` and `report.geojson` into `out_dir`; returns their paths.

    `detection_true`: per detection, whether it was of a true target (None: unknown). `tracks_en_m`:
    several aircraft's tracks, each in its own colour (instead of `track_en_m`'s one).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    plt = pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(15, 7), dpi=100)
    vmax = float(np.nanmax(prior.as_image()))
    img = draw_belief(left, prior, mission.area_en_m, "prior belief and planned paths", vmax=vmax)
    for k, poses in enumerate(plans):
        left.plot(poses[:, 0], poses[:, 1], lw=1.0, alpha=0.5 + 0.5 * (k == len(plans) - 1),
                  color="lime" if k == len(plans) - 1 else "deepskyblue", label="last plan" if k == len(plans) - 1 else None)
    draw_belief(right, final, mission.area_en_m, "final belief, flown track, detections", vmax=vmax)
    if mission.ground is not None:
        for ax in (left, right):
            _draw_terrain(ax, mission.ground)
    if len(tracks_en_m) > 1:
        for k, track in enumerate(tracks_en_m):
            right.plot(track[:, 0], track[:, 1], color=TEAM_COLOURS[k % len(TEAM_COLOURS)], lw=0.9, alpha=0.85,
                       label=f"aircraft a{k + 1}")
    elif len(track_en_m):
        right.plot(track_en_m[:, 0], track_en_m[:, 1], color="deepskyblue", lw=0.8, alpha=0.7, label="flown track")
    _draw_detections(right, detections_en_m, detection_true)
    if targets_en_m is not None and len(targets_en_m):
        right.plot(targets_en_m[:, 0], targets_en_m[:, 1], "o", mfc="none", color="white", ms=12, mew=1.5,
                   label="true targets")
    if confirmed:
        right.plot([t.east_m for t in confirmed], [t.north_m for t in confirmed], "D", mfc="none", color="magenta",
                   ms=10, mew=1.5, label=f"confirmed targets ({len(confirmed)})")
    for ax in (left, right):
        ax.legend(loc="lower right", fontsize=8, framealpha=0.6)
    fig.colorbar(img, ax=[left, right], label="P(target in cell)", shrink=0.8)
    fig.suptitle(title)
    png = out_dir / "report.png"
    fig.savefig(png)
    plt.close(fig)
    gj = out_dir / "report.geojson"
    write_atomic(gj, json.dumps(geojson(mission, track_en_m, plans, detections_en_m, targets_en_m, detection_true,
                                        confirmed)).encode())
    return [png, gj]
