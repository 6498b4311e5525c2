"""`tigris-companion sitl` end to end in-process: observation datagrams, the truth log, usage errors."""

from __future__ import annotations

import json
import socket

import pytest

from tigris_companion.cli import main

pytestmark = pytest.mark.slow


def test_sitl_runs_sends_frames_and_logs_the_truth(tmp_path):
    feed = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    feed.bind(("127.0.0.1", 0))
    feed.settimeout(0.0)
    port = feed.getsockname()[1]
    log = tmp_path / "truth.jsonl"
    try:
        code = main(["sitl", "--speedup", "10000", "--duration-s", "30", "--mavlink", "udpin:127.0.0.1:0",
                     "--observations", f"udp:127.0.0.1:{port}", "--truth-log", str(log), "--seed", "4",
                     "--wind-m-s", "3,-2", "--frame-rate-hz", "2", "--start=-1000,-1200,130,90"])
        assert code == 0
        datagrams = []
        while True:
            try:
                datagrams.append(json.loads(feed.recv(65536)))
            except BlockingIOError:
                break
    finally:
        feed.close()
    assert len(datagrams) == 61, "2 frames per simulated second for 30 s (both ends), one datagram each"
    records = [json.loads(line) for line in log.read_text().splitlines()]
    kinds = [r["type"] for r in records]
    assert kinds[:2] == ["session", "targets"]
    assert records[0]["seed"] == 4 and records[0]["wind_en_m_s"] == [3.0, -2.0]
    assert 290 <= kinds.count("pose") <= 310
    pose = next(r for r in records if r["type"] == "pose")
    assert abs(pose["east_m"] + 1000) < 5 and abs(pose["north_m"] + 1200) < 5 and abs(pose["up_m"] - 130) < 2
    assert abs(pose["heading_rad"] - 1.5708) < 0.05, "--start sets the pose"
    frames = [r for r in records if r["type"] == "frame"]
    assert [f["frame_id"] for f in frames] == [d["frame"]["frame_id"] for d in datagrams] == list(range(61))
    first = datagrams[0]
    assert first["version"] == 1
    assert set(first["frame"]) == {"capture_time_unix_s", "frame_id", "camera_id", "detections"}
    times = [d["frame"]["capture_time_unix_s"] for d in datagrams]
    assert all(abs((b - a) - 0.5) < 0.03 for a, b in zip(times, times[1:])), "capture times on the simulated clock"
    for d, f in zip(datagrams, frames):
        assert len(d["frame"]["detections"]) == len(f["truth"])
        for det in d["frame"]["detections"]:
            assert set(det) == {"u", "v", "score", "label"}
            assert -1 <= det["u"] <= 1 and -1 <= det["v"] <= 1 and 0 <= det["score"] <= 1
    assert sum(len(d["frame"]["detections"]) for d in datagrams) > 0
    targets = records[1]
    assert len(targets["east_m"]) == len(targets["north_m"]) == len(targets["cell"]) > 0


@pytest.mark.parametrize("argv,code", [
    (["--speedup", "0"], 2),
    (["--speedup", "fast"], 2),
    (["--wind-m-s", "3"], 2),
    (["--start", "0,0,-5,0"], 2),
    (["--observations", "tcp:127.0.0.1:1"], 2),
    (["--mavlink", "serial:/dev/null:57600"], 2),
    (["--mission", "/nonexistent/mission.yaml"], 3),
    (["--param", "ROLL_LIMIT=45"], 2),
    (["--param", "ROLL_LIMIT_DEG=120"], 2),
    (["--param", "WP_RADIUS"], 2),
    (["--param", "NAVL1_PERIOD=abc"], 2),
])
def test_usage_and_config_errors(argv, code, capsys):
    try:
        result = main(["sitl", "--duration-s", "1", "--mavlink", "udpin:127.0.0.1:0", *argv])
    except SystemExit as exit_:
        result = exit_.code
    assert result == code
    assert "Traceback" not in capsys.readouterr().err


def test_truth_log_plot(tmp_path):
    from tigris_companion.sitl.plot_truth import main as plot_main, read_truth

    log, png = tmp_path / "truth.jsonl", tmp_path / "truth.png"
    assert main(["sitl", "--speedup", "10000", "--duration-s", "60", "--mavlink", "udpin:127.0.0.1:0",
                 "--truth-log", str(log), "--targets", "30"]) == 0
    assert plot_main([str(log), str(png)]) == 0
    assert png.stat().st_size > 10_000
    groups = read_truth(log)
    assert len(groups["targets"][0]["east_m"]) == 30
    assert len(groups["frame"]) == 121


def test_speedup_max_runs_below_normal_priority_and_restores_it(monkeypatch):
    import os

    calls = []
    monkeypatch.setattr(os, "getpriority", lambda which, who: 0)
    monkeypatch.setattr(os, "setpriority", lambda which, who, value: calls.append(value))
    assert main(["sitl", "--speedup", "max", "--duration-s", "2", "--mavlink", "udpin:127.0.0.1:0"]) == 0
    assert calls == [10, 0]


@pytest.mark.parametrize("value,message", [
    ("ROLL_LIMIT=45", "unknown parameter 'ROLL_LIMIT'"),
    ("ROLL_LIMIT_DEG=120", "ROLL_LIMIT_DEG: '120' is outside [0, 90]"),
    ("WP_RADIUS", "expected NAME=VALUE"),
    ("NAVL1_PERIOD=nan", "NAVL1_PERIOD: 'nan' is outside [1, 60]"),
])
def test_bad_param_names_the_problem(value, message, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["sitl", "--duration-s", "1", "--mavlink", "udpin:127.0.0.1:0", "--param", value])
    assert exit_.value.code == 2
    assert message in capsys.readouterr().err


def test_params_from_the_command_line_reach_the_autopilot():
    import argparse

    from tigris_companion.commands.sitl import configure
    from tigris_companion.config import load_mission
    from tigris_companion.sitl.runner import SitlSession, SitlSettings

    parser = argparse.ArgumentParser()
    configure(parser)
    args = parser.parse_args(["--param", "ROLL_LIMIT_DEG=30", "--param", "WP_RADIUS=50"])
    assert args.param == [("ROLL_LIMIT_DEG", 30.0), ("WP_RADIUS", 50.0)]
    with SitlSession(load_mission(), SitlSettings(mavlink_url="udpin:127.0.0.1:0", params=tuple(args.param))) as s:
        assert s.aircraft.parameters.get("ROLL_LIMIT_DEG") == pytest.approx(30.0)
        assert s.aircraft.parameters.get("WP_RADIUS") == 50.0
        assert s.aircraft.controller.p.bank_limit_rad == pytest.approx(0.5235987755982988)
