"""Floods against the service's inputs, on loopback (a benchmark, not a test; issue 15).

    nice -n 10 python -m tigris_companion.bench.flood_bench --scenario allowlist [--seconds 20] [--rate 50000]

Starts the JSBSim SITL (``tigris-companion sitl``, real time, camera at 2 frames/s, truth log),
and runs the service's per-pass work as the supervisor's loop does it (``VehicleSession.pump``
for up to 20 ms, ``ObservationFeed.poll``, ``apply_frame`` per posed frame into the default
mission's belief) while a second process floods:

- ``allowlist``: forged frames (score 0.99, camera ``sitl-forward``, capture time now) from
  127.0.0.2 to the feed, which allows 127.0.0.1 only;
- ``key``: the same forged frames from 127.0.0.1 without a valid tag, the feed key on and the
  SITL camera tagging its frames;
- ``key-rotating``: the same from 127.0.0.1, the camera's own host, rotating over
  ``ROTATING_PORTS`` source ports (one datagram from each in turn), so that no single address
  sends enough bad tags to be blocked;
- ``open``: the same frames with no protection (the baseline the protections are for);
- ``mavlink-garbage``: garbage datagrams (plausible MAVLink 2 headers) to the companion's
  MAVLink port from another local port, while a 100-item mission is uploaded and verified
  (after the same upload clean); the companion is ``udpout`` to the SITL (deploy/companion-sitl.yaml);
- ``mavlink-garbage-udpin``: the same with the companion on ``udpin`` behind a relay process
  that forwards like mavlink-router's UdpEndpoint (deploy/companion.yaml);
- ``intake``: no SITL and no flood process: the CPU per datagram of ``ObservationFeed.receive()``
  on a filled socket, for each kind of datagram the floods above send (``--rate``, ``--seconds``
  unused).

Every flood goes to 127.0.0.1 only, sends at most ``rate x seconds`` datagrams and stops by
itself after ``seconds`` (+5 s grace). Prints the figures: the real camera's frames sent during
the flood (truth log) and applied, forged frames applied, the loop's pass time (p50/p99/max:
the watchdog is fed once per pass) and the datagrams the flood actually sent per second.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import queue
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tigris_companion.access import AddressRule
from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.mavlink_ids import COMP_ID_ONBOARD_COMPUTER
from tigris_companion.autopilot.mission_upload import UploadConfig, upload_mission
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.belief.frame_update import Detection, apply_frame
from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.belief.sensing import Sensing
from tigris_companion.bench.upload_bench import synthetic_mission
from tigris_companion.config import load_mission
from tigris_companion.feed.wire import Frame, sign_datagram
from tigris_companion.free_ports import free_udp_ports
from tigris_companion.service.observations import FeedPolicy, ObservationFeed
from tigris_companion.service.pose_history import PoseHistory
from tigris_companion.service.supervisor import LOOP_WAIT_S
from tigris_companion.service.telemetry import Odometer, Telemetry

FORGED_ID_BASE = 1_000_000_000  # forged frames' ids start here
CAMERA_ID = "sitl-forward"
SCENARIOS = ("allowlist", "key", "key-rotating", "open", "mavlink-garbage", "mavlink-garbage-udpin", "intake")
ROTATING_PORTS = 512  # source ports of the key-rotating flood: more than the feed tracks bad tags for


def _forged(frame_id: int) -> bytes:
    frame = Frame(round(time.time(), 3), frame_id, CAMERA_ID, (Detection(0.0, 0.0, 0.99, "person"),))
    return json.dumps(frame.datagram_json()).encode()


def _garbage(k: int) -> bytes:
    return (bytes([0xFD, 9, 0, k & 0xFF]) + bytes(17)) * 8


def flood(dest: tuple[str, int], source_host: str, kind: str, rate_hz: float, seconds: float, out,
          ports: int = 1) -> None:
    """Send ``rate_hz`` datagrams per second to ``dest`` (127.0.0.1 only) for ``seconds`` from ``ports``
    source ports in turn; put (sent, elapsed_s)."""
    assert dest[0] == "127.0.0.1"
    payloads = [_garbage(k) if kind == "garbage" else _forged(FORGED_ID_BASE + k) for k in range(2000)]
    if kind == "bad-tag":
        payloads = [p + os.urandom(32) for p in payloads]
    total = int(rate_hz * seconds)
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(ports)]
    try:
        for s in socks:
            s.bind((source_host, 0))
        out.put("sending")  # the measurement starts now (a loaded machine may take seconds to get here)
        sent, t0 = 0, time.monotonic()
        while sent < total:
            elapsed = time.monotonic() - t0
            if elapsed > seconds + 5.0:
                break
            due = min(int(elapsed * rate_hz), total) - sent
            if due <= 0:
                time.sleep(0.0005)
                continue
            for k in range(min(due, 500)):
                try:
                    socks[(sent + k) % ports].sendto(payloads[(sent + k) % len(payloads)], dest)
                except OSError:
                    pass
            sent += min(due, 500)
    finally:
        for s in socks:
            s.close()
    out.put((sent, time.monotonic() - t0))


class ServiceLoop:
    """The supervisor's per-pass intake: pump MAVLink, poll the feed, fold posed frames in."""

    def __init__(self, mavlink_url: str, feed_port: int, policy: FeedPolicy):
        mission = load_mission()
        self.link = Link.open(mavlink_url, source_system=1, source_component=COMP_ID_ONBOARD_COMPUTER, accept=(1, 1))
        self.history = PoseHistory(mission.origin.geo(), max_pose_gap_s=0.5)
        self.session = VehicleSession(self.link, on_message=Telemetry(self.history, Odometer(), time.monotonic).on_message)
        self.feed = ObservationFeed("127.0.0.1", feed_port, policy=policy)
        self.link.watch(self.feed.fileno(), self.feed.receive)  # as Supervisor.open does
        self.belief = BeliefGrid.from_mission(mission)
        _, self.sensor, self.coverage = Sensing.of(mission, self.belief)
        self.applied: list[tuple[int, float]] = []  # (frame_id, capture time) of frames folded in
        self.pass_s: list[float] = []

    def step(self) -> None:
        t0 = time.perf_counter()
        self.session.pump(LOOP_WAIT_S)
        for pf in self.feed.poll(self.history):
            apply_frame(self.belief, self.coverage, self.sensor, pf.pose, pf.frame.detections)
            self.applied.append((pf.frame.frame_id, pf.frame.capture_time_unix_s))
        self.pass_s.append(time.perf_counter() - t0)

    def run_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.step()

    def close(self) -> None:
        self.feed.close()
        self.link.close()


def _truth_frames(path: Path) -> list[tuple[int, float]]:
    out = []
    with path.open() as f:
        for line in f:
            r = json.loads(line)
            if r.get("type") == "frame":
                out.append((r["frame_id"], r["capture_time_unix_s"]))
    return out


def _percentile(xs: list[float], q: float) -> float:
    return statistics.quantiles(xs, n=100)[q - 1] if len(xs) > 100 else max(xs)


def _start_sitl(tmp: Path, mav_port: int, feed_port: int, key_file: Path | None, seconds: float):
    cmd = [sys.executable, "-m", "tigris_companion.cli", "sitl", "--mavlink", f"udpin:127.0.0.1:{mav_port}",
           "--observations", f"udp:127.0.0.1:{feed_port}", "--truth-log", str(tmp / "truth.jsonl"),
           "--duration-s", str(seconds)]
    if key_file is not None:
        cmd += ["--observations-key", str(key_file)]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _gcs_heartbeat() -> bytes:
    """The bytes of one ground-station HEARTBEAT (sent through a Link to a local socket and read back)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sink:
        sink.bind(("127.0.0.1", 0))
        sink.settimeout(5.0)
        with Link.open(f"udpout:127.0.0.1:{sink.getsockname()[1]}", source_system=255, source_component=190) as gcs:
            gcs.send("HEARTBEAT", type=6, autopilot=8)
        return sink.recv(512)


def relay(sitl_port: int, companion_port: int, seconds: float) -> None:
    """Forward datagrams between the SITL (udpin) and the companion (udpin), as mavlink-router does."""
    import select
    deadline = time.monotonic() + seconds
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as vehicle, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as companion:
        vehicle.connect(("127.0.0.1", sitl_port))
        companion.bind(("127.0.0.1", 0))
        hello, next_hello_s = _gcs_heartbeat(), 0.0  # a serial autopilot streams unasked; the SITL answers who spoke
        heard = False
        while time.monotonic() < deadline:
            if not heard and time.monotonic() >= next_hello_s:
                next_hello_s = time.monotonic() + 1.0
                try:
                    vehicle.send(hello)
                except OSError:  # the SITL is not up yet
                    pass
            readable, _, _ = select.select([vehicle, companion], [], [], 0.1)
            for sock in readable:
                try:
                    data, addr = sock.recvfrom(65536)
                    if sock is vehicle:
                        heard = True
                        companion.sendto(data, ("127.0.0.1", companion_port))
                    elif addr == ("127.0.0.1", companion_port):
                        vehicle.send(data)
                except OSError:
                    pass


def _flooder(dest, source_host, kind, rate, seconds, ports: int = 1, keep_going=lambda: time.sleep(0.01)):
    """Start the flood process and return (process, its queue) once it sends; ``keep_going()`` runs meanwhile."""
    ctx = multiprocessing.get_context("spawn")
    out = ctx.Queue()
    proc = ctx.Process(target=flood, args=(dest, source_host, kind, rate, seconds, out, ports), daemon=True)
    proc.start()
    deadline = time.monotonic() + 120.0
    while True:
        try:
            if out.get_nowait() == "sending":
                return proc, out
        except queue.Empty:
            pass
        if time.monotonic() > deadline:
            raise RuntimeError("the flood process did not start within 120 s")
        keep_going()


def _pass_times(passes_s: list[float]) -> str:
    """The loop-pass durations of a flood, as the report prints them."""
    return (f"loop pass during the flood: p50 {1e3 * statistics.median(passes_s):.1f} ms, "
            f"p99 {1e3 * _percentile(passes_s, 99):.1f} ms, max {1e3 * max(passes_s):.1f} ms")


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def run_feed(scenario: str, rate: float, seconds: float) -> None:
    mav_port, feed_port = free_udp_ports(2)
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        key = os.urandom(32)
        key_file = None
        keyed = scenario.startswith("key")
        if keyed:
            key_file = tmp / "feed.key"
            key_file.write_text(key.hex())
            key_file.chmod(0o600)
        policy = {"allowlist": FeedPolicy(allow_from=(AddressRule("127.0.0.1"),), camera_ids=frozenset({CAMERA_ID})),
                  "key": FeedPolicy(key=key, camera_ids=frozenset({CAMERA_ID})),
                  "key-rotating": FeedPolicy(key=key, camera_ids=frozenset({CAMERA_ID})),
                  "open": FeedPolicy()}[scenario]
        warm_s, tail_s = 8.0, 5.0
        sitl = _start_sitl(tmp, mav_port, feed_port, key_file, warm_s + seconds + tail_s + 30.0)
        loop = ServiceLoop(f"udpout:127.0.0.1:{mav_port}", feed_port, policy)
        try:
            loop.session.wait_heartbeat(60.0)
            loop.session.request_streams()
            loop.run_for(warm_s)
            source = "127.0.0.2" if scenario == "allowlist" else "127.0.0.1"
            ports = ROTATING_PORTS if scenario == "key-rotating" else 1
            proc, out = _flooder(("127.0.0.1", feed_port), source, "bad-tag" if keyed else "frame",
                                 rate, seconds, ports, keep_going=loop.step)
            before = len(loop.pass_s)
            start_unix = loop.history.newest_unix_s
            cpu0, received0 = time.process_time(), loop.feed.counters.received
            loop.run_for(seconds)
            cpu_s, received = time.process_time() - cpu0, loop.feed.counters.received - received0
            end_unix = loop.history.newest_unix_s
            flood_passes = loop.pass_s[before:]
            loop.run_for(tail_s)
            sent, elapsed_s = out.get(timeout=30.0)
            proc.join(10.0)
        finally:
            loop.close()
            sitl.terminate()
            sitl.wait(10.0)
        real = [(i, t) for i, t in _truth_frames(tmp / "truth.jsonl") if start_unix <= t <= end_unix]
        applied_real = {i for i, t in loop.applied if i < FORGED_ID_BASE and start_unix <= t <= end_unix}
        forged = sum(1 for i, _ in loop.applied if i >= FORGED_ID_BASE)
        got = sum(1 for i, _ in real if i in applied_real)
        c = loop.feed.counters
        print(f"scenario {scenario}: flood {sent} datagrams in {elapsed_s:.1f} s ({sent / elapsed_s:,.0f}/s) "
              f"from {source}{f' ({ports} ports in turn)' if ports > 1 else ''}; load average {_load()}")
        print(f"  real camera frames during the flood: {got}/{len(real)} applied ({100 * got / max(1, len(real)):.1f} %)")
        print(f"  forged frames applied: {forged}")
        print(f"  the service loop used {cpu_s:.1f} s CPU in the {seconds:g} s flood ({100 * cpu_s / seconds:.0f} % of a core) "
              f"and read {received} datagrams ({100 * min(1.0, received / max(1, sent)):.1f} % of those sent; "
              f"the kernel dropped the rest when the socket buffer was full)")
        print(f"  {_pass_times(flood_passes)}, {len(flood_passes)} passes")
        checked = getattr(c, "tags_checked", None)  # (a feed before tags were counted: not printed)
        print(f"  feed counters: received {c.received}, "
              + (f"tags checked (HMACs) {checked}, " if checked is not None and keyed else "")
              + "dropped " + ", ".join(f"{r.value} {n}" for r, n in c.dropped.items() if n))


def run_mavlink_garbage(rate: float, seconds: float, udpin: bool) -> None:
    mav_port, feed_port, companion_port = free_udp_ports(3)
    items = synthetic_mission(100, "ardupilot")
    with tempfile.TemporaryDirectory() as tmp_name:
        sitl = _start_sitl(Path(tmp_name), mav_port, feed_port, None, seconds + 60.0)
        relay_proc = None
        if udpin:
            relay_proc = multiprocessing.get_context("spawn").Process(
                target=relay, args=(mav_port, companion_port, seconds + 60.0), daemon=True)
            relay_proc.start()
        url = f"udpin:127.0.0.1:{companion_port}" if udpin else f"udpout:127.0.0.1:{mav_port}"
        loop = ServiceLoop(url, feed_port, FeedPolicy())
        try:
            loop.session.wait_heartbeat(60.0)
            loop.session.request_streams()
            loop.run_for(3.0)
            clean = _timed_upload(loop.session, items)
            before = len(loop.pass_s)
            cpu0 = time.process_time()
            proc, out = _flooder(("127.0.0.1", loop.link.local_address[1]), "127.0.0.1", "garbage", rate, seconds,
                                 keep_going=loop.step)
            time.sleep(1.0)  # let the flood run before the upload starts
            flooded = _timed_upload(loop.session, items)
            loop.run_for(max(0.0, seconds - 2.0 - flooded[0]))
            flood_passes = loop.pass_s[before:]
            cpu_s = time.process_time() - cpu0
            sent, elapsed_s = out.get(timeout=30.0)
            proc.join(10.0)
        finally:
            loop.close()
            sitl.terminate()
            sitl.wait(10.0)
            if relay_proc is not None:
                relay_proc.terminate()
    print(f"scenario mavlink-garbage ({url.split(':')[0]}): flood {sent} datagrams in {elapsed_s:.1f} s "
          f"({sent / elapsed_s:,.0f}/s) to the companion's MAVLink port from another local port; load average {_load()}")
    print(f"  the service loop used {cpu_s:.1f} s CPU during the flood ({100 * cpu_s / seconds:.0f} % of a core)")
    print(f"  100-item upload + verify: clean {clean[0]:.2f} s ({clean[1]} resends), "
          f"under the flood {flooded[0]:.2f} s ({flooded[1]} resends)")
    print(f"  {_pass_times(flood_passes)}; link counters: {loop.link.counters}")


def _timed_upload(session: VehicleSession, items) -> tuple[float, int]:
    t0 = time.perf_counter()
    report = upload_mission(session, items, kind="ardupilot", config=UploadConfig(timeout_s=120.0))
    return time.perf_counter() - t0, report.upload_resends + report.download_resends


def _intake_us(policy: FeedPolicy, datagrams: list[bytes], ports: int, rounds: int = 20) -> float:
    """CPU per datagram [us] of ``receive()`` draining a socket filled with ``datagrams`` sent from
    ``ports`` source ports in turn (each round refills it)."""
    senders = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(ports)]
    try:
        with ObservationFeed("127.0.0.1", 0, policy=policy, max_datagrams_per_poll=1 << 20, max_receive_s=60.0) as feed:
            cpu_s, n = 0.0, 0
            for _ in range(rounds):
                for k, d in enumerate(datagrams):
                    senders[k % ports].sendto(d, feed.address)
                t0 = time.process_time()
                while feed.receive():
                    pass
                cpu_s += time.process_time() - t0
                n = feed.counters.received
    finally:
        for s in senders:
            s.close()
    return 1e6 * cpu_s / max(1, n)


def run_intake() -> None:
    key = os.urandom(32)
    forged = [_forged(FORGED_ID_BASE + k) for k in range(2000)]
    bad_tag = [d + os.urandom(32) for d in forged]
    good = [sign_datagram(key, d) for d in forged]
    keyed = FeedPolicy(key=key, camera_ids=frozenset({CAMERA_ID}))
    rows = [
        ("refused by address (allowlist)", FeedPolicy(allow_from=(AddressRule("127.0.0.2"),)), forged, 1),
        ("bad tag, one port (blocked after 64)", keyed, bad_tag, 1),
        (f"bad tag, {ROTATING_PORTS} ports in turn", keyed, bad_tag, ROTATING_PORTS),
        ("valid tag, parsed and queued", keyed, good[:256], 1),
        ("no key, parsed and queued", FeedPolicy(), forged[:256], 1),
    ]
    print(f"feed.receive() CPU per datagram, a {len(forged[0]) + 32}-byte datagram; load average {_load()}")
    for name, policy, datagrams, ports in rows:
        print(f"  {name}: {_intake_us(policy, datagrams, ports):.2f} us")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", choices=SCENARIOS, required=True)
    parser.add_argument("--seconds", type=float, default=20.0, help="flood duration (at most 60)")
    parser.add_argument("--rate", type=float, default=None, help="datagrams per second (default 50000; 30000 for garbage)")
    args = parser.parse_args(argv)
    seconds = min(args.seconds, 60.0)
    if args.scenario == "intake":
        run_intake()
    elif args.scenario.startswith("mavlink-garbage"):
        run_mavlink_garbage(args.rate or 30_000.0, seconds, udpin=args.scenario.endswith("udpin"))
    else:
        run_feed(args.scenario, args.rate or 50_000.0, seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
