"""From "plan ready" to "new mission verified and current", through a lossy radio (a benchmark, not a test).

    python -m tigris_companion.bench.replan_bench [--replans 50] [--today 10] [--loss 0.2]
        [--profiles ardupilot px4 mavsdk] [--seed 1]

For each vehicle flavour, the independent test vehicle (testing/fake_vehicle.py, in AUTO), and MAVSDK's
own mission server (``mavsdk-server``: the mavsdk wheel's MissionRawServer, testing/mavsdk_peer.py), behind a
seeded lossy UDP proxy (``--loss`` each way), and the default mission's TIGRIS plan (seed 3, 60
iterations). Each replan starts from a random pose along the plan and is timed from its start to
the vehicle holding the verified mission with the right item current:

- ``stretch`` (this release): the next ``uplink.horizon_m`` of the plan, as the service writes it
  (autopilot/stretch_upload.py: ArduPilot's other region by a partial write and item reads,
  PX4 and MAVSDK a whole stretch), the settings' default timeouts;
- ``whole plan`` (the release before): the plan from that pose to its end, with the release
  before's method on the same wire: chords within 5 m, uploaded whole answering requests only (no
  sends ahead), downloaded and compared, then set current (``upload_mission``), the same timeouts.

The two kinds alternate, so that both see the same load. Prints one Markdown table.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time

import numpy as np

from tigris_companion.autopilot.dialect import PX4, VEHICLE_FLAVOURS, Dialect, dialect_for_heartbeat
from tigris_companion.autopilot.errors import CommandError, LinkError, MissionTransferError
from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.mavlink_ids import COMP_ID_ONBOARD_COMPUTER
from tigris_companion.autopilot.mission_items import MissionOptions, plan_to_items
from tigris_companion.autopilot.mission_slots import Slots, cut_stretch
from tigris_companion.autopilot.mission_upload import UploadConfig, upload_mission
from tigris_companion.autopilot.plan_file import PlanFile, plan_from_dict
from tigris_companion.autopilot.procedure import run
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.autopilot.stretch_upload import StretchConfig, write_stretch
from tigris_companion.config import load_mission
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import plan_json, run_planner
from tigris_companion.planning.problem import Problem
from tigris_companion.service.settings import LinkSettings, UplinkSettings
from tigris_companion.testing.fake_vehicle import FakeVehicle
from tigris_companion.testing.loopback import LossyUdpProxy
from tigris_companion.testing.mavsdk_peer import MavsdkMissionServer

TIMEOUT_S = 300.0  # one replan gives up after this long
MAVSDK_SERVER = "mavsdk-server"  # MAVSDK's own MissionRawServer, from the mavsdk wheel
RETRY_S = 3.0  # after a failed stretch the next waits this long, as the service's (mission_keeper.EXTEND_RETRY_S)


def default_plan() -> PlanFile:
    """The default mission's TIGRIS plan, seed 3, 60 iterations (deterministic)."""
    mission = load_mission()
    problem = Problem.from_mission(mission)
    plan = run_planner(problem, "tigris", seed=3, limit=PlanningLimit(time_s=None, iterations=60))
    return plan_from_dict(plan_json(plan, problem, "prior.npy", None), source="default plan")


def _companion(flavour: Dialect) -> Dialect:
    found = dialect_for_heartbeat(flavour.autopilot)
    assert found is not None, flavour
    return found


class Bench:
    """One vehicle and its radio; `stretch()` and `whole()` time one replan each from a path index."""

    def __init__(self, profile: str, plan: PlanFile, loss: float, seed: int):
        self.plan = plan
        if profile == MAVSDK_SERVER:  # the real one (testing/mavsdk_peer.py); it says nothing of its autopilot
            self.model = PX4
            self.vehicle = MavsdkMissionServer()
            port = self.vehicle.port
        else:
            self.model = _companion(VEHICLE_FLAVOURS[profile])
            self.vehicle = FakeVehicle(profile=profile, seed=seed).start()
            self.vehicle.custom_mode = VEHICLE_FLAVOURS[profile].auto_mode.custom_mode
            port = int(self.vehicle.url.rsplit(":", 1)[1])
        self.proxy = LossyUdpProxy(("127.0.0.1", port), loss=loss, seed=seed).start()
        self.link = Link.open(self.proxy.url, source_system=1, source_component=COMP_ID_ONBOARD_COMPUTER,
                              accept=(1, 1))
        self.session = VehicleSession(self.link)
        self.session.wait_heartbeat(30.0)
        link = LinkSettings(url=self.proxy.url)
        self.uplink = UplinkSettings()
        self.timeouts, self.command_timeouts = link.mission_timeouts.protocol(), link.command_timeouts.protocol()
        self.options = MissionOptions(kind=self.model.name, max_deviation_m=self.uplink.chord_tolerance_m)
        self.slots = Slots(1, self.uplink.region_items) if self.model.partial_write else None
        self.known = None  # what the vehicle holds, verified (the slots once the first stretch is written)
        self.region = 0

    def close(self) -> None:
        self.link.close()
        self.proxy.stop()
        (self.vehicle.close if isinstance(self.vehicle, MavsdkMissionServer) else self.vehicle.stop)()

    def stretch(self, start_index: int) -> dict:
        stretch = cut_stretch(self.plan, self.options, start_index, self.uplink.horizon_m,
                              self.uplink.region_items if self.slots else 699)
        home = plan_to_items(self.plan, self.options)[:1] if self.model.home_at_seq0 else []
        region = 1 - self.region if self.known is not None else 0
        procedure = write_stretch(self.session, stretch, model=self.model, slots=self.slots, known=self.known,
                                  region=region, home=home,
                                  config=StretchConfig(timeouts=self.timeouts, command_timeouts=self.command_timeouts),
                                  choose_current=lambda index: min(index))
        t0 = time.perf_counter()
        try:
            report = run(self.session, procedure, deadline_s=self.session.clock() + TIMEOUT_S)
        except (MissionTransferError, CommandError, LinkError) as err:
            if getattr(err, "result", None) == "MAV_MISSION_ERROR" and getattr(err, "stage", None) == "count":
                self.known = None  # the slots are not the vehicle's: a whole stretch next, as the service does
            took = time.perf_counter() - t0
            time.sleep(RETRY_S)  # the service tries a failed stretch again after this long (EXTEND_RETRY_S)
            return {"ok": False, "s": took, "error": str(err).splitlines()[0][:120]}
        took = time.perf_counter() - t0
        if self.slots is not None:
            self.known, self.region = report.known, report.region
        return {"ok": report.current_seq is not None, "s": took, "items": len(report.flown), "whole": report.whole}

    def whole(self, start_index: int) -> dict:
        rest = dataclasses.replace(self.plan, poses_enu=self.plan.poses_enu[start_index:])
        before = dataclasses.replace(self.model, takes_next_unasked=False, reads_any_item=False)
        items = plan_to_items(rest, dataclasses.replace(self.options, max_deviation_m=5.0))
        config = UploadConfig(timeouts=self.timeouts, command_timeouts=self.command_timeouts,
                              set_current=self.model.first_new_item, timeout_s=TIMEOUT_S)
        t0 = time.perf_counter()
        try:
            report = upload_mission(self.session, items, kind=before, config=config)
        except (MissionTransferError, CommandError, LinkError) as err:
            return {"ok": False, "s": time.perf_counter() - t0, "error": str(err).splitlines()[0][:80]}
        self.known = None  # the slots are gone: the next stretch is a whole one again
        return {"ok": report.verified, "s": time.perf_counter() - t0, "items": len(items), "whole": True}


def _row(profile: str, kind: str, results: list[dict]) -> str:
    good = [r["s"] for r in results if r["ok"]]
    if not good:
        return f"| {profile} | {kind} | {len(results)} | 0 | - | - | - | - |"
    p95 = float(np.percentile(good, 95))
    items = statistics.median(r["items"] for r in results if r["ok"])
    return (f"| {profile} | {kind} | {len(results)} | {len(good)} | {items:.0f} | {statistics.median(good):.1f} "
            f"| {p95:.1f} | {max(good):.1f} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--replans", type=int, default=50, help="stretch replans per vehicle")
    parser.add_argument("--today", type=int, default=10, help="whole-plan replans per vehicle, beside them")
    parser.add_argument("--loss", type=float, default=0.2, help="loss each way")
    parser.add_argument("--profiles", nargs="+", choices=(*VEHICLE_FLAVOURS, MAVSDK_SERVER),
                        default=[*VEHICLE_FLAVOURS, MAVSDK_SERVER])
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    plan = default_plan()
    rng = np.random.default_rng(args.seed)
    print(f"| vehicle | replan | runs | verified and current | median items | median [s] | p95 [s] | max [s] |\n"
          f"|---|---|---|---|---|---|---|---|  (loss {args.loss:.0%} each way, plan of {len(plan.poses_enu)} poses)",
          flush=True)
    for profile in args.profiles:
        bench = Bench(profile, plan, args.loss, args.seed)
        try:
            bench.stretch(0)  # the first stretch (a whole upload) lays out the slots; not a replan
            stretches, wholes = [], []
            for k in range(max(args.replans, args.today)):
                start = int(rng.integers(0, len(plan.poses_enu) // 2))
                if k < args.replans:
                    stretches.append(bench.stretch(start))
                if k < args.today:
                    wholes.append(bench.whole(start))
                    bench.stretch(start)  # the slots back, not timed
                print(f"  {profile} {k + 1}: " + ", ".join(
                    f"{r['s']:.1f} s{'' if r['ok'] else ' FAILED: ' + r.get('error', 'not made current')}"
                    for r in (stretches[-1:] + wholes[-1:])), file=sys.stderr, flush=True)
        finally:
            bench.close()
        print(_row(profile, "stretch", stretches), flush=True)
        print(_row(profile, "whole plan (before)", wholes), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
