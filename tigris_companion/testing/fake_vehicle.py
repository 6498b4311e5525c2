"""An independent test vehicle written directly on pymavlink's mavutil (the oracle).

It does NOT use the project's link or mission-protocol code; it shares only the storage model
of each autopilot (``Dialect.read_back``, the table in docs/mavlink.md), so the items it stores
and sends back are the ones the real autopilot's conversion functions produce. Profiles:

- ``ardupilot``: HEARTBEAT.autopilot 3; asks for items with MISSION_REQUEST; home at seq 0 (a
  download returns the current home there, frame 0, AMSL); items stored as they arrive (a
  failed upload leaves a mix) and returned as AP_Mission returns them (DO_CHANGE_SPEED with
  frame 0 and x = y = z = 0, altitude truncated to cm, radii to whole metres, non-INT frames);
  a wrong-seq item gets ACK INVALID_SEQUENCE with the transfer left open; a duplicate item after
  the transfer is ignored; re-request every 1 s, cancel after 8 s of silence.
- ``px4``: HEARTBEAT.autopilot 12; MISSION_REQUEST_INT; no home item; the new mission replaces
  the old only when complete; a wrong-seq item is ignored; re-request after 0.25 s, gives up
  silently after 5 s; items returned as PX4's format_mavlink_mission_item returns them.
- ``mavsdk``: a vehicle on MAVSDK's MissionRawServer (reports itself as PX4): MISSION_REQUEST_INT;
  every item is appended whatever its seq and the next request is seq + 1; re-request after
  0.5 s, gives up silently after 5 requests for one item; fields kept as received.

In flight (``fly_item_s``): in AUTO the vehicle starts the next item of its stored mission every
``fly_item_s`` seconds, reading it from storage as it starts it (ArduPilot's
AP_Mission::advance_current_nav_cmd -> get_next_cmd -> read_cmd_from_storage: an upload written
in place meanwhile is what it flies next), DO items at once, and stays on a NAV_LOITER_UNLIM
(verify_loiter_unlim never completes). ``held_log`` records, whenever it changes, what the
vehicle would fly from its current item to the loiter that ends it: (time, mode, items).

Partial writes (ArduPilot, MissionItemProtocol.cpp handle_mission_write_partial_list): items
start..end requested and written in place, start and end within the count. An item while no
upload is under way: MISSION_ACK ERROR on ArduPilot (GCS_Common.cpp handle_mission_item). PX4:
an item marked current becomes current with the new mission, else the old index within the new
count (mavlink_mission.cpp handle_mission_item_both, navigator/mission_base.cpp
updateMavlinkMission). MAVSDK: an abandoned upload leaves what arrived as the mission
(mission_raw_server_impl.cpp: ``_current_mission = items`` whatever the result).

Faults (``Faults``): refuse the upload (DENIED), an error ACK when item k arrives, stall
before requesting item k, a download that differs at seq k, a wrong storage rule (every field
kept as sent), lost final ACK, garbage bytes on the link, no DO_SET_MISSION_CURRENT support; ``restart()`` closes and reopens the endpoint.
"""

from __future__ import annotations

import math
import os
import select
import socket
import threading
import time
from dataclasses import dataclass, replace

import numpy as np
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tigris_companion.autopilot.dialect import VEHICLE_FLAVOURS, ItemRefused, WrongSeq
from tigris_companion.autopilot.limits import default_params
from tigris_companion.autopilot.messages import Message, MissionItem
from tigris_companion.autopilot.param_protocol import PARAM_MESSAGES, DictStore, ParamServer

HOME = (47.397742, 8.545594, 488.0)


@dataclass
class Faults:
    deny_upload: bool = False
    error_ack_at_seq: int | None = None
    error_ack_result: int = mavlink.MAV_MISSION_ERROR
    stall_at_seq: int | None = None
    corrupt_download_seq: int | None = None
    drop_final_ack: bool = False
    garbage_every_s: float = 0.0
    no_set_current_command: bool = False
    no_message_interval: bool = False  # an old autopilot: only REQUEST_DATA_STREAM
    deny_mode: bool = False  # DO_SET_MODE answered MAV_RESULT_DENIED
    store_as_sent: bool = False  # a deliberately wrong storage rule: every field kept as uploaded
    give_up_downloads: int = 0  # this many downloads get their MISSION_COUNT and no item after it (a
    # MAVSDK server that gave the transfer up: mavlink_mission_transfer_server.cpp answers no more of it)


def _unshared_udp_port(host: str) -> int:
    """A UDP port no socket holds: picked by a bind without SO_REUSEADDR. mavutil binds udpin with
    it, and port 0 with it may hand out a port another such socket holds (a parallel test's
    vehicle), each datagram then reaching only one of the two."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind((host, 0))
        return probe.getsockname()[1]


def _home_item() -> MissionItem:
    return MissionItem(seq=0, command=16, frame=0, x=int(HOME[0] * 1e7), y=int(HOME[1] * 1e7), z=HOME[2])


class FakeVehicle:
    def __init__(self, url: str = "udpin:127.0.0.1:0", *, profile: str = "ardupilot", faults: Faults | None = None,
                 heartbeat_hz: float = 2.0, stream_hz: float = 4.0, sysid: int = 1, compid: int = 1,
                 max_items: int = 700, seed: int = 0, params: dict[str, float] | None = None,
                 fly_item_s: float | None = None):
        self.flavour = VEHICLE_FLAVOURS[profile]
        self.profile = profile
        self.faults = faults or Faults()
        self.heartbeat_hz = heartbeat_hz
        self.stream_hz = stream_hz
        self.sysid, self.compid = sysid, compid
        self.max_items = max_items
        # parameters: the project's ParamServer over the flavour's documented defaults (autopilot/limits.py)
        self.params = ParamServer(DictStore(default_params(self.flavour) if params is None else params))
        self._rng = np.random.default_rng(seed)
        self._scheme = url.split(":")[0]
        self._url = url
        self.mission: list[MissionItem] = [_home_item()] if self.flavour.home_at_seq0 else []
        self.custom_mode = 11 if self._ardupilot else 0  # ArduPlane starts in RTL here
        self.current_seq = 0
        self.received: list[str] = []
        self.peer_heartbeats: list[tuple[int, int, int, int]] = []
        self.commands: list[int] = []
        self.uploads_accepted = 0
        self.downloads_started = 0  # MISSION_REQUEST_LISTs answered
        self.fly_item_s = fly_item_s
        self.held_log: list[tuple[float, int, tuple[MissionItem, ...]]] = []
        self._next_item_s = 0.0
        self.message_intervals: dict[int, float] = {}
        self.terrain_spacing_m = 0  # TERRAIN_REPORT.spacing (ArduPilot): 0, no terrain data loaded
        self.wind_ne_m_s: tuple[float, float] | None = None  # the wind estimate it sends (None: none)
        self.data_streams: dict[int, int] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._open(url)

    # -- lifecycle -----------------------------------------------------------------------
    def _open(self, url: str) -> None:
        # mavutil speaks MAVLink 1 unless told otherwise; ArduPilot and PX4 speak MAVLink 2.
        os.environ.setdefault("MAVLINK20", "1")
        if self._scheme == "udpin" and url.endswith(":0"):
            url = f"{url[:-2]}:{_unshared_udp_port(url.split(':')[1])}"
        self.conn = mavutil.mavlink_connection(url, source_system=self.sysid, source_component=self.compid,
                                               dialect="ardupilotmega")
        if self._scheme == "udpin":  # mavutil sets SO_REUSEADDR; cleared, no later bind can share the port
            self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 0)
        sock = self.conn.port if self._scheme == "udpin" else self.conn.listen
        self.port = sock.getsockname()[1]
        self._url = f"{self._scheme}:127.0.0.1:{self.port}"
        self._reset_protocol()

    def _reset_protocol(self) -> None:
        self.receiving = False
        self._count = 0
        self._last = -1
        self._marked_current: int | None = None
        self._expected = 0
        self._peer = (0, 0)
        self._buffer: list[MissionItem] = []
        self._requests_for_expected = 0
        self._last_request_s = 0.0
        self._last_rx_s = 0.0

    @property
    def _ardupilot(self) -> bool:
        return self.flavour.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA

    @property
    def url(self) -> str:
        """The URL the companion uses to reach this vehicle."""
        return self._url.replace("udpin:", "udpout:").replace("tcpin:", "tcp:")

    def start(self) -> FakeVehicle:
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"fake-{self.profile}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3.0)
        self.conn.close()

    def restart(self, down_s: float = 0.3) -> None:
        """Reboot: close the endpoint, stay down ``down_s``, reopen on the same port (the
        mission survives, as in EEPROM; the protocol state does not)."""
        self.stop()
        time.sleep(down_s)  # the vehicle is really down for a while; nothing to wait on
        self._open(f"{self._scheme}:127.0.0.1:{self.port}")
        self.start()

    def __enter__(self) -> FakeVehicle:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- sending -------------------------------------------------------------------------
    @property
    def mav(self):
        return self.conn.mav

    def _ack(self, result: int, peer=None) -> None:
        peer = peer or self._peer
        self.mav.mission_ack_send(peer[0], peer[1], result, 0)

    def _request(self, now: float) -> None:
        self._last_request_s = now
        self._requests_for_expected += 1
        if not self.flavour.request_int:
            self.mav.mission_request_send(self._peer[0], self._peer[1], self._expected, 0)
        else:
            self.mav.mission_request_int_send(self._peer[0], self._peer[1], self._expected, 0)

    def _heartbeat(self) -> None:
        self.mav.heartbeat_send(mavlink.MAV_TYPE_FIXED_WING, self.flavour.autopilot,
                                mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
                                self.custom_mode, mavlink.MAV_STATE_ACTIVE)

    def _streams(self, t: float) -> None:
        lat, lon, alt = HOME
        self.mav.global_position_int_send(int(t * 1000) & 0xFFFFFFFF, int(lat * 1e7), int(lon * 1e7),
                                          int((alt + 120) * 1000), 120000, 1800, 0, 0, 9000)
        self.mav.attitude_send(int(t * 1000) & 0xFFFFFFFF, 0.0, 0.02, math.pi / 2, 0.0, 0.0, 0.0)
        self.mav.vfr_hud_send(20.0, 19.0, 90, 45, 120.0, 0.0)
        self.mav.mission_current_send(self.current_seq, len(self.mission), 0, 0)
        self.mav.home_position_send(int(lat * 1e7), int(lon * 1e7), int(alt * 1000), 0, 0, 0,
                                    [1, 0, 0, 0], 0, 0, 0)

    def _wind(self) -> None:
        """Once asked for, the wind estimate `wind_ne_m_s` (north, east: where the air blows to) as each autopilot
        sends it: ArduPilot's WIND (GCS_MAVLINK_Plane::send_wind: direction it comes from, atan2(-y, -x) in
        degrees, and the speed), PX4's WIND_COV (MavlinkStreamWindCov: wind_x north, wind_y east)."""
        if self.wind_ne_m_s is None:
            return
        north, east = self.wind_ne_m_s
        if self._ardupilot and mavlink.MAVLINK_MSG_ID_WIND in self.message_intervals:
            self.mav.wind_send(math.degrees(math.atan2(-east, -north)), math.hypot(north, east), 0.0)
        elif not self._ardupilot and mavlink.MAVLINK_MSG_ID_WIND_COV in self.message_intervals:
            self.mav.wind_cov_send(0, north, east, 0.0, 0.5, 0.0, math.nan, 0.0, 0.0)

    def _terrain_report(self) -> None:
        """ArduPilot, once TERRAIN_REPORT is asked for: AP_Terrain::send_terrain_report, spacing
        `terrain_spacing_m` (0: no terrain data here), none pending."""
        if self._ardupilot and mavlink.MAVLINK_MSG_ID_TERRAIN_REPORT in self.message_intervals:
            self.mav.terrain_report_send(0, 0, self.terrain_spacing_m, 0.0, 0.0, 0, 64 if self.terrain_spacing_m else 0)

    # -- the protocol --------------------------------------------------------------------
    def _addressed(self, m) -> bool:
        ts = getattr(m, "target_system", 0)
        tc = getattr(m, "target_component", 0)
        return ts in (0, self.sysid) and tc in (0, self.compid)

    def _handle(self, m, now: float) -> None:
        name = m.get_type()
        if name == "BAD_DATA":
            return
        self.received.append(name)
        if name == "HEARTBEAT":
            self.peer_heartbeats.append((m.get_srcSystem(), m.get_srcComponent(), m.type, m.autopilot))
        if not self._addressed(m):
            return
        peer = (m.get_srcSystem(), m.get_srcComponent())
        if name == "MISSION_COUNT":
            if self.faults.deny_upload:
                return self._ack(mavlink.MAV_MISSION_DENIED, peer)
            if self.receiving and peer != self._peer:
                return self._ack(mavlink.MAV_MISSION_DENIED, peer)
            if m.count > self.max_items:
                return self._ack(mavlink.MAV_MISSION_NO_SPACE, peer)
            self.receiving, self._peer, self._count, self._expected = True, peer, m.count, 0
            self._last, self._marked_current = m.count - 1, None
            self._buffer = []
            self._last_rx_s = now
            if self.flavour.store_incrementally:
                self.mission = self.mission[: m.count]
            self._requests_for_expected = 0
            self._request(now)
        elif name == "MISSION_WRITE_PARTIAL_LIST" and self.flavour.partial_write:
            if self.faults.deny_upload:  # read_only(): DENIED, as for MISSION_COUNT
                return self._ack(mavlink.MAV_MISSION_DENIED, peer)
            if self.receiving:
                return self._ack(mavlink.MAV_MISSION_DENIED, peer)
            count = len(self.mission)
            if m.start_index > count or m.end_index > count or m.end_index < m.start_index:
                return self._ack(mavlink.MAV_MISSION_ERROR, peer)
            self.receiving, self._peer, self._count = True, peer, count
            self._expected, self._last, self._marked_current = m.start_index, m.end_index, None
            self._last_rx_s = now
            self._requests_for_expected = 0
            self._request(now)
        elif name in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._on_item(m, peer, now)
        elif name == "MISSION_REQUEST_LIST":
            if self.receiving:
                return self._ack(mavlink.MAV_MISSION_DENIED, peer)
            self.downloads_started += 1
            self.mav.mission_count_send(peer[0], peer[1], len(self.mission), 0)
        elif name in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if 0 < self.downloads_started <= self.faults.give_up_downloads:
                return
            self._serve(m, peer)
        elif name == "MISSION_CLEAR_ALL":
            if self.flavour.clear_all_type_all_unsupported and m.mission_type == 255:
                return self._ack(mavlink.MAV_MISSION_UNSUPPORTED, peer)
            self.mission = self.mission[:1] if self.flavour.home_at_seq0 else []
            self._ack(mavlink.MAV_MISSION_ACCEPTED, peer)
        elif name == "MISSION_SET_CURRENT":
            if 0 <= m.seq < len(self.mission):
                self.current_seq = m.seq
                self.mav.mission_current_send(self.current_seq, len(self.mission), 0, 0)
        elif name == "COMMAND_LONG":
            self._command(m, peer)
        elif name == "REQUEST_DATA_STREAM":
            self.data_streams[m.req_stream_id] = m.req_message_rate
        elif name in PARAM_MESSAGES:
            for out in self.params.handle(Message(name, m.to_dict())):
                f = out.fields
                self.mav.param_value_send(f["param_id"].encode(), f["param_value"], f["param_type"], f["param_count"],
                                          f["param_index"])

    def _on_item(self, m, peer, now: float) -> None:
        if not self.receiving:
            if self.flavour.partial_write:  # ArduPilot: GCS_Common.cpp handle_mission_item, !prot->receiving
                self._ack(mavlink.MAV_MISSION_ERROR, peer)
            return
        if self.faults.stall_at_seq is not None and self._expected >= self.faults.stall_at_seq:
            return  # stalled: deaf to the mission protocol
        rule = self.flavour.wrong_seq
        if m.seq != self._expected and rule is not WrongSeq.APPEND:
            if rule is WrongSeq.ACK_INVALID_SEQUENCE:
                self._ack(mavlink.MAV_MISSION_INVALID_SEQUENCE, peer)
            return  # PX4 ignores it; its re-request timer asks again
        if self.faults.error_ack_at_seq is not None and m.seq == self.faults.error_ack_at_seq:
            self.receiving = False
            return self._ack(self.faults.error_ack_result, peer)
        x, y = m.x, m.y
        if m.get_type() == "MISSION_ITEM" and m.frame in (0, 3, 5, 6, 10, 11):
            x, y = int(round(x * 1e7)), int(round(y * 1e7))
        sent = MissionItem(seq=m.seq, command=m.command, frame=m.frame, param1=m.param1, param2=m.param2,
                           param3=m.param3, param4=m.param4, x=int(x), y=int(y), z=m.z, autocontinue=m.autocontinue)
        try:
            item = replace(sent, current=0) if self.faults.store_as_sent else self.flavour.read_back(sent)
        except ItemRefused as refused:
            self.receiving = False
            return self._ack(int(refused.result), peer)
        self._last_rx_s = now
        if rule is WrongSeq.APPEND:
            # MAVSDK process_mission_item_int: append, finish when the count says so, next = seq + 1
            self._buffer.append(item.with_seq(len(self._buffer)))
            if self._expected + 1 == self._count:
                return self._finish(peer)
            self._expected = m.seq + 1
        else:
            if self.flavour.store_incrementally:
                if m.seq < len(self.mission):
                    self.mission[m.seq] = item
                else:
                    self.mission.append(item)
            else:
                self._buffer.append(item)
            if getattr(m, "current", 0) == 1:
                self._marked_current = m.seq
            self._expected += 1
            if self._expected > self._last:
                return self._finish(peer)
        if self.faults.stall_at_seq is not None and self._expected >= self.faults.stall_at_seq:
            return
        self._requests_for_expected = 0
        self._request(now)

    def _finish(self, peer) -> None:
        self.receiving = False
        if not self.flavour.store_incrementally:
            self.mission = self._buffer
        self.uploads_accepted += 1
        if self.flavour.current_from_upload:
            marked = self._marked_current
            self.current_seq = marked if marked is not None else min(self.current_seq, max(len(self.mission) - 1, 0))
        elif self.current_seq >= len(self.mission):
            self.current_seq = 0
        if not self.faults.drop_final_ack:
            self._ack(mavlink.MAV_MISSION_ACCEPTED, peer)

    def _serve(self, m, peer) -> None:
        if self.receiving:
            return self._ack(mavlink.MAV_MISSION_DENIED, peer)
        if not 0 <= m.seq < len(self.mission):
            return self._ack(mavlink.MAV_MISSION_INVALID_SEQUENCE, peer)
        it = _home_item() if self.flavour.home_at_seq0 and m.seq == 0 else self.mission[m.seq]
        z = it.z + (7.0 if m.seq == self.faults.corrupt_download_seq else 0.0)
        current = int(m.seq == self.current_seq)
        if m.get_type() == "MISSION_REQUEST_INT":
            self.mav.mission_item_int_send(peer[0], peer[1], m.seq, it.frame, it.command, current, it.autocontinue,
                                           it.param1, it.param2, it.param3, it.param4, it.x, it.y, z, 0)
        else:
            self.mav.mission_item_send(peer[0], peer[1], m.seq, it.frame, it.command, current, it.autocontinue,
                                       it.param1, it.param2, it.param3, it.param4, it.x / 1e7, it.y / 1e7, z, 0)

    def _command(self, m, peer) -> None:
        self.commands.append(m.command)
        result = mavlink.MAV_RESULT_ACCEPTED
        if m.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            seq = int(m.param1)
            if self.faults.no_set_current_command:
                result = mavlink.MAV_RESULT_UNSUPPORTED
            elif 0 <= seq < len(self.mission):
                self.current_seq = seq
                if self._ardupilot and self.custom_mode == 10:
                    # in AUTO, ArduPlane runs DO items at once and reports the NAV item after them
                    nav = [i for i in range(seq, len(self.mission)) if self.mission[i].command < 95]
                    self.current_seq = nav[0] if nav else seq
            else:
                result = mavlink.MAV_RESULT_FAILED
        elif m.command == mavlink.MAV_CMD_DO_SET_MODE and self.faults.deny_mode:
            result = mavlink.MAV_RESULT_DENIED
        elif m.command == mavlink.MAV_CMD_DO_SET_MODE:
            if self._ardupilot:
                self.custom_mode = int(m.param2)
            else:
                self.custom_mode = (int(m.param2) << 16) | (int(m.param3) << 24)
        elif m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and not self.faults.no_message_interval:
            self.message_intervals[int(m.param1)] = m.param2
        else:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        self.mav.command_ack_send(m.command, result, 0, 0, peer[0], peer[1])
        if m.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT and result == mavlink.MAV_RESULT_ACCEPTED:
            self.mav.mission_current_send(self.current_seq, len(self.mission), 0, 0)

    def _tick(self, now: float) -> None:
        if not self.receiving:
            return
        if self.faults.stall_at_seq is not None and self._expected >= self.faults.stall_at_seq:
            return  # stalled: silent on the mission protocol, still alive otherwise
        f = self.flavour
        silent = f.upload_timeout_s is not None and now - self._last_rx_s > f.upload_timeout_s
        if now - self._last_request_s <= f.rerequest_s and not silent:
            return
        if silent or (f.requests_per_item is not None and self._requests_for_expected >= f.requests_per_item):
            self.receiving = False  # gives up; ArduPilot says so, PX4 and MAVSDK go quiet
            if f.keeps_partial_upload:
                self.mission = self._buffer
            if f.cancel_ack:
                self._ack(mavlink.MAV_MISSION_OPERATION_CANCELLED)
        else:
            self._request(now)

    def _fd(self) -> int | None:
        if self._scheme == "udpin":
            return self.conn.port.fileno()
        return self.conn.port.fileno() if self.conn.port is not None else self.conn.listen.fileno()

    def _run(self) -> None:
        next_hb = next_stream = next_garbage = time.monotonic()
        while not self._stop.is_set():
            fd = self._fd()
            select.select([fd], [], [], 0.01)
            now = time.monotonic()
            with self._lock:
                while True:
                    m = self.conn.recv_msg()
                    if m is None:
                        break
                    self._handle(m, now)
                self._tick(now)
                self._fly(now)
                if now >= next_hb:
                    self._heartbeat()
                    next_hb = now + 1.0 / self.heartbeat_hz
                if now >= next_stream:
                    self._streams(now)
                    self._terrain_report()
                    self._wind()
                    next_stream = now + 1.0 / self.stream_hz
                if self.faults.garbage_every_s and now >= next_garbage:
                    junk = bytes(self._rng.integers(0, 256, int(self._rng.integers(5, 60))).astype(np.uint8))
                    self.conn.write(b"\xfd" + junk)
                    next_garbage = now + self.faults.garbage_every_s

    # -- flying --------------------------------------------------------------------------
    @property
    def in_auto(self) -> bool:
        return self.custom_mode == self.flavour.auto_mode.custom_mode

    def held(self) -> tuple[MissionItem, ...]:
        """The stored items from the current one to the first NAV_LOITER_UNLIM: what AUTO flies from here."""
        out = []
        for item in self.mission[max(self.current_seq, 0):]:
            out.append(item)
            if item.command == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
                break
        return tuple(out)

    def _fly(self, now: float) -> None:
        if self.fly_item_s is None:
            return
        if self.in_auto and now >= self._next_item_s and self.current_seq < len(self.mission):
            here = self.mission[self.current_seq]
            if here.command != mavlink.MAV_CMD_NAV_LOITER_UNLIM and self.current_seq + 1 < len(self.mission):
                self.current_seq += 1  # the next item, read from storage now
                while self.current_seq + 1 < len(self.mission) and self.mission[self.current_seq].command >= 95:
                    self.current_seq += 1  # DO items run at once
            self._next_item_s = now + self.fly_item_s
        entry = (self.custom_mode, self.held())
        if not self.held_log or self.held_log[-1][1:] != entry:
            self.held_log.append((now, *entry))

    # -- inspection ----------------------------------------------------------------------
    def snapshot(self) -> list[MissionItem]:
        with self._lock:
            return list(self.mission)

