"""Figures for the frame intake on the default mission (not a test; prints timings).

    .venv/bin/python tests/service/bench_intake.py [DIR]

DIR (default: a temporary directory) is where the run-store figures are measured: put it on
the companion's SD card to see its fsync cost.
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
import time
from pathlib import Path


from tigris_companion.belief.camera import Camera
from tigris_companion.belief.coverage import Coverage
from tigris_companion.belief.frame_update import Detection, Pose, apply_frame
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.belief.sensor import SensorModel
from tigris_companion.config import load_mission
from tigris_companion.feed.wire import parse_frame
from tigris_companion.service.observations import PosedFrame
from tigris_companion.service.pose_history import PoseHistory
from tigris_companion.service.run_store import RunStore


def per_call_us(fn, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def main(directory: Path) -> None:
    m = load_mission()
    belief = BeliefGrid.from_mission(m)
    cam = Camera.from_config(m.camera)
    sensor = SensorModel.from_config(m.sensor)
    cov = Coverage(cam, belief.geometry, belief.inside, sensor.cutoff_m, arc_chord_m=25.0)
    pose = Pose(0.0, -300.0, -200.0, 120.0, math.radians(30), 0.03, 0.2)
    dets = [Detection(0.1, 0.3, 0.9, "person"), Detection(-0.4, 0.6, 0.7, "person")]
    print(f"grid {belief.geometry.shape} cells of {m.grid.cell_size_m:g} m; footprint "
          f"{apply_frame(belief.copy(), cov, sensor, pose, dets).footprint_cells} cells")
    print(f"apply_frame (2 detections): {per_call_us(lambda: apply_frame(belief, cov, sensor, pose, dets), 300):.0f} us")

    h = PoseHistory(m.origin.geo())
    h.add_system_time(int(1.7e15), 0)
    for k in range(4096):
        lat, lon, _ = m.origin.geo().to_geodetic(k * 2.0, 0.0, 0.0)
        h.add_position(k * 100, float(lat), float(lon), 120.0)
        h.add_attitude(k * 100 + 5, 0.0, 0.0, 1.0)
    t = 1.7e9 + 200.05
    print(f"PoseHistory.at (4096 samples per stream): {per_call_us(lambda: h.at(t), 5000):.1f} us")
    lat, lon, _ = m.origin.geo().to_geodetic(1.0, 2.0, 0.0)
    print(f"PoseHistory.add_position: {per_call_us(lambda: h.add_position(409_700, float(lat), float(lon), 120.0), 5000):.1f} us")

    datagram = json.dumps({"version": 1, "frame": {"capture_time_unix_s": t, "frame_id": 1, "camera_id": "forward",
                                                   "detections": [d.to_json() for d in dets]}}).encode()
    print(f"parse_frame ({len(datagram)} B, 2 detections): {per_call_us(lambda: parse_frame(datagram), 20000):.1f} us")

    with RunStore.create(directory / "bench-data", {"mission_name": m.name}) as store:
        record = PosedFrame(parse_frame(datagram), pose).to_json()
        print(f"RunStore.append_observation (fsync) in {directory}: "
              f"{per_call_us(lambda: store.append_observation(record), 200) / 1000:.2f} ms")
        print(f"RunStore.append_observations, 20 per batch: "
              f"{per_call_us(lambda: store.append_observations([record] * 20), 50) / 1000:.2f} ms per batch")
        print(f"RunStore.save_belief ({belief.prob.nbytes // 1024} kB): "
              f"{per_call_us(lambda: store.save_belief(belief, applied_through_seq=0, budget_used_m=0.0), 50) / 1000:.2f} ms")
        print(f"RunStore.record_budget: {per_call_us(lambda: store.record_budget(1.0), 200) / 1000:.2f} ms")


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            main(Path(tmp))
