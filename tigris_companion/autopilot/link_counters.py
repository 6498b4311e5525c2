"""What a MAVLink link saw: the counters its transports, its framer and ``Link`` add to."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class LinkCounters:
    """What the link saw. Drops are counted, never fatal."""

    rx_messages: int = 0  # messages handed up
    tx_messages: int = 0
    garbage_bytes: int = 0  # bytes that were not part of any MAVLink frame
    bad_crc: int = 0  # frames with a bad checksum (dropped)
    unknown: int = 0  # frames with a message id this dialect does not know (dropped)
    nan_fields: int = 0  # NaN/inf float fields seen (message still handed up)
    filtered: int = 0  # valid messages from a system/component we do not listen to
    send_errors: int = 0  # writes that failed (peer gone; retried by the protocol)
    reconnects: int = 0  # TCP (re)connections made after the first
    datagrams: int = 0  # UDP datagrams read, heard or not
    foreign: int = 0  # datagrams from an address not heard (allow_from, or another than the locked peer)
    unsigned: int = 0  # with a signing key: messages without a signature (dropped)
    bad_signature: int = 0  # with a signing key: wrong signature or a replayed timestamp (dropped)
    locks: int = 0  # udpin: times the link locked to the autopilot's address
