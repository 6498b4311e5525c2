"""The companion's side of a live link: heartbeat, vehicle state, and running protocol machines.

``VehicleSession(link)`` pumps the link, folds every message into ``state``, sends our 1 Hz
HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER / MAV_AUTOPILOT_INVALID) and drives the pure state
machines of ``mission_protocol`` and ``command_protocol`` until they finish or a deadline
passes. Link loss is silence on every message for ``link_timeout_s``.
"""

from __future__ import annotations

from collections.abc import Callable

from tigris_companion.autopilot.command_protocol import CommandTimeouts, CommandTransaction
from tigris_companion.autopilot.errors import LinkError
from tigris_companion.autopilot.link import Link
from tigris_companion.autopilot.mavlink_ids import (
    MavAutopilot,
    MavCmd,
    MavDataStream,
    MavState,
    MavType,
    MsgId,
)
from tigris_companion.autopilot.messages import Message
from tigris_companion.autopilot.vehicle_state import VehicleState

# Stream rates the companion asks for [Hz].
DEFAULT_RATES_HZ = {
    MsgId.GLOBAL_POSITION_INT: 5.0,
    MsgId.ATTITUDE: 5.0,
    MsgId.VFR_HUD: 2.0,
    MsgId.MISSION_CURRENT: 1.0,
    MsgId.HOME_POSITION: 0.5,
}


class VehicleSession:
    def __init__(
        self,
        link: Link,
        *,
        target_system: int = 1,
        target_component: int = 1,
        heartbeat_period_s: float = 1.0,
        link_timeout_s: float = 5.0,
        on_message: Callable[[Message], None] | None = None,
    ):
        self.link = link
        self.clock = link.clock
        self.target_system = target_system
        self.target_component = target_component
        self.heartbeat_period_s = heartbeat_period_s
        self.link_timeout_s = link_timeout_s
        self.on_message = on_message
        self.state = VehicleState()
        self.set_current_by_message = False  # learned: the vehicle answers MISSION_SET_CURRENT, not the command
        self.commanded_custom_mode: int | None = None  # the mode of the last DO_SET_MODE sent (the service's own)
        self._next_heartbeat_s = -1.0
        self._opened_s = self.clock()

    def send_heartbeat_if_due(self) -> None:
        now = self.clock()
        if now >= self._next_heartbeat_s:
            sent = self.link.send(
                "HEARTBEAT", type=int(MavType.ONBOARD_CONTROLLER), autopilot=int(MavAutopilot.INVALID),
                base_mode=0, custom_mode=0, system_status=int(MavState.ACTIVE), mavlink_version=3,
            )
            if sent:  # not yet connected (TCP) or no peer yet (udpin): try again on the next pump
                self._next_heartbeat_s = now + self.heartbeat_period_s

    def pump(self, wait_s: float = 0.0) -> list[Message]:
        """Wait up to ``wait_s`` for traffic; return (and track) what arrived."""
        self.send_heartbeat_if_due()
        first = self.link.recv(wait_s)
        messages = ([first] if first is not None else []) + self.link.poll()
        now = self.clock()
        for m in messages:
            self.state.update(m, now)
            if self.on_message is not None:
                self.on_message(m)
        return messages

    def link_lost(self) -> bool:
        """True when nothing was heard for ``link_timeout_s`` (or ever, after that long)."""
        silent = self.link.silent_for_s()
        if silent == float("inf"):
            return self.clock() - self._opened_s > self.link_timeout_s
        return silent > self.link_timeout_s

    def wait_heartbeat(self, timeout_s: float) -> VehicleState:
        """Block until the autopilot's HEARTBEAT arrives; LinkError after ``timeout_s``."""
        deadline = self.clock() + timeout_s
        while self.clock() < deadline:
            for m in self.pump(min(0.1, max(0.0, deadline - self.clock()))):
                if m.name == "HEARTBEAT":
                    return self.state
        raise LinkError(self.link.url, f"no HEARTBEAT from system {self.target_system} component "
                                       f"{self.target_component} within {timeout_s:g} s")

    def wait_for(self, predicate: Callable[[Message], bool], timeout_s: float) -> Message | None:
        deadline = self.clock() + timeout_s
        while self.clock() < deadline:
            for m in self.pump(min(0.05, max(0.0, deadline - self.clock()))):
                if predicate(m):
                    return m
        return None

    def addressed_to_us(self, message: Message) -> bool:
        """False for messages targeted at another system or component (0 = broadcast)."""
        ts = message.get("target_system")
        tc = message.get("target_component")
        return ts in (None, 0, self.link.source_system) and tc in (None, 0, self.link.source_component)

    def run(self, machine, *, deadline_s: float | None = None, started: bool = False):
        """Drive a protocol machine to completion. LinkError on link loss or the deadline."""
        if not started:
            self.link.send_all(machine.start(self.clock()))
        while not machine.done:
            now = self.clock()
            if deadline_s is not None and now > deadline_s:
                raise LinkError(self.link.url, "operation deadline passed")
            self.advance(machine, self.pump(min(0.02, max(0.0, machine.next_deadline_s - now))))
            if self.link_lost() and not machine.done:
                raise LinkError(self.link.url, f"vehicle silent for more than {self.link_timeout_s:g} s")
        return machine

    def advance(self, machine, messages: list[Message]) -> None:
        """Feed `messages` addressed to us to `machine` until it is done, then let it resend or time out."""
        for m in messages:
            if not self.addressed_to_us(m):
                continue  # e.g. the autopilot answering another ground station
            self.link.send_all(machine.handle(m, self.clock()))
            if machine.done:
                return
        self.link.send_all(machine.tick(self.clock()))

    def transaction(self, command: int, params=(), *, confirm=None, require_ack=False,
                    timeouts=CommandTimeouts()) -> CommandTransaction:
        """A COMMAND_LONG transaction to the vehicle, not yet started."""
        return CommandTransaction(command, params, target_system=self.target_system,
                                  target_component=self.target_component, confirm=confirm,
                                  require_ack=require_ack, timeouts=timeouts)

    def command(self, command: int, params=(), *, confirm=None, require_ack=False, timeouts=CommandTimeouts(),
                deadline_s=None):
        """Run one COMMAND_LONG transaction; returns the finished CommandTransaction."""
        return self.run(self.transaction(command, params, confirm=confirm, require_ack=require_ack,
                                         timeouts=timeouts), deadline_s=deadline_s)

    def request_streams(self, rates_hz: dict[int, float] = DEFAULT_RATES_HZ,
                        optional_hz: dict[int, float] | None = None) -> str:
        """MAV_CMD_SET_MESSAGE_INTERVAL per message; REQUEST_DATA_STREAM if refused or unanswered.
        `optional_hz` are asked for after them without waiting for an answer: a vehicle without one sends
        nothing, and the exchange takes no longer than before (a lock-step flight is the same flight).

        Returns ``"message_interval"`` or ``"data_stream"`` (what was used).
        """
        quick = CommandTimeouts(ack_s=0.5, retries=1)
        for msg_id, rate in rates_hz.items():
            txn = self.command(MavCmd.SET_MESSAGE_INTERVAL, (int(msg_id), 1e6 / rate), timeouts=quick)
            if not txn.succeeded:
                break
        else:
            for msg_id, rate in (optional_hz or {}).items():  # asked, not waited for
                self.link.send("COMMAND_LONG", target_system=self.target_system, target_component=self.target_component,
                               command=int(MavCmd.SET_MESSAGE_INTERVAL), confirmation=0, param1=float(int(msg_id)),
                               param2=1e6 / rate, param3=0.0, param4=0.0, param5=0.0, param6=0.0, param7=0.0)
            return "message_interval"
        for stream, rate in ((MavDataStream.POSITION, 5), (MavDataStream.EXTRA1, 5),
                             (MavDataStream.EXTRA2, 2), (MavDataStream.EXTENDED_STATUS, 1)):
            self.link.send("REQUEST_DATA_STREAM", target_system=self.target_system,
                           target_component=self.target_component, req_stream_id=int(stream),
                           req_message_rate=rate, start_stop=1)
        return "data_stream"

