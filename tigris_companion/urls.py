"""Connection URLs, parsed in one place (pure): ``scheme:HOST:PORT`` and ``serial:DEVICE:BAUD``.

The MAVLink link (``udpin``, ``udpout``, ``tcp``, ``tcpin``, ``serial``: autopilot/link.py) and
the observation feed (``udp:HOST:PORT``: the service listens there, the SITL sends there) both
parse with ``parse_url``.

The port rule: a port is one to five ASCII digits, 0 to 65535. Port 0 asks the OS for a free
port, so it is accepted only where this process binds the address (``udpin``, ``tcpin``, a feed
URL the service listens on); where it sends or connects (``udpout``, ``tcp``, the SITL's feed
target) the port is 1 to 65535. A baud rate is a positive ASCII decimal number.
"""

from __future__ import annotations

from dataclasses import dataclass

MAVLINK_SCHEMES = ("udpin", "udpout", "tcp", "tcpin", "serial")
LISTENING_SCHEMES = ("udpin", "tcpin")  # this process binds the address
FEED_SCHEMES = ("udp",)
_MAX_PORT = 65535


class UrlError(ValueError):
    """A malformed connection URL; ``reason`` says what is wrong."""

    def __init__(self, url: str, reason: str):
        self.url = url
        self.reason = reason
        super().__init__(f"{reason} (got {url!r})")


@dataclass(frozen=True)
class Endpoint:
    """A parsed connection URL."""

    scheme: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    def __str__(self) -> str:
        if self.scheme == "serial":
            return f"serial:{self.device}:{self.baud}"
        return f"{self.scheme}:{self.host}:{self.port}"


def parse_url(url: str, schemes: tuple[str, ...] = MAVLINK_SCHEMES, *, listen: bool | None = None) -> Endpoint:
    """``url`` -> Endpoint; UrlError if malformed. ``listen``: whether this process binds the
    address (port 0 allowed); None lets the scheme say (``udpin``, ``tcpin`` listen)."""
    scheme, sep, rest = url.partition(":")
    if not sep or scheme not in schemes:
        forms = ", ".join(_form(s) for s in schemes)
        raise UrlError(url, f"unknown connection URL; expected {'one of ' if len(schemes) > 1 else ''}{forms}")
    head, sep, tail = rest.rpartition(":")
    what = _form(scheme)
    if not sep or not head or not (tail.isascii() and tail.isdigit()):
        raise UrlError(url, f"expected {what}")
    if scheme == "serial":
        if int(tail) == 0:
            raise UrlError(url, f"expected {what} with a positive baud rate")
        return Endpoint(scheme, device=head, baud=int(tail))
    listening = scheme in LISTENING_SCHEMES if listen is None else listen
    lowest = 0 if listening else 1
    if len(tail) > 5 or not lowest <= int(tail) <= _MAX_PORT:
        raise UrlError(url, f"expected {what} with a port {lowest}..{_MAX_PORT}"
                            + ("" if listening else " (port 0 only where this end listens)"))
    return Endpoint(scheme, host=head, port=int(tail))


def _form(scheme: str) -> str:
    return "serial:DEVICE:BAUD" if scheme == "serial" else f"{scheme}:HOST:PORT"


def parse_feed_url(url: str, *, listen: bool) -> tuple[str, int]:
    """An observation-feed URL ``udp:HOST:PORT`` -> (host, port); UrlError if malformed."""
    endpoint = parse_url(url, FEED_SCHEMES, listen=listen)
    return endpoint.host, endpoint.port
