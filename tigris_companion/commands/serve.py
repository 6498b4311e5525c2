"""`tigris-companion serve`: the onboard service (run by systemd on the aircraft)."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from tigris_companion.config import load_mission
from tigris_companion.errors import ConfigError, InputProblem
from tigris_companion.service.notify import Notifier
from tigris_companion.service.run_store import RunStore, RunStoreError
from tigris_companion.service.settings import check_against_mission, check_data_dir, check_startup, load_settings
from tigris_companion.service.signals import StopSignals
from tigris_companion.service.supervisor import Supervisor

HELP = "run the companion service: connect, plan, upload, search, replan (settings: docs/service.md)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, required=True, help="settings file (e.g. /etc/tigris-companion/companion.yaml)")
    parser.add_argument("--log-level", choices=("debug", "info", "warning"), default="info")


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(stream=sys.stderr, level=args.log_level.upper(), format="%(levelname)s %(name)s: %(message)s")
    settings = load_settings(args.config)
    mission = load_mission(settings.mission_path)
    check_against_mission(settings, mission, str(args.config))
    check_data_dir(settings, str(args.config))  # a file, /dev/null, /proc, no permission: exit 3, nothing made
    check_startup(settings, str(args.config))  # a host that does not resolve, a port in use: exit 2
    settings.link.security()  # read the key files now: a bad one ends start-up before a run directory exists
    settings.observations.policy()
    try:
        store, restored = RunStore.resume_or_create(settings.data_path, {"mission": mission.name,
                                                                         "mission_file": str(settings.mission_path)})
    except RunStoreError as err:  # what the look before could not see (an ACL, a race): still the setting's fault
        raise ConfigError(str(args.config), [InputProblem("data_dir", str(err))]) from None
    with Notifier.from_environment() as notifier, StopSignals() as stop:
        sup = Supervisor(settings, mission, store=store, restored=restored, notifier=notifier,
                         stop_requested=lambda: stop.requested)
        try:
            final = sup.run()
        finally:
            sup.close()
    logging.getLogger("tigris_companion.service").info("exit in %s: %s", final.value, sup.summary())
    return 0
