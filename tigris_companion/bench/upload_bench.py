"""Mission upload + verify on loopback, clean and with packet loss, against each vehicle flavour
(a benchmark, not a test).

    python -m tigris_companion.bench.upload_bench [--counts 50 200 500 | --plan plan.json]
        [--loss 0 0.2] [--profiles ardupilot px4 mavsdk] [--runs 1] [--retries 10] [--seed 1]

For every (profile, mission, loss) it starts a vehicle endpoint built on ``MissionReceiver`` with
that flavour's storage and transfer rules (``ReceiverOptions.ardupilot()``: MISSION_REQUEST, home
at seq 0, re-request after 1 s; ``.px4()``: MISSION_REQUEST_INT, re-request after 0.25 s;
``.mavsdk()``: every item appended whatever its seq, re-request after 0.5 s, gives up after 5
requests for one item) on a UDP loopback socket, puts a seeded lossy UDP proxy (loss each way)
in front of it, and runs ``upload_mission`` (upload, then download and compare through the storage
model) ``--runs`` times with seeds ``seed .. seed + runs - 1``, with the spec's timeouts (1500 ms,
250 ms per item) and ``--retries``. The mission is synthetic (``--counts``) or the items of a
plan file (``--plan``). Prints one Markdown table.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

from tigris_companion.autopilot.dialect import VEHICLE_FLAVOURS, Dialect, dialect_for_heartbeat
from tigris_companion.autopilot.errors import LinkError, MissionTransferError
from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.mavlink_ids import COMP_ID_ONBOARD_COMPUTER, MavCmd, MavFrame
from tigris_companion.autopilot.messages import MissionItem
from tigris_companion.autopilot.mission_items import MissionOptions, plan_to_items
from tigris_companion.autopilot.mission_protocol import ReceiverOptions, Timeouts
from tigris_companion.autopilot.mission_upload import UploadConfig, upload_mission
from tigris_companion.autopilot.plan_file import load_plan
from tigris_companion.autopilot.session import VehicleSession
from tigris_companion.testing.loopback import LossyUdpProxy, ReceiverEndpoint


def companion_dialect(flavour: Dialect) -> Dialect:
    """The dialect the companion picks from the flavour's HEARTBEAT (a MAVSDK vehicle says PX4)."""
    found = dialect_for_heartbeat(flavour.autopilot)
    assert found is not None, flavour
    return found


def synthetic_mission(n_items: int, model: Dialect) -> list[MissionItem]:
    """``n_items`` items laid out like a real one: [home], speed, waypoints on a grid, loiter."""
    lat0, lon0 = 473977420, 85455940
    items = []
    if model.home_at_seq0:
        items.append(MissionItem(seq=0, command=int(MavCmd.NAV_WAYPOINT), frame=int(MavFrame.GLOBAL),
                                 x=lat0, y=lon0, z=488.0))
    items.append(MissionItem(seq=len(items), command=int(MavCmd.DO_CHANGE_SPEED), frame=int(MavFrame.MISSION),
                             param2=20.0, param3=-1.0))
    k = 0
    while len(items) < n_items - 1:
        row, col = divmod(k, 20)
        items.append(MissionItem(seq=len(items), command=int(MavCmd.NAV_WAYPOINT),
                                 frame=int(MavFrame.GLOBAL_RELATIVE_ALT_INT), param2=10.0,
                                 x=lat0 + 4500 * row, y=lon0 + 6700 * col, z=120.0 + (k % 7)))
        k += 1
    items.append(MissionItem(seq=len(items), command=int(MavCmd.NAV_LOITER_UNLIM),
                             frame=int(MavFrame.GLOBAL_RELATIVE_ALT_INT), param3=120.0, x=lat0, y=lon0, z=120.0))
    return items


def run_one(flavour: Dialect, items: list[MissionItem], loss: float, *, retries: int, seed: int) -> dict:
    """One upload + verify; ``ok`` False with the error's text when it failed."""
    model = companion_dialect(flavour)
    with ReceiverEndpoint("udpin:127.0.0.1:0", ReceiverOptions.of(flavour, max_items=1000)) as vehicle:
        with LossyUdpProxy(vehicle.link.local_address, loss=loss, seed=seed) as proxy:
            link = Link.open(proxy.url, source_system=1, source_component=COMP_ID_ONBOARD_COMPUTER, accept=(1, 1))
            session = VehicleSession(link)
            t0 = time.perf_counter()
            try:
                session.wait_heartbeat(10.0)
                t0 = time.perf_counter()
                report = upload_mission(session, items, kind=model,
                                        config=UploadConfig(timeouts=Timeouts(retries=retries), timeout_s=900.0))
            except (MissionTransferError, LinkError) as err:
                return {"ok": False, "error": str(err).splitlines()[0], "total_s": time.perf_counter() - t0}
            finally:
                link.close()
            held = list(vehicle.receiver.mission)
    return {
        "ok": report.verified and held == [flavour.read_back(i) for i in items],
        "total_s": time.perf_counter() - t0,
        "upload_s": report.stage_s.get("upload", float("nan")), "verify_s": report.stage_s.get("verify", 0.0),
        "attempts": report.upload_attempts, "upload_resends": report.upload_resends,
        "download_resends": report.download_resends, "ack": report.ack_received,
    }


def _row(profile: str, n: int, loss: float, results: list[dict]) -> str:
    good = [r for r in results if r["ok"]]
    totals = [r["total_s"] for r in good] or [float("nan")]
    median = statistics.median(totals)
    restarts = sum(r["attempts"] - 1 for r in good)
    down = sum(r["download_resends"] for r in good)
    lost_acks = sum(1 for r in good if not r["ack"])
    errors = "; ".join(sorted({r["error"] for r in results if not r["ok"] and "error" in r})) or "-"
    return (f"| {profile} | {n} | {loss:.0%} | {len(results)} | {len(good)} | {median:.2f} | {max(totals):.2f} "
            f"| {1000 * median / n:.0f} | {restarts} | {down} | {lost_acks} | {errors} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    what = parser.add_mutually_exclusive_group()
    what.add_argument("--counts", type=int, nargs="+", default=[50, 200, 500], help="synthetic missions of N items")
    what.add_argument("--plan", type=Path, help="upload the items of this plan.json instead")
    parser.add_argument("--loss", type=float, nargs="+", default=[0.0, 0.2])
    parser.add_argument("--profiles", nargs="+", choices=tuple(VEHICLE_FLAVOURS), default=list(VEHICLE_FLAVOURS))
    parser.add_argument("--runs", type=int, default=1, help="uploads per configuration, seeds seed .. seed+runs-1")
    parser.add_argument("--retries", type=int, default=10, help="resends without an answer (spec default 5)")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    plan = None if args.plan is None else load_plan(args.plan)
    print("| vehicle | items | loss each way | runs | verified | median total [s] | max total [s] | ms/item "
          "| transfer restarts | download resends | final ACK lost | failures |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for profile in args.profiles:
        flavour = VEHICLE_FLAVOURS[profile]
        model = companion_dialect(flavour)
        missions = ([plan_to_items(plan, MissionOptions(kind=model.name))] if plan is not None
                    else [synthetic_mission(n, model) for n in args.counts])
        for loss in args.loss:
            for items in missions:
                results = [run_one(flavour, items, loss, retries=args.retries, seed=args.seed + k)
                           for k in range(args.runs)]
                print(_row(profile, len(items), loss, results), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
