"""Who may talk to the service: secret keys in files and source-address rules (pure but for the file read).

Both authenticated inputs use them: the observation feed's HMAC key and source allowlist
(docs/observation-feed.md) and the MAVLink link's signing key and ``allow_from``
(docs/deployment.md). A key file holds 64 hexadecimal digits (32 bytes), e.g. from
``openssl rand -hex 32``; surrounding whitespace is ignored. An address rule is ``HOST``
(any port) or ``HOST:PORT`` with HOST an IPv4 literal: no name lookups on the input path.
"""

from __future__ import annotations

import ipaddress
import os
import stat
from dataclasses import dataclass
from pathlib import Path

from tigris_companion.errors import ExitCode, TigrisError

KEY_BYTES = 32
_MAX_KEY_FILE_BYTES = 1024


class AccessError(TigrisError, ValueError):
    """A key file or an address rule that cannot be used; the message names the problem."""

    exit_code = ExitCode.CONFIG


def read_key_file(path: str | Path) -> bytes:
    """The 32-byte key in ``path``; AccessError if missing, unreadable, malformed or readable by every user."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # a FIFO must not block the start
        try:
            mode = os.fstat(fd).st_mode
            if not stat.S_ISREG(mode):
                raise AccessError(f"key file {path} is not a regular file")
            data = os.read(fd, _MAX_KEY_FILE_BYTES + 1)
        finally:
            os.close(fd)
    except OSError as err:
        raise AccessError(f"cannot read key file {path}: {err.strerror or err}") from None
    if mode & (stat.S_IROTH | stat.S_IWOTH):
        raise AccessError(f"key file {path} is readable or writable by every user (mode {stat.S_IMODE(mode):04o}); "
                          f"chmod 600 (or 640 with the service's group)")
    text = data.strip()
    if len(data) > _MAX_KEY_FILE_BYTES or len(text) != 2 * KEY_BYTES:
        raise AccessError(f"key file {path} must hold {2 * KEY_BYTES} hexadecimal digits ({KEY_BYTES} bytes), "
                          f"e.g. from `openssl rand -hex {KEY_BYTES}`")
    try:
        return bytes.fromhex(text.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        raise AccessError(f"key file {path} holds characters that are not hexadecimal digits") from None


@dataclass(frozen=True)
class AddressRule:
    """A source address that may be heard: ``host`` and, if given, only from ``port``."""

    host: str
    port: int | None = None

    def matches(self, address: tuple[str, int]) -> bool:
        return address[0] == self.host and (self.port is None or address[1] == self.port)

    def __str__(self) -> str:
        return self.host if self.port is None else f"{self.host}:{self.port}"


def parse_address_rule(text: str) -> AddressRule:
    """``HOST`` or ``HOST:PORT`` (IPv4 literal, port 1..65535) -> AddressRule; AccessError if malformed."""
    host, sep, port = text.partition(":")
    try:
        ipaddress.IPv4Address(host)
    except ValueError:
        raise AccessError(f"{text!r}: expected HOST or HOST:PORT with HOST an IPv4 address such as 127.0.0.1") from None
    if not sep:
        return AddressRule(host)
    if not port.isdigit() or len(port) > 5 or not 0 < int(port) < 65536:
        raise AccessError(f"{text!r}: port must be 1..65535")
    return AddressRule(host, int(port))


def allowed(address: tuple[str, int], rules: tuple[AddressRule, ...] | None) -> bool:
    """True when ``rules`` is None (no allowlist) or one rule matches ``address``."""
    return rules is None or any(rule.matches(address) for rule in rules)
