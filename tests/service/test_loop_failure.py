"""An unexpected error inside the running loop ends the service with the code systemd restarts.

Exit codes 2 (usage) and 3 (a settings, mission or plan file) are for what is read at start-up;
the reported failure was a ConfigError raised by a degenerate plan in flight, which exited 3, a
code the unit's RestartPreventExitStatus lists, so the aircraft was left without its service.
"""

from __future__ import annotations

import logging

import pytest

from tests.service.test_deploy import unit
from tigris_companion.errors import ConfigError, ExitCode, InputProblem
from tigris_companion.service.planner_worker import PlannerWorker
from tigris_companion.service.run_store import RunStore
from tigris_companion.service.settings import parse_settings
from tigris_companion.service.supervisor import ServiceFailure, Supervisor

SETTINGS = "link: {url: 'udpout:127.0.0.1:9'}\nobservations: {url: 'udp:127.0.0.1:0'}\nmission_file: m.yaml\ndata_dir: runs\n"


@pytest.mark.parametrize("error", [KeyError("seq"), ConfigError("plan", [InputProblem("path.poses_enu", "too short")])])
def test_an_error_in_the_loop_is_logged_with_its_traceback_and_exits_1(tmp_path, default_mission, caplog, error):
    store = RunStore.create(tmp_path / "runs", {"mission": default_mission.name})
    sup = Supervisor(parse_settings(SETTINGS), default_mission, store=store, worker=PlannerWorker())  # no warm-up
    sup.open()  # the real sockets on loopback

    def step():
        raise error

    sup.step = step
    try:
        with caplog.at_level(logging.ERROR, logger="tigris_companion.service"):
            with pytest.raises(ServiceFailure) as info:
                sup.run()
    finally:
        sup.close()
    assert info.value.exit_code == ExitCode.FAILURE and info.value.__cause__ is error
    assert "WAITING_FOR_VEHICLE" in str(info.value)
    assert any(r.exc_info is not None and r.exc_info[1] is error for r in caplog.records)  # the traceback
    events = (store.run_dir / "events.jsonl").read_text()
    assert '"event":"failed"' in events.replace(" ", "")


def test_systemd_restarts_the_loops_failure_code_and_not_the_start_up_ones():
    prevent = {int(code) for code in unit()["Service"]["RestartPreventExitStatus"].split()}
    assert prevent == {ExitCode.USAGE, ExitCode.CONFIG}
    assert ExitCode.FAILURE not in prevent and unit()["Service"]["Restart"] == "on-failure"
