"""SIGTERM during an upload: the service stops at once, well inside systemd's TimeoutStopSec.

The loop never waits for the vehicle (service/vehicle_jobs.py), so a stop asked in the middle of
a transfer through a lossy radio is seen on the next pass: STOPPING=1 goes out, the transfer is
abandoned where it stands (the vehicle keeps the stretch it flies: test_never_half.py) and the
worker, the sockets and the run store close within `shutdown.graceful_timeout_s`.
"""

from __future__ import annotations

import time

import pytest

from tests.service.fake_flight import FakeFlight
from tigris_companion.service.states import State
from tigris_companion.testing.loopback import LossyUdpProxy

pytestmark = pytest.mark.slow
UNIT_TIMEOUT_STOP_S = 15.0  # deploy/tigris-companion.service TimeoutStopSec


def test_a_stop_in_the_middle_of_an_upload_ends_the_service_at_once(tmp_path, default_mission):
    area = default_mission.area_en_m
    asked: list[float] = []

    def stop_mid_transfer(sup) -> bool:
        job = sup.jobs.job
        if not asked and sup.state is State.UPLOADING and job is not None and job.kind == "upload":
            if job.stepper.machine is not None and type(job.stepper.machine).__name__ == "MissionUploader":
                asked.append(time.monotonic())  # SIGTERM arrives while items are being sent
        return bool(asked)

    flight = FakeFlight(tmp_path, east_m=float(area[:, 0].mean()), north_m=float(area[:, 1].mean()),
                        proxy=lambda upstream: LossyUdpProxy(upstream, loss=0.4, seed=3), wall_limit_s=90.0)
    final = flight.fly(until=stop_mid_transfer)
    stopped_s = time.monotonic() - asked[0]
    assert final is State.UPLOADING and flight.sup.counters.uploads == 0
    assert flight.sup.jobs.job is None  # abandoned, nothing more is sent
    events = (flight.sup.store.run_dir / "events.jsonl").read_text()
    assert '"event": "stop"' in events or '"event":"stop"' in events
    assert stopped_s < flight.settings.shutdown.graceful_timeout_s < UNIT_TIMEOUT_STOP_S, stopped_s
