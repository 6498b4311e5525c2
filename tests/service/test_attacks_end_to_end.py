"""Forged camera frames and forged MAVLink against a running service and the JSBSim SITL (issue 15).

The SITL camera tags its frames with the feed key; a second process on the same computer sends
untagged frames with score 0.99 (issue 15 posed and applied 30 of those) and, from another
local port, a HEARTBEAT as 1/1 in MANUAL and a GLOBAL_POSITION_INT with a jumped time_boot_ms
(issue 15: 40 "operator took control" events and a cleared pose history). None may count.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tigris_companion.config import load_mission
from tigris_companion.feed.wire import DropReason
from tigris_companion.free_ports import free_udp_ports
from tigris_companion.service.run_store import RunStore
from tigris_companion.service.settings import parse_settings
from tigris_companion.service.supervisor import State, Supervisor

from tests.service.sitl_flight import REPO, Relay, events, settings_yaml, short_mission

pytestmark = pytest.mark.slow
WALL_LIMIT_S = 150.0
FORGED_ID = 1_000_000_000


def _forged_frame(frame_id: int, unix_s: float) -> bytes:
    return json.dumps({"version": 1, "frame": {"capture_time_unix_s": unix_s, "frame_id": frame_id,
                                               "camera_id": "sitl-forward",
                                               "detections": [{"u": 0.0, "v": 0.0, "score": 0.99, "label": "person"}]}}).encode()


def test_forged_frames_and_forged_mavlink_change_nothing(tmp_path):
    key_file = tmp_path / "feed.key"
    key_file.write_text(os.urandom(32).hex())
    key_file.chmod(0o600)
    mission_path = short_mission(tmp_path)
    obs_port, sitl_port = free_udp_ports(2)
    with open(tmp_path / "sitl.log", "wb") as sitl_log:
        sitl = subprocess.Popen(
            [sys.executable, "-m", "tigris_companion.cli", "sitl", "--mission", str(mission_path),
             "--mavlink", f"udpin:127.0.0.1:{sitl_port}", "--observations", f"udp:127.0.0.1:{obs_port}",
             "--observations-key", str(key_file), "--speedup", "10", "--seed", "3", "--targets", "1"],
            stdout=sitl_log, stderr=subprocess.STDOUT, cwd=REPO)
        relay = Relay(sitl_port)
        data_dir = tmp_path / "runs"
        settings = parse_settings(settings_yaml(mission_path, data_dir, relay.port, obs_port, **{
            "observations__key_file": str(key_file), "observations__camera_ids": ["sitl-forward"],
            "observations__allow_from": ["127.0.0.1"]}), "test settings")
        mission = load_mission(mission_path)
        store = RunStore.create(data_dir, {"mission": mission.name})
        t0 = time.monotonic()
        sup = Supervisor(settings, mission, store=store, seed=1, stop_requested=lambda: time.monotonic() - t0 > WALL_LIMIT_S)
        forger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        sent = {"frames": 0, "mavlink": 0}

        def hook(s):
            newest = s.history.newest_unix_s
            if s.state is not State.SEARCHING or newest is None or sent["frames"] >= 3000:
                return
            for _ in range(30):
                forger.sendto(_forged_frame(FORGED_ID + sent["frames"], newest), ("127.0.0.1", obs_port))
                sent["frames"] += 1
            forger.sendto(mavlink.MAVLink_heartbeat_message(1, 3, 0x81, 0, 4, 3).pack(mav), s.link.local_address)
            forger.sendto(mavlink.MAVLink_global_position_int_message(
                4_000_000, 397_400_000, -746_000_000, 120_000, 100_000, 0, 0, 0, 0).pack(mav), s.link.local_address)
            sent["mavlink"] += 2

        try:
            final = sup.run(on_step=hook)
        finally:
            sup.close()
            relay.close()
            forger.close()
            sitl.terminate()
            sitl.wait(10)
    assert final is State.DONE, sup.summary()
    assert sent["frames"] == 3000 and sent["mavlink"] >= 200
    c = sup.feed.counters
    assert c.dropped[DropReason.UNAUTHENTICATED] >= 2900  # a few may be lost by the kernel, none heard
    assert sup.counters.frames_applied > 100  # the tagged camera frames
    observed = [json.loads(line) for line in (store.run_dir / "observations.jsonl").read_text().splitlines()]
    assert all(r["frame"]["frame_id"] < FORGED_ID for r in observed) and len(observed) == sup.counters.frames_applied
    kinds = [e["event"] for e in events(data_dir)]
    assert "operator_took_control" not in kinds and sup.counters.operator_takeovers == 0
