"""sd_notify over a real AF_UNIX datagram socket, and silence outside systemd."""

from __future__ import annotations

import os
import socket
import uuid

import pytest

from tigris_companion.service.notify import Notifier


@pytest.fixture
def listener(tmp_path):
    path = tmp_path / "notify.sock"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(path))
    sock.settimeout(5.0)
    yield str(path), sock
    sock.close()


def received(sock: socket.socket) -> list[str]:
    return sock.recv(4096).decode().split("\n")


def test_ready_watchdog_stopping_status_reach_the_socket(listener):
    path, sock = listener
    n = Notifier.from_environment({"NOTIFY_SOCKET": path})
    assert n.enabled
    assert n.ready("vehicle 1 known")
    assert received(sock) == ["READY=1", "STATUS=vehicle 1 known"]
    assert n.watchdog()
    assert received(sock) == ["WATCHDOG=1"]
    assert n.status("SEARCHING\nsecond line dropped")
    assert received(sock) == ["STATUS=SEARCHING"]
    assert n.stopping()
    assert received(sock) == ["STOPPING=1"]
    assert (n.sent, n.failed) == (4, 0)
    n.close()


def test_abstract_socket_name():
    name = f"tigris-test-{uuid.uuid4().hex}"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind("\0" + name)
    sock.settimeout(5.0)
    try:
        n = Notifier.from_environment({"NOTIFY_SOCKET": "@" + name})
        assert n.ready()
        assert received(sock) == ["READY=1"]
        n.close()
    finally:
        sock.close()


def test_nothing_happens_outside_systemd():
    n = Notifier.from_environment({})
    assert not n.enabled
    assert not n.ready() and not n.watchdog() and not n.stopping() and not n.status("x")
    assert not n.watchdog_if_due(0.0)
    assert (n.sent, n.failed) == (0, 0)


def test_a_vanished_socket_is_counted_not_raised(tmp_path):
    n = Notifier.from_environment({"NOTIFY_SOCKET": str(tmp_path / "gone.sock")})
    with n:
        assert not n.ready()
    assert n.failed == 1


@pytest.mark.parametrize("env, pid, interval_s", [
    ({"WATCHDOG_USEC": "20000000"}, 7, 5.0),
    ({"WATCHDOG_USEC": "20000000", "WATCHDOG_PID": "7"}, 7, 5.0),
    ({"WATCHDOG_USEC": "20000000", "WATCHDOG_PID": "8"}, 7, None),  # meant for another process
    ({"WATCHDOG_USEC": "0"}, 7, None),
    ({"WATCHDOG_USEC": "soon"}, 7, None),
    ({}, 7, None),
])
def test_watchdog_interval_from_the_environment(env, pid, interval_s):
    n = Notifier.from_environment({"NOTIFY_SOCKET": "/nonexistent", **env}, pid=pid)
    assert n.watchdog_interval_s == interval_s


def test_watchdog_if_due_sends_at_a_quarter_of_the_timeout(listener):
    path, sock = listener
    n = Notifier.from_environment({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "8000000", "WATCHDOG_PID": str(os.getpid())})
    sent = [t for t in (0.0, 0.5, 1.9, 2.0, 3.0, 4.1) if n.watchdog_if_due(t)]
    assert sent == [0.0, 2.0, 4.1]
    assert [received(sock) for _ in sent] == [["WATCHDOG=1"]] * 3
    n.close()


def test_alive_extends_the_start_timeout_then_pings_the_watchdog(listener):
    path, sock = listener
    with Notifier.from_environment({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "10000000"}) as n:
        assert [t for t in (0.0, 5.0, 10.0, 12.0) if n.alive(t, extend_s=30.0)] == [0.0, 10.0]
        assert [received(sock) for _ in range(2)] == [["EXTEND_TIMEOUT_USEC=30000000"]] * 2
        n.ready()
        assert received(sock) == ["READY=1"]
        assert [t for t in (13.0, 15.0, 18.0, 18.5) if n.alive(t)] == [13.0, 18.0]
        assert [received(sock) for _ in range(2)] == [["WATCHDOG=1"]] * 2
