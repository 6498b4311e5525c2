"""The deployment files agree with each other and with the documented behaviour."""

from __future__ import annotations

import configparser
from pathlib import Path

from tigris_companion.autopilot.link import parse_url
from tigris_companion.service.settings import load_settings

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"


def unit() -> configparser.ConfigParser:
    cp = configparser.ConfigParser(strict=False, interpolation=None)
    cp.optionxform = str  # systemd keys are case-sensitive
    cp.read(DEPLOY / "tigris-companion.service")
    return cp


def seconds(value: str) -> float:
    return float(value.removesuffix("s"))


def test_unit_is_a_notify_service_with_watchdog_and_restart():
    s = unit()["Service"]
    assert s["Type"] == "notify" and s["NotifyAccess"] == "main"
    assert seconds(s["WatchdogSec"]) > 0
    assert s["Restart"] == "on-failure"
    assert set(s["RestartPreventExitStatus"].split()) == {"2", "3"}  # ExitCode.USAGE, ExitCode.CONFIG
    assert s["User"] not in ("", "root") and s["Group"] == s["User"]
    assert s["ExecStart"].endswith("tigris-companion serve --config /etc/tigris-companion/companion.yaml")
    assert s["ConfigurationDirectory"] == "tigris-companion"


def test_stop_timeout_covers_the_graceful_timeout():
    settings = load_settings(DEPLOY / "companion.yaml")
    stop_s = seconds(unit()["Service"]["TimeoutStopSec"])
    assert settings.shutdown.graceful_timeout_s < stop_s <= settings.shutdown.graceful_timeout_s + 10


def test_watchdog_outlasts_a_planning_step():
    settings = load_settings(DEPLOY / "companion.yaml")
    assert seconds(unit()["Service"]["WatchdogSec"]) >= 2 * settings.replanning.planning_time_s


def test_the_service_may_write_its_data_dir():
    settings = load_settings(DEPLOY / "companion.yaml")
    s = unit()["Service"]
    assert str(settings.data_path) in s["ReadWritePaths"].split()
    assert "/var/lib/" + s["StateDirectory"] == str(settings.data_path)


def test_the_compiled_kernels_are_cached_where_the_service_may_write():
    s = unit()["Service"]
    env = dict(line.split("=", 1) for line in s["Environment"].split("\n"))
    assert env["NUMBA_CACHE_DIR"] == "/var/cache/" + s["CacheDirectory"]


def test_mavlink_router_sends_where_the_service_listens():
    router = configparser.ConfigParser(interpolation=None)
    router.read(DEPLOY / "mavlink-router.conf")
    ep = router["UdpEndpoint tigris"]
    link = parse_url(load_settings(DEPLOY / "companion.yaml").link.url)
    assert ep["Mode"] == "Normal" and link.scheme == "udpin"
    assert (ep["Address"], int(ep["Port"])) == (link.host, link.port)
