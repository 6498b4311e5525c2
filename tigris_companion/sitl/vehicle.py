"""The SITL's MAVLink face: an ArduPlane-like vehicle endpoint over the project's Link.

Speaks as sysid 1 / compid 1: HEARTBEAT (MAV_TYPE_FIXED_WING, MAV_AUTOPILOT_ARDUPILOTMEGA,
mode in custom_mode), GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD, SYS_STATUS, HOME_POSITION,
MISSION_CURRENT streams; MISSION_ITEM_REACHED and STATUSTEXT as they happen; a COMMAND_ACK for
every COMMAND_LONG; the vehicle side of the mission protocol through ``MissionReceiver`` with
ArduPilot's options (home at seq 0, MISSION_REQUEST unless ``request_int``).

Clocks: the vehicle's clock is simulated time (time_boot_ms); SYSTEM_TIME reports
``boot_unix_s`` plus it. Telemetry streams are scheduled in simulated time (as in ArduPilot's SITL, so a
speed-up raises the wall-clock message rate); the mission protocol's resends and timeouts run
on the link's wall clock, because the peer's timeouts do.
"""

from __future__ import annotations

import math
from tigris_companion.angles import wrap_pi
from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.mavlink_ids import (
    GLOBAL_FRAMES,
    INT_DEG_SCALE,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MavAutopilot,
    MavCmd,
    MavDataStream,
    MavFrame,
    MavMissionResult,
    MavResult,
    MavState,
    MavType,
    MsgId,
)
from tigris_companion.autopilot.messages import Message, MissionItem, msg
from tigris_companion.autopilot.mission_protocol import MissionReceiver, ReceiverOptions
from tigris_companion.autopilot.param_protocol import PARAM_MESSAGES, ParamServer
from tigris_companion.geo import Origin
from tigris_companion.sitl.flight_controller import FlightController, MissionStep, Mode, StepKind
from tigris_companion.sitl.flight import Aircraft

SYSID, COMPID = 1, 1
MAV_MODE_FLAG_STABILIZE_ENABLED = 16
MAV_MODE_FLAG_GUIDED_ENABLED = 8
MAV_MODE_FLAG_AUTO_ENABLED = 4
MSG_ID_SYS_STATUS = 1
MSG_ID_SYSTEM_TIME = 2
MSG_ID_SET_MODE = 11  # COMMAND_ACK.command for a SET_MODE message, as ArduPilot answers it
CMD_NAV_LOITER_TURNS = 18
CMD_NAV_LOITER_TIME = 19
CMD_MISSION_START = 300
CMD_COMPONENT_ARM_DISARM = 400
CMD_DO_REPOSITION = 192
MAV_SEVERITY_INFO = 6
MISSION_STATE_NO_MISSION, MISSION_STATE_ACTIVE, MISSION_STATE_PAUSED, MISSION_STATE_COMPLETE = 1, 3, 4, 5

TERRAIN_BLOCKS_LOADED = 64  # TERRAIN_REPORT.loaded over a DEM: a full grid cache (any nonzero number)
# Default stream intervals [s of simulated time]: about 1 Hz, as ArduPlane's defaults.
DEFAULT_INTERVALS_S = {
    int(MsgId.HEARTBEAT): 1.0,
    int(MsgId.GLOBAL_POSITION_INT): 1.0,
    int(MsgId.ATTITUDE): 1.0,
    int(MsgId.VFR_HUD): 1.0,
    MSG_ID_SYS_STATUS: 1.0,
    MSG_ID_SYSTEM_TIME: 1.0,
    int(MsgId.MISSION_CURRENT): 1.0,
    int(MsgId.HOME_POSITION): 0.0,  # only on request, or with SET_MESSAGE_INTERVAL
    int(MsgId.TERRAIN_REPORT): 0.0,  # in EXTRA3 (ArduPlane GCS_Mavlink.cpp); here on request
    int(MsgId.WIND): 0.0,  # in EXTRA3 too; here on request
}
# REQUEST_DATA_STREAM groups -> the messages they carry (ArduPilot's grouping).
STREAM_GROUPS = {
    int(MavDataStream.EXTENDED_STATUS): (MSG_ID_SYS_STATUS, int(MsgId.MISSION_CURRENT)),
    int(MavDataStream.POSITION): (int(MsgId.GLOBAL_POSITION_INT),),
    int(MavDataStream.EXTRA1): (int(MsgId.ATTITUDE),),
    int(MavDataStream.EXTRA2): (int(MsgId.VFR_HUD),),
    12: (MSG_ID_SYSTEM_TIME, int(MsgId.WIND)),  # MAV_DATA_STREAM_EXTRA3
}
STREAM_ALL = 0


def mission_steps(items: list[MissionItem], origin: Origin) -> list[MissionStep]:
    """MAVLink mission items (seq 0 = home) -> the autopilot's local MissionSteps."""
    steps = [MissionStep(StepKind.HOME)]
    for item in items[1:]:
        steps.append(_step(item, origin))
    return steps


_NAV_KINDS = {
    int(MavCmd.NAV_WAYPOINT): StepKind.WAYPOINT,
    int(MavCmd.NAV_LOITER_UNLIM): StepKind.LOITER_UNLIM,
    CMD_NAV_LOITER_TURNS: StepKind.LOITER_TURNS,
    CMD_NAV_LOITER_TIME: StepKind.LOITER_TIME,
}


def _step(item: MissionItem, origin: Origin) -> MissionStep:
    if item.command == MavCmd.NAV_RETURN_TO_LAUNCH:
        return MissionStep(StepKind.RETURN_TO_LAUNCH)
    if item.command == MavCmd.DO_CHANGE_SPEED:
        return MissionStep(StepKind.CHANGE_SPEED, airspeed_m_s=item.param2)  # -1: unchanged, -2: AIRSPEED_CRUISE
    kind = _NAV_KINDS.get(item.command)
    if kind is None or item.frame not in GLOBAL_FRAMES:
        return MissionStep(StepKind.IGNORED)
    terrain = item.frame in (MavFrame.GLOBAL_TERRAIN_ALT, MavFrame.GLOBAL_TERRAIN_ALT_INT)
    alt_amsl = item.z if item.frame in (MavFrame.GLOBAL, MavFrame.GLOBAL_INT) else origin.alt_amsl_m + item.z
    east, north, up = origin.to_enu(item.lat_deg, item.lon_deg, alt_amsl)
    # a terrain-frame altitude is above the terrain (AP_Mission: Location with terrain_alt set)
    common = dict(north_m=float(north), east_m=float(east), alt_m=float(item.z if terrain else up), terrain=terrain)
    if kind is StepKind.WAYPOINT:
        # AP_Mission::mavlink_int_to_mission_cmd keeps param2 as whole metres, at most 255
        acceptance = float(min(int(item.param2), 255)) if item.param2 > 0 else 0.0
        return MissionStep(kind, acceptance_radius_m=acceptance, **common)
    if kind is StepKind.LOITER_TURNS:
        return MissionStep(kind, turns=item.param1, loiter_radius_m=item.param3, **common)
    if kind is StepKind.LOITER_TIME:
        return MissionStep(kind, loiter_time_s=item.param1, loiter_radius_m=item.param3, **common)
    return MissionStep(kind, loiter_radius_m=item.param3, **common)


class VehicleEndpoint:
    """Serves one Aircraft over one Link; call ``service(sim_time_s)`` after every control step."""

    def __init__(
        self,
        link: Link,
        aircraft: Aircraft,
        options: ReceiverOptions = ReceiverOptions.ardupilot(),
        boot_unix_s: float = 0.0,
    ):
        self.link = link
        self.aircraft = aircraft
        self.origin = aircraft.origin
        self.receiver = MissionReceiver(options)
        self.receiver.set_home(self.origin.lat_deg, self.origin.lon_deg, self.origin.alt_amsl_m)
        self.receiver.mission = [self.receiver.home]
        self.receiver.current_seq = aircraft.controller.current_seq
        self.params = ParamServer(aircraft.parameters)  # the autopilot's ArduPlane-named parameters, live
        self._mission_key: tuple = tuple(self.receiver.mission)
        self.intervals_s = dict(DEFAULT_INTERVALS_S)
        self._next_due_s = {mid: 0.0 for mid in self.intervals_s}
        self._last_current: int | None = None
        self._after_ack: list[Message] = []  # sent after the COMMAND_ACK being prepared
        self._clock = link.clock
        self._boot_unix_s = boot_unix_s

    def vehicle_unix_s(self) -> float:
        """The vehicle's Unix time: boot time plus simulated time (what SYSTEM_TIME reports)."""
        return self._boot_unix_s + self.aircraft.time_s

    @property
    def controller(self) -> FlightController:
        return self.aircraft.controller

    # --- outgoing -------------------------------------------------------------------------

    def _send(self, message: Message) -> None:
        self.link.send_message(message)

    def _message(self, mid: int) -> Message | None:
        a, t, n = self.aircraft, self.aircraft.truth, self.aircraft.nav
        boot_ms = int(a.time_s * 1000) & 0xFFFFFFFF
        if mid == MsgId.HEARTBEAT:
            mode = self.controller.mode
            base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV_MODE_FLAG_SAFETY_ARMED | MAV_MODE_FLAG_STABILIZE_ENABLED
            base |= MAV_MODE_FLAG_GUIDED_ENABLED | (MAV_MODE_FLAG_AUTO_ENABLED if mode == Mode.AUTO else 0)
            return msg("HEARTBEAT", type=int(MavType.FIXED_WING), autopilot=int(MavAutopilot.ARDUPILOTMEGA),
                       base_mode=base, custom_mode=int(mode), system_status=int(MavState.ACTIVE), mavlink_version=3)
        if mid == MsgId.GLOBAL_POSITION_INT:
            return msg("GLOBAL_POSITION_INT", time_boot_ms=boot_ms,
                       lat=round(t.lat_deg * INT_DEG_SCALE), lon=round(t.lon_deg * INT_DEG_SCALE),
                       alt=round(t.alt_amsl_m * 1000), relative_alt=round(n.up_m * 1000),
                       vx=round(t.north_m_s * 100), vy=round(t.east_m_s * 100), vz=round(t.down_m_s * 100),
                       hdg=round(math.degrees(t.heading_rad) * 100) % 36000)
        if mid == MsgId.ATTITUDE:
            return msg("ATTITUDE", time_boot_ms=boot_ms, roll=t.roll_rad, pitch=t.pitch_rad, yaw=wrap_pi(t.heading_rad),
                       rollspeed=t.roll_rate_rad_s, pitchspeed=t.pitch_rate_rad_s, yawspeed=t.yaw_rate_rad_s)
        if mid == MsgId.VFR_HUD:
            return msg("VFR_HUD", airspeed=t.airspeed_m_s, groundspeed=math.hypot(t.north_m_s, t.east_m_s),
                       heading=round(math.degrees(t.heading_rad)) % 360, throttle=round(t.throttle * 100),
                       alt=t.alt_amsl_m, climb=-t.down_m_s)
        if mid == MSG_ID_SYSTEM_TIME:
            return msg("SYSTEM_TIME", time_unix_usec=int(self.vehicle_unix_s() * 1e6), time_boot_ms=boot_ms)
        if mid == MSG_ID_SYS_STATUS:
            return msg("SYS_STATUS", voltage_battery=16800, current_battery=round(t.throttle * 3000),
                       battery_remaining=-1, load=100)
        if mid == MsgId.MISSION_CURRENT:
            return self._mission_current()
        if mid == MsgId.HOME_POSITION:
            o = self.origin
            return msg("HOME_POSITION", latitude=round(o.lat_deg * INT_DEG_SCALE),
                       longitude=round(o.lon_deg * INT_DEG_SCALE), altitude=round(o.alt_amsl_m * 1000),
                       q=[1.0, 0.0, 0.0, 0.0], time_usec=int(a.time_s * 1e6))
        if mid == MsgId.TERRAIN_REPORT:
            return self._terrain_report()
        if mid == MsgId.WIND:
            # GCS_MAVLINK_Plane::send_wind: where it comes from, atan2(-wind.y, -wind.x) in degrees; the steady
            # wind is the estimate (ArduPlane's EKF converges on it; gusts and turbulence are not in it)
            north, east = a.wind_ne_m_s
            return msg("WIND", direction=math.degrees(math.atan2(-east, -north)), speed=math.hypot(north, east),
                       speed_z=0.0)
        return None

    def _terrain_report(self) -> Message:
        """AP_Terrain::send_terrain_report for the aircraft's position: spacing TERRAIN_SPACING when the
        terrain data covers it (here: over a mission's DEM, which is the autopilot's terrain data), else 0;
        none pending (AP_Terrain::get_statistics: every grid block it wants is loaded)."""
        a, t = self.aircraft, self.aircraft.truth
        known = a.ground is not None
        ground = a.ground_amsl_m(a.nav.east_m, a.nav.north_m)
        return msg("TERRAIN_REPORT", lat=round(t.lat_deg * INT_DEG_SCALE), lon=round(t.lon_deg * INT_DEG_SCALE),
                   spacing=int(self.controller.p.terrain_spacing_m) if known else 0,
                   terrain_height=ground if known else 0.0, current_height=t.alt_amsl_m - ground if known else 0.0,
                   pending=0, loaded=TERRAIN_BLOCKS_LOADED if known else 0)

    def _mission_current(self) -> Message:
        c = self.controller
        if len(c.mission) <= 1:
            state = MISSION_STATE_NO_MISSION
        elif c.mission_complete:
            state = MISSION_STATE_COMPLETE
        elif c.mode == Mode.AUTO:
            state = MISSION_STATE_ACTIVE
        else:
            state = MISSION_STATE_PAUSED
        return msg("MISSION_CURRENT", seq=c.current_seq, total=len(self.receiver.mission),
                   mission_state=state, mission_mode=int(c.mode == Mode.AUTO))

    def _streams(self, sim_s: float) -> None:
        for mid, interval in self.intervals_s.items():
            if interval <= 0 or sim_s < self._next_due_s[mid]:
                continue
            due = self._next_due_s[mid]
            self._next_due_s[mid] = (due if due > sim_s - interval else sim_s) + interval
            message = self._message(mid)
            if message is not None:
                self._send(message)

    def _events(self) -> None:
        for seq in self.controller.pop_reached():
            self._send(msg("MISSION_ITEM_REACHED", seq=seq))
        for text in self.controller.pop_messages():
            self.statustext(text)
        if self.controller.current_seq != self._last_current:
            self._last_current = self.controller.current_seq
            self._send(self._mission_current())
        self.receiver.current_seq = self.controller.current_seq

    def statustext(self, text: str, severity: int = MAV_SEVERITY_INFO) -> None:
        self._send(msg("STATUSTEXT", severity=severity, text=text[:50]))

    # --- incoming -------------------------------------------------------------------------

    def service(self, sim_s: float) -> None:
        """Handle everything received, run the protocol timers, send due telemetry and events."""
        for message in self.link.poll():
            self.handle(message)
        self.link.send_all(self.receiver.tick(self._clock()))
        self._sync_mission()
        self._events()
        self._streams(sim_s)

    def _for_us(self, message: Message) -> bool:
        # ArduPilot processes a message addressed to its own sysid or to 0, broadcast
        # (libraries/GCS_MAVLink/MAVLink_routing.cpp, MAVLink_routing::check_and_forward)
        sysid = self.link.source_system
        return int(message.get("target_system", sysid)) in (0, sysid)

    def handle(self, message: Message) -> None:
        if not self._for_us(message):
            return
        name = message.name
        if name == "COMMAND_LONG":
            self._command(message, [message[f"param{i}"] for i in range(1, 8)])
        elif name == "COMMAND_INT":
            p = [message["param1"], message["param2"], message["param3"], message["param4"],
                 message["x"] / INT_DEG_SCALE, message["y"] / INT_DEG_SCALE, message["z"]]
            self._command(message, p)
        elif name == "SET_MODE":
            self._after_ack = []
            result = self._set_mode(int(message["custom_mode"]))
            self._send(msg("COMMAND_ACK", command=MSG_ID_SET_MODE, result=int(result),
                           target_system=message.src_system, target_component=message.src_component))
            for m in self._after_ack:
                self._send(m)
        elif name == "REQUEST_DATA_STREAM":
            self._data_stream(int(message["req_stream_id"]), float(message["req_message_rate"]),
                              bool(message["start_stop"]))
        elif name in ("MISSION_ITEM_INT", "MISSION_ITEM") and int(message.get("current", 0)) == 2:
            self._guided_item(message)
        elif name in PARAM_MESSAGES:
            self.link.send_all(self.params.handle(message))
        elif name == "MISSION_SET_CURRENT":
            seq = int(message["seq"])
            if seq > 0 and self.controller.jump_to_item(seq):
                self.receiver.current_seq = seq
            self._send(self._mission_current())
        else:
            self.link.send_all(self.receiver.handle(message, self._clock()))
            self._sync_mission()

    def _sync_mission(self) -> None:
        """Give the autopilot the stored mission whenever it changed and no upload is running."""
        if self.receiver.receiving:
            return
        key = tuple(self.receiver.mission)
        if key == self._mission_key:
            return
        self._mission_key = key
        items = list(self.receiver.mission) or [self.receiver.home]
        self.controller.set_mission(mission_steps(items, self.origin))

    def _guided_item(self, message: Message) -> None:
        item = MissionItem.from_message(message)
        step = _step(item.with_seq(1), self.origin)
        result = MavMissionResult.ACCEPTED
        if step.kind in (StepKind.WAYPOINT, StepKind.LOITER_UNLIM):
            self.controller.set_guided_target(step.north_m, step.east_m, step.alt_m)
        else:
            result = MavMissionResult.ERROR
        self._send(msg("MISSION_ACK", target_system=message.src_system, target_component=message.src_component,
                       type=int(result), mission_type=0))

    def _set_mode(self, custom_mode: int) -> MavResult:
        try:
            mode = Mode(custom_mode)
        except ValueError:
            return MavResult.FAILED
        self.controller.set_mode(mode)
        self._after_ack.append(self._message(int(MsgId.HEARTBEAT)))
        return MavResult.ACCEPTED

    def _data_stream(self, group: int, rate_hz: float, start: bool) -> None:
        targets = [m for ids in STREAM_GROUPS.values() for m in ids] if group == STREAM_ALL else STREAM_GROUPS.get(group, ())
        for mid in targets:
            self.intervals_s[mid] = 1.0 / rate_hz if start and rate_hz > 0 else 0.0
            self._next_due_s[mid] = 0.0  # the new rate starts now

    def _command(self, message: Message, p: list[float]) -> None:
        """Run a command; its COMMAND_ACK goes out first, then what the command produced."""
        command = int(message["command"])
        self._after_ack = []
        result = self._run_command(command, p)
        self._send(msg("COMMAND_ACK", command=command, result=int(result),
                       target_system=message.src_system, target_component=message.src_component))
        for m in self._after_ack:
            self._send(m)
        self._after_ack = []

    def _run_command(self, command: int, p: list[float]) -> MavResult:
        if command == MavCmd.DO_SET_MODE:
            if not int(p[0]) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return MavResult.UNSUPPORTED
            return self._set_mode(int(p[1]))
        if command == MavCmd.DO_SET_MISSION_CURRENT:
            seq = int(p[0])
            if seq <= 0 or not self.controller.jump_to_item(seq):
                return MavResult.FAILED
            self.receiver.current_seq = seq
            self._after_ack.append(self._mission_current())
            return MavResult.ACCEPTED
        if command == CMD_MISSION_START:
            if len(self.controller.mission) < 2:
                return MavResult.FAILED
            first = int(p[0])
            if first > 0 and not self.controller.jump_to_item(first):
                return MavResult.FAILED
            self.controller.set_mode(Mode.AUTO)
            return MavResult.ACCEPTED
        if command == MavCmd.SET_MESSAGE_INTERVAL:
            mid, interval_us = int(p[0]), p[1]
            if mid not in self.intervals_s and self._message(mid) is None:
                return MavResult.UNSUPPORTED
            if interval_us == 0:
                self.intervals_s[mid] = DEFAULT_INTERVALS_S.get(mid, 0.0)
            else:
                self.intervals_s[mid] = 0.0 if interval_us < 0 else interval_us / 1e6
            self._next_due_s[mid] = 0.0  # the new rate starts now
            return MavResult.ACCEPTED
        if command == MavCmd.REQUEST_MESSAGE:
            message = self._message(int(p[0]))
            if message is None:
                return MavResult.UNSUPPORTED
            self._after_ack.append(message)
            return MavResult.ACCEPTED
        if command == CMD_DO_REPOSITION:
            if not (math.isfinite(p[4]) and math.isfinite(p[5])):
                return MavResult.DENIED
            alt = p[6] if math.isfinite(p[6]) else self.aircraft.nav.up_m
            east, north, _ = self.origin.to_enu(p[4], p[5], self.origin.alt_amsl_m)
            self.controller.set_guided_target(float(north), float(east), float(alt))
            return MavResult.ACCEPTED
        if command == CMD_COMPONENT_ARM_DISARM:
            return MavResult.ACCEPTED if int(p[0]) == 1 else MavResult.DENIED  # no disarming in flight
        return MavResult.UNSUPPORTED
