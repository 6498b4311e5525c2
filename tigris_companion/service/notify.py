"""systemd's sd_notify protocol, with no libsystemd: datagrams to $NOTIFY_SOCKET.

`Notifier.from_environment()` reads NOTIFY_SOCKET (a path, or an abstract name starting with
'@'), WATCHDOG_USEC and WATCHDOG_PID. Outside systemd (no NOTIFY_SOCKET) every call does
nothing. Send `ready()` once the vehicle is known, `watchdog()` from the main loop while it
is healthy (every `watchdog_interval_s`, a quarter of systemd's WatchdogSec, so that the gap between
two stays under half of it even when a ping is due just after a pass), `stopping()`
on SIGTERM and `status("...")` for `systemctl status`. Simplest: call `alive(now_s)` from
every healthy pass of the main loop; before READY it extends systemd's start timeout
(EXTEND_TIMEOUT_USEC, so a hang while waiting for the vehicle is still caught), after it pings
the watchdog. A failed send never raises: the service must not die because systemd went away.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Mapping
from dataclasses import dataclass, field


@dataclass
class Notifier:
    address: str | None = None  # socket address as given in NOTIFY_SOCKET
    watchdog_usec: int | None = None  # systemd's WatchdogSec, when it applies to this process
    sent: int = 0
    failed: int = 0
    is_ready: bool = False
    _last_watchdog_s: float | None = field(default=None, repr=False)
    _last_extend_s: float | None = field(default=None, repr=False)
    _sock: socket.socket | None = field(default=None, repr=False)

    @classmethod
    def from_environment(cls, env: Mapping[str, str] | None = None, pid: int | None = None) -> "Notifier":
        env = os.environ if env is None else env
        pid = os.getpid() if pid is None else pid
        address = env.get("NOTIFY_SOCKET") or None
        watchdog = None
        usec = env.get("WATCHDOG_USEC", "")
        watchdog_pid = env.get("WATCHDOG_PID", "")
        if usec.isdigit() and int(usec) > 0 and (not watchdog_pid or watchdog_pid == str(pid)):
            watchdog = int(usec)
        return cls(address, watchdog)

    @property
    def enabled(self) -> bool:
        return self.address is not None

    @property
    def watchdog_interval_s(self) -> float | None:
        """How often to send WATCHDOG=1 [s]: a quarter of the watchdog timeout, None if no watchdog.

        systemd recommends half (sd_watchdog_enabled(3)); a quarter keeps every gap under half."""
        return None if self.watchdog_usec is None else self.watchdog_usec / 4e6

    def notify(self, *assignments: str) -> bool:
        """Send 'KEY=VALUE' lines in one datagram; True if sent (False outside systemd or on error)."""
        if self.address is None:
            return False
        target = "\0" + self.address[1:] if self.address.startswith("@") else self.address
        try:
            if self._sock is None:
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            self._sock.sendto("\n".join(assignments).encode("utf-8"), target)
        except OSError:
            self.failed += 1
            return False
        self.sent += 1
        return True

    def ready(self, status: str | None = None) -> bool:
        self.is_ready = True
        return self.notify("READY=1", *([f"STATUS={status}"] if status else []))

    def extend_timeout(self, seconds: float) -> bool:
        """Ask for `seconds` more before the current start/stop timeout fires (systemd >= 236)."""
        return self.notify(f"EXTEND_TIMEOUT_USEC={int(seconds * 1e6)}")

    def alive(self, now_s: float, extend_s: float = 30.0) -> bool:
        """The healthy main loop's heartbeat: WATCHDOG=1 when due after READY, else extend the start timeout.

        Before READY, EXTEND_TIMEOUT_USEC=`extend_s` is sent every `extend_s / 3` seconds.
        """
        if self.is_ready:
            return self.watchdog_if_due(now_s)
        if not self.enabled or (self._last_extend_s is not None and now_s - self._last_extend_s < extend_s / 3):
            return False
        self._last_extend_s = now_s
        return self.extend_timeout(extend_s)

    def watchdog(self) -> bool:
        return self.notify("WATCHDOG=1")

    def watchdog_if_due(self, now_s: float) -> bool:
        """WATCHDOG=1 if the watchdog is on and `watchdog_interval_s` has passed since the last one.

        `now_s` is the caller's monotonic clock [s]; call it from the healthy main loop.
        """
        interval = self.watchdog_interval_s
        if interval is None or not self.enabled:
            return False
        if self._last_watchdog_s is not None and now_s - self._last_watchdog_s < interval:
            return False
        self._last_watchdog_s = now_s
        return self.watchdog()

    def stopping(self, status: str | None = None) -> bool:
        return self.notify("STOPPING=1", *([f"STATUS={status}"] if status else []))

    def status(self, text: str) -> bool:
        return self.notify(f"STATUS={text.splitlines()[0] if text else ''}")

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def __enter__(self) -> "Notifier":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
