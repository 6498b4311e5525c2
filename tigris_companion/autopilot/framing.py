"""MAVLink framing and signing: frames cut from bytes, MAVLink 2 signatures, fields encoded into messages.

The only module that imports pymavlink (but for the independent test vehicle,
``testing/fake_vehicle.py``): its ardupilotmega dialect decodes, encodes and signs single frames;
``Link`` (autopilot/link.py) only handles the message objects made here.
"""

from __future__ import annotations

import hashlib
import hmac
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as _dialect

from tigris_companion.autopilot.link_counters import LinkCounters

_MAX_BAD_CANDIDATES = 16  # failed frame candidates in one datagram before the rest of it is dropped
_SIGNING_EPOCH_UNIX_S = 1_420_070_400  # 2015-01-01 00:00 UTC: MAVLink signing timestamps count 10 us from here
_SIGNING_NEW_STREAM_S = 60.0  # a new signed stream may lag our timestamp by this much (MAVLink signing spec)


def _message_class(name: str):
    cls = getattr(_dialect, f"MAVLink_{name.lower()}_message", None)
    if cls is None:
        raise ValueError(f"unknown MAVLink message name {name!r}")
    return cls


def _default(fieldtype: str, array_length: int) -> Any:
    if fieldtype == "char":
        return b""
    base = 0.0 if fieldtype in ("float", "double") else 0
    return [base] * array_length if array_length else base


def encode_fields(name: str, fields: dict[str, Any]):
    """A pymavlink message object for ``name`` with ``fields`` (absent ones zero)."""
    cls = _message_class(name)
    unknown = set(fields) - set(cls.fieldnames)
    if unknown:
        raise ValueError(f"{name} has no field(s) {sorted(unknown)}")
    kwargs = {}
    for fname, ftype, alen in zip(cls.fieldnames, cls.fieldtypes, cls.array_lengths):
        value = fields.get(fname, _default(ftype, alen))
        if ftype == "char" and isinstance(value, str):
            value = value.encode("utf-8")
        kwargs[fname] = value
    return cls(**kwargs)


def new_decoder():
    """A pymavlink decoder for ``_Framer.feed``, which hands it one candidate frame at a time."""
    decoder = _dialect.MAVLink(None)
    decoder.robust_parsing = True
    return decoder


def new_encoder(source_system: int, source_component: int):
    """A pymavlink encoder sending as (``source_system``, ``source_component``)."""
    return _dialect.MAVLink(None, srcSystem=source_system, srcComponent=source_component)


_V1, _V2 = 0xFE, 0xFD


class _Framer:
    """Cuts a byte stream into MAVLink frames. Unlike pymavlink's parser, a frame that fails its
    checksum drops only its start byte and the search resumes right after it, so a bogus
    header in garbage cannot swallow the real frames that follow."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.stuck_since_s: float | None = None  # when the buffered partial frame last grew a frame

    def feed(self, data: bytes, decoder, counters: LinkCounters, *, now_s: float, datagram: bool = False) -> list:
        """Frames completed by ``data``. With ``datagram`` (UDP: frames never span datagrams, or
        a stream flushed after a stall) a frame cut short by the end of the bytes is a bogus
        header: skip its start byte."""
        out = self._feed(data, decoder, counters, datagram)
        if not self.buf:
            self.stuck_since_s = None
        elif out or self.stuck_since_s is None:
            self.stuck_since_s = now_s
        return out

    def _feed(self, data: bytes, decoder, counters: LinkCounters, datagram: bool) -> list:
        buf = self.buf
        buf.extend(data)
        out = []
        i = 0
        n = len(buf)
        failures = 0  # candidates skipped one byte on; a datagram stops being searched after _MAX_BAD_CANDIDATES
        while i < n:
            if datagram and failures >= _MAX_BAD_CANDIDATES:
                counters.garbage_bytes += n - i
                i = n
                break
            starts = [j for j in (buf.find(_V2, i), buf.find(_V1, i)) if j >= 0]
            if not starts:
                counters.garbage_bytes += n - i
                i = n
                break
            j = min(starts)
            counters.garbage_bytes += j - i
            i = j
            if n - i < 3 and not datagram:
                break
            if n - i < 3:
                counters.garbage_bytes += n - i
                i = n
                break
            if buf[i] == _V2:
                flags = buf[i + 2]
                if flags & ~0x01:
                    counters.garbage_bytes += 1  # not a MAVLink 2 header
                    i += 1
                    failures += 1
                    continue
                size = 12 + buf[i + 1] + (13 if flags & 0x01 else 0)
            else:
                size = 8 + buf[i + 1]
            if n - i < size:
                if not datagram:
                    break
                counters.garbage_bytes += 1
                i += 1
                failures += 1
                continue
            try:
                m = decoder.decode(bytearray(buf[i : i + size]))
            except Exception:  # bad checksum or mangled header: resync one byte on
                counters.bad_crc += 1
                i += 1
                failures += 1
                continue
            if isinstance(m, _dialect.MAVLink_unknown):
                # An unknown id has no CRC_EXTRA, so its checksum proves nothing: it may be a bogus
                # header in garbage spanning a real frame. Resync one byte on, as for a bad CRC.
                counters.unknown += 1
                i += 1
                failures += 1
                continue
            i += size
            out.append(m)
        self.buf = buf[i:]
        return out


class _Signing:
    """MAVLink 2 message signing (the spec's "Message Signing"; ArduPilot: libraries/GCS_MAVLink/GCS_Signing.cpp).

    Outgoing: pymavlink signs with our ``link_id`` and a timestamp [10 us since 2015-01-01] kept at
    least at the wall clock. Incoming: the signature (first 6 bytes of SHA-256 over key + frame
    without them) is checked in constant time before anything else, and only then the timestamp:
    newer than the last one of its stream (link id, system, component), or for a new stream at
    most a minute behind ours. pymavlink's own check records a stream's timestamp before it checks
    the signature, so one forged frame could lock a stream out; this one does not.
    """

    def __init__(self, key: bytes, link_id: int, encoder, unix_clock: Callable[[], float]):
        self.key = key
        self._unix_clock = unix_clock
        self._encoder = encoder
        self._streams: dict[tuple[int, int, int], int] = {}
        encoder.signing.secret_key = key
        encoder.signing.link_id = link_id
        encoder.signing.sign_outgoing = True
        encoder.signing.timestamp = self._now()

    def _now(self) -> int:
        return max(0, int((self._unix_clock() - _SIGNING_EPOCH_UNIX_S) * 100_000))

    def before_send(self) -> None:
        self._encoder.signing.timestamp = max(self._encoder.signing.timestamp, self._now())

    def check(self, m) -> str | None:
        """None if ``m`` is validly signed; else "unsigned" or "bad_signature"."""
        buf = bytes(m.get_msgbuf())
        if buf[0] != _V2 or not buf[2] & 0x01:
            return "unsigned"
        expected = hashlib.sha256(self.key + buf[:-6]).digest()[:6]
        if not hmac.compare_digest(expected, buf[-6:]):
            return "bad_signature"
        stream = (buf[-13], m.get_srcSystem(), m.get_srcComponent())
        timestamp = int.from_bytes(buf[-12:-6], "little")
        last = self._streams.get(stream)
        ours = self._encoder.signing.timestamp
        if (last is not None and timestamp <= last) or (
                last is None and timestamp + int(_SIGNING_NEW_STREAM_S * 100_000) < ours):
            return "bad_signature"  # a replay (or a stream that starts far in the past)
        self._streams[stream] = timestamp
        self._encoder.signing.timestamp = max(ours, timestamp)
        return None
