"""The MAVLink mission protocol as pure state machines, for both ends of the link.

API (every machine is driven the same way; no sockets, no clock reads)::

    out = machine.start(now_s)          # uploader/downloader only: the opening message(s)
    out = machine.handle(message, now_s)  # feed every received Message; returns messages to send
    out = machine.tick(now_s)           # call at least every few tens of ms; resends, timeouts
    machine.done / machine.error / machine.next_deadline_s

``now_s`` is a monotonic time [s]. Outgoing ``Message`` objects carry their target ids in
``fields``; the link only adds our own sysid/compid. Messages from other peers, or for another
``mission_type``, are ignored by the GCS-side machines (the link filters by peer already).

GCS side:
- ``MissionUploader(items, target_system=, target_component=, dialect=)``: MISSION_COUNT (resent
  while no first request comes), then answers every MISSION_REQUEST_INT and MISSION_REQUEST
  (re-requests and out-of-order requests too) with MISSION_ITEM_INT once the first item was asked
  for (a request for another one before it is an earlier transfer's, left unanswered), and sends
  no item nobody asked for: the vehicle drives the transfer with its own re-requests. It gives up when the
  vehicle has stopped re-requesting: no request for ``retries + 1`` periods of the dialect's
  re-request cadence plus ``item_s``, or ``stall_s`` without a new item requested. INVALID_SEQUENCE
  ACKs are not fatal (they show the vehicle alive); succeeds only on MAV_MISSION_ACCEPTED.
  ``error`` is a ``MissionTransferError``.
- ``MissionDownloader(target_system=, target_component=)``: MISSION_REQUEST_LIST, MISSION_COUNT,
  MISSION_REQUEST_INT per item (re-requests on timeout or out-of-order), MISSION_ACK at the end.
  ``items`` holds the result.

Vehicle side:
- ``MissionReceiver(ReceiverOptions.ardupilot() | .px4() | .mavsdk())`` answers MISSION_COUNT
  (requests items with MISSION_REQUEST_INT or, ArduPilot-style, MISSION_REQUEST), MISSION_ITEM(_INT),
  MISSION_REQUEST_LIST / MISSION_REQUEST(_INT) (downloads, answered in kind), MISSION_CLEAR_ALL,
  MISSION_SET_CURRENT. ``mission`` is the stored mission, each item as the flavour's storage model
  (``Dialect.read_back``) stores and returns it; ``generation`` counts accepted uploads,
  ``current_seq`` the current item. The options come from the flavour's ``Dialect``: home at
  seq 0, what a wrong-seq item does (ACK INVALID_SEQUENCE / ignored / appended), whether items
  overwrite the old mission as they arrive, the re-request cadence and when it gives up.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from tigris_companion.autopilot.dialect import ARDUPILOT, MAVSDK, PX4, Dialect, ItemRefused, WrongSeq
from tigris_companion.autopilot.errors import MissionTransferError, VehicleMission
from tigris_companion.autopilot.mavlink_ids import MavFrame, MavMissionResult, MavMissionType
from tigris_companion.autopilot.messages import Message, MissionItem, msg


@dataclass(frozen=True)
class Timeouts:
    """Timeouts and retry count of the GCS side (defaults from the MAVLink spec).

    Download: an item is re-requested after ``item_s``. Upload: the vehicle drives, so ``item_s``
    is the slack allowed on top of the vehicle's own re-request period for each expected
    (re-)request, and ``retries`` how many of those may pass without one.
    """

    default_s: float = 1.5  # waiting for a reply to COUNT / REQUEST_LIST before resending it [s]
    item_s: float = 0.25  # download: re-request an item; upload: slack per vehicle re-request [s]
    retries: int = 5  # resends (or missed vehicle re-requests) without any answer before giving up
    stall_s: float = 8.0  # upload: give up when no new item was requested for this long [s]
    ahead_s: float = 0.2  # upload to a vehicle that takes the next item unasked: send it after this silence [s]

    def __post_init__(self) -> None:
        if not (self.default_s > 0 and self.item_s > 0 and self.retries >= 0 and self.stall_s > 0
                and self.ahead_s > 0):
            raise ValueError(f"bad mission timeouts {self}")


def _result_name(value: int) -> str:
    try:
        return f"MAV_MISSION_{MavMissionResult(value).name}"
    except ValueError:
        return f"MAV_MISSION_RESULT({value})"


def _mission_type(message: Message) -> int:
    return int(message.get("mission_type", 0) or 0)


class MissionUploader:
    """GCS side of a mission upload (see the module docstring).

    With ``first_seq`` the upload is a partial write (MISSION_WRITE_PARTIAL_LIST of the items'
    seqs ``first_seq`` ... ``first_seq + len(items) - 1``, written in place) instead of MISSION_COUNT;
    the dialect must support it. To a vehicle that takes the next item unasked
    (``Dialect.takes_next_unasked``), a silence of ``timeouts.ahead_s`` after an item is answered
    by that item and the next (never the last, whose request ends the transfer): a lost request or
    item then costs ``ahead_s`` instead of the vehicle's re-request period. ``on_last_item`` is
    called once, as the last item is first asked for and before it is sent: from then on a vehicle
    that switches to a completed upload (PX4) may hold the new mission, ACK heard or not.
    """

    def __init__(
        self,
        items: Sequence[MissionItem],
        *,
        target_system: int,
        target_component: int,
        mission_type: int = MavMissionType.MISSION,
        timeouts: Timeouts = Timeouts(),
        dialect: Dialect = ARDUPILOT,
        first_seq: int | None = None,
        on_last_item: Callable[[], None] | None = None,
    ):
        """``dialect`` gives the vehicle's re-request cadence (default ArduPilot's, the slowest)."""
        if first_seq is not None and not dialect.partial_write:
            raise ValueError(f"{dialect.name} has no partial writes")
        base = 0 if first_seq is None else first_seq
        self.first_seq, self.partial = base, first_seq is not None
        self.items = [item.with_seq(base + i) if item.seq != base + i else item for i, item in enumerate(items)]
        self.last_seq = base + len(self.items) - 1
        self.ahead = dialect.takes_next_unasked
        self.dialect = dialect
        self.request_wait_s = dialect.rerequest_s + timeouts.item_s  # longest expected gap between requests [s]
        self.target_system = target_system
        self.target_component = target_component
        self.mission_type = int(mission_type)
        self.timeouts = timeouts
        self.done = False
        self.error: MissionTransferError | None = None
        self.next_deadline_s = float("inf")
        self.requests_seen = 0
        self.highest_requested = -1
        self.last_requested = -1
        self.resends = 0
        self.invalid_sequence_acks = 0
        self.ahead_sends = 0
        self._retries_left = timeouts.retries
        self._progress_s = 0.0
        self._retry_at_s = float("inf")
        self._ahead_at_s = float("inf")
        self._last_sent = -1
        self.foreign_requests = 0  # requests of an earlier transfer, left unanswered
        self._on_last_item = on_last_item

    @property
    def succeeded(self) -> bool:
        return self.done and self.error is None

    def _count_message(self) -> Message:
        ids = {"target_system": self.target_system, "target_component": self.target_component,
               "mission_type": self.mission_type}
        if self.partial:
            return msg("MISSION_WRITE_PARTIAL_LIST", start_index=self.first_seq, end_index=self.last_seq, **ids)
        return msg("MISSION_COUNT", count=len(self.items), **ids)

    def _item_message(self, seq: int, now_s: float) -> Message:
        self._last_sent = seq
        self._ahead_at_s = now_s + self.timeouts.ahead_s if self.ahead else float("inf")
        return msg("MISSION_ITEM_INT",
                   **self.items[seq - self.first_seq].to_int_fields(self.target_system, self.target_component))

    def _wait(self, retry_at_s: float) -> None:
        self._retry_at_s = retry_at_s
        self.next_deadline_s = min(retry_at_s, self._ahead_at_s)

    def start(self, now_s: float) -> list[Message]:
        self._wait(now_s + self.timeouts.default_s)
        self._progress_s = now_s
        return [self._count_message()]

    def _fail(self, stage: str, reason: str, *, seq=None, result=None) -> list[Message]:
        holds = VehicleMission.OLD if self.requests_seen == 0 and result is not None else VehicleMission.UNKNOWN
        self.error = MissionTransferError(stage, reason, seq=seq, result=result, vehicle_mission=holds)
        self.done = True
        self.next_deadline_s = float("inf")
        return []

    @property
    def stage(self) -> str:
        """Where the transfer is: `count` (no request yet), `items`, or `ack` (the last item asked for)."""
        if self.requests_seen == 0:
            return "count"
        return "ack" if self.highest_requested >= self.last_seq else "items"

    def handle(self, message: Message, now_s: float) -> list[Message]:
        if self.done or _mission_type(message) != self.mission_type:
            return []
        if message.name in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            seq = int(message["seq"])
            if not self.first_seq <= seq <= self.last_seq:
                return []
            if self.requests_seen == 0 and seq != self.first_seq:
                # not this transfer's: a vehicle answers our COUNT by asking for the first item. This is
                # an earlier transfer the vehicle still holds open (PX4: 5 s after the last message of it,
                # mavlink_mission.cpp send(); a COUNT then gets MAV_MISSION_ERROR, handle_mission_count),
                # which our items would complete as a mission of both. Unanswered, it times out there.
                self.foreign_requests += 1
                return []
            self.requests_seen += 1
            # the vehicle is alive and in the transfer; after the last item it only re-requests that
            # one if it was lost, so two silent periods more mean its ACK was: settle by a read-back
            self._retries_left = self.timeouts.retries if seq < self.last_seq else min(self.timeouts.retries, 2)
            if seq > self.highest_requested:
                self.highest_requested = seq
                self._progress_s = now_s
                if seq == self.last_seq and self._on_last_item is not None:
                    self._on_last_item()  # before the item goes out: the vehicle may switch on it
            self.last_requested = seq
            out = [self._item_message(seq, now_s)]
            self._wait(now_s + self.request_wait_s)
            return out
        if message.name == "MISSION_ACK":
            result = int(message["type"])
            if result == MavMissionResult.ACCEPTED:
                if self.highest_requested < self.last_seq:
                    return []  # a stale ACK of an earlier operation: not ours
                self.done = True
                self.next_deadline_s = float("inf")
                return []
            if result == MavMissionResult.INVALID_SEQUENCE:
                # a duplicate of an item it already has: alive, transfer open; its re-request follows
                self.invalid_sequence_acks += 1
                self._retries_left = self.timeouts.retries
                return []
            if result == MavMissionResult.OPERATION_CANCELLED and self.requests_seen == 0:
                # the end of an earlier transfer ArduPilot gave up on (MissionItemProtocol.cpp update():
                # OPERATION_CANCELLED upload_timeout_ms after its last item): not ours; COUNT is resent
                return []
            stage = self.stage
            if self.partial and stage == "count" and result == MavMissionResult.DENIED:
                # ArduPilot still receives an earlier, cut transfer (newer handle_mission_write_partial_list:
                # `if (receiving) ... DENIED`) until its upload_timeout_ms: the request is resent on the timer
                return []
            seq = None if stage == "count" else self.last_requested
            return self._fail(stage, "the vehicle ended the upload", seq=seq, result=_result_name(result))
        return []

    def _ahead(self, now_s: float) -> list[Message]:
        """The last item sent and the next, unasked (the vehicle stores whichever it waits for)."""
        self.ahead_sends += 1
        repeat = self._item_message(self._last_sent, now_s)
        out = [repeat, self._item_message(self._last_sent + 1, now_s)]
        self._wait(self._retry_at_s)
        return out

    def tick(self, now_s: float) -> list[Message]:
        if self.done or now_s < self.next_deadline_s:
            return []
        stage = self.stage
        if now_s < self._retry_at_s:  # the ahead timer
            if stage == "items" and self.first_seq <= self._last_sent < self.last_seq - 1:
                return self._ahead(now_s)
            self._ahead_at_s = float("inf")
            self._wait(self._retry_at_s)
            return []
        if stage == "items" and now_s - self._progress_s > self.timeouts.stall_s:
            return self._fail(stage, f"timeout: no new item requested for {self.timeouts.stall_s:g} s",
                              seq=self.last_requested)
        if self._retries_left <= 0:
            seq = None if stage == "count" else self.last_requested
            if stage == "count":
                return self._fail(stage, f"timeout: no MISSION_REQUEST after MISSION_COUNT "
                                         f"({self.timeouts.retries} resends)")
            what = "the vehicle stopped requesting items" if stage == "items" else "no MISSION_ACK after the last item"
            patience = self.timeouts.retries if stage == "items" else min(self.timeouts.retries, 2)
            silent_s = (patience + 1) * self.request_wait_s
            return self._fail(stage, f"timeout: {what} (no request for {silent_s:.2f} s, "
                                     f"{self.dialect.name} re-requests every {self.dialect.rerequest_s:g} s)", seq=seq)
        self._retries_left -= 1
        if stage == "count":
            self.resends += 1
            self._wait(now_s + self.timeouts.default_s)
            return [self._count_message()]
        self._wait(now_s + self.request_wait_s)
        if not self.dialect.unsolicited_resends:
            return []  # the vehicle asks again on its own; an item nobody asked for can corrupt it
        self.resends += 1
        out = [self._item_message(self.last_requested, now_s)]
        self._wait(self._retry_at_s)
        return out


class MissionDownloader:
    """GCS side of a mission download (see the module docstring)."""

    def __init__(
        self,
        *,
        target_system: int,
        target_component: int,
        mission_type: int = MavMissionType.MISSION,
        timeouts: Timeouts = Timeouts(),
    ):
        self.target_system = target_system
        self.target_component = target_component
        self.mission_type = int(mission_type)
        self.timeouts = timeouts
        self.count: int | None = None
        self.items: list[MissionItem] = []
        self.done = False
        self.error: MissionTransferError | None = None
        self.next_deadline_s = float("inf")
        self.resends = 0
        self.out_of_order = 0
        self._retries_left = timeouts.retries

    @property
    def succeeded(self) -> bool:
        return self.done and self.error is None

    def _ids(self) -> dict[str, int]:
        return {"target_system": self.target_system, "target_component": self.target_component}

    def _list_request(self) -> Message:
        return msg("MISSION_REQUEST_LIST", **self._ids(), mission_type=self.mission_type)

    def _item_request(self) -> Message:
        return msg("MISSION_REQUEST_INT", **self._ids(), seq=len(self.items), mission_type=self.mission_type)

    def start(self, now_s: float) -> list[Message]:
        self.next_deadline_s = now_s + self.timeouts.default_s
        return [self._list_request()]

    def _finish(self) -> list[Message]:
        self.done = True
        self.next_deadline_s = float("inf")
        return [msg("MISSION_ACK", **self._ids(), type=int(MavMissionResult.ACCEPTED), mission_type=self.mission_type)]

    def _fail(self, reason: str, *, seq=None, result=None) -> list[Message]:
        self.error = MissionTransferError("download", reason, seq=seq, result=result)
        self.done = True
        self.next_deadline_s = float("inf")
        return []

    def handle(self, message: Message, now_s: float) -> list[Message]:
        if self.done or _mission_type(message) != self.mission_type:
            return []
        if message.name == "MISSION_COUNT":
            if self.count is not None:
                return []  # a duplicate answer to a resent REQUEST_LIST
            self.count = int(message["count"])
            self._retries_left = self.timeouts.retries
            if self.count == 0:
                return self._finish()
            self.next_deadline_s = now_s + self.timeouts.item_s
            return [self._item_request()]
        if message.name in ("MISSION_ITEM_INT", "MISSION_ITEM") and self.count is not None:
            seq = int(message["seq"])
            if seq != len(self.items):
                self.out_of_order += 1
                if seq > len(self.items):  # we missed one: ask again for the expected item
                    self.next_deadline_s = now_s + self.timeouts.item_s
                    return [self._item_request()]
                return []
            self.items.append(MissionItem.from_message(message))
            self._retries_left = self.timeouts.retries
            if len(self.items) == self.count:
                return self._finish()
            self.next_deadline_s = now_s + self.timeouts.item_s
            return [self._item_request()]
        if message.name == "MISSION_ACK":
            result = int(message["type"])
            if result == MavMissionResult.ACCEPTED:
                return []
            seq = len(self.items) if self.count is not None else None
            return self._fail("the vehicle refused the download", seq=seq, result=_result_name(result))
        return []

    def tick(self, now_s: float) -> list[Message]:
        if self.done or now_s < self.next_deadline_s:
            return []
        if self._retries_left <= 0:
            if self.count is None:
                return self._fail(f"timeout: no MISSION_COUNT ({self.timeouts.retries} resends)")
            return self._fail(f"timeout: item not received ({self.timeouts.retries} resends)", seq=len(self.items))
        self._retries_left -= 1
        self.resends += 1
        if self.count is None:
            self.next_deadline_s = now_s + self.timeouts.default_s
            return [self._list_request()]
        self.next_deadline_s = now_s + self.timeouts.item_s
        return [self._item_request()]


class MissionReader:
    """GCS side: read the items ``seqs`` with MISSION_REQUEST_INT, without a download transfer.

    For a vehicle that answers any seq outside a download (``Dialect.reads_any_item``): the
    check of a partial write reads back only what it wrote. Up to ``window`` requests are out
    at once; each is asked again after ``timeouts.item_s``, up to ``timeouts.retries`` times in a
    row without any item arriving (the vehicle alive, as the downloader counts).
    ``items`` holds the result in the order of ``seqs``.
    """

    def __init__(self, seqs: Sequence[int], *, target_system: int, target_component: int,
                 timeouts: Timeouts = Timeouts(), window: int = 4):
        self.seqs = list(seqs)
        self.target_system, self.target_component, self.timeouts, self.window = (
            target_system, target_component, timeouts, window)
        self.got: dict[int, MissionItem] = {}
        self.done = not self.seqs
        self.error: MissionTransferError | None = None
        self.next_deadline_s = float("inf")
        self.resends = 0
        self._asked: dict[int, tuple[float, int]] = {}  # seq -> (asked at [s], retries left)

    @property
    def items(self) -> list[MissionItem]:
        return [self.got[s] for s in self.seqs if s in self.got]

    def _ask(self, now_s: float) -> list[Message]:
        out = []
        for seq in self.seqs:
            if len(self._asked) >= self.window:
                break
            if seq not in self.got and seq not in self._asked:
                self._asked[seq] = (now_s, self.timeouts.retries)
                out.append(self._request(seq))
        self._deadline()
        return out

    def _request(self, seq: int) -> Message:
        return msg("MISSION_REQUEST_INT", target_system=self.target_system, target_component=self.target_component,
                   seq=seq, mission_type=int(MavMissionType.MISSION))

    def _deadline(self) -> None:
        self.next_deadline_s = min((t + self.timeouts.item_s for t, _ in self._asked.values()), default=float("inf"))

    def start(self, now_s: float) -> list[Message]:
        return self._ask(now_s)

    def handle(self, message: Message, now_s: float) -> list[Message]:
        if self.done or _mission_type(message) != MavMissionType.MISSION:
            return []
        if message.name == "MISSION_ITEM_INT" and int(message["seq"]) in self._asked:
            seq = int(message["seq"])
            del self._asked[seq]
            self.got[seq] = MissionItem.from_message(message)
            self._asked = {s: (t, self.timeouts.retries) for s, (t, _) in self._asked.items()}
            if len(self.got) == len(self.seqs):
                self.done, self.next_deadline_s = True, float("inf")
                return []
            return self._ask(now_s)
        if message.name == "MISSION_ACK" and int(message["type"]) not in (MavMissionResult.ACCEPTED,
                                                                           MavMissionResult.DENIED) and self._asked:
            # (DENIED: an upload is still being received, handle_mission_request_int: asked again on the timer)
            self.error = MissionTransferError("read", "the vehicle refused to send an item", seq=min(self._asked),
                                              result=_result_name(int(message["type"])))
            self.done, self.next_deadline_s = True, float("inf")
        return []

    def tick(self, now_s: float) -> list[Message]:
        if self.done or now_s < self.next_deadline_s:
            return []
        out = []
        for seq, (asked_s, left) in list(self._asked.items()):
            if now_s < asked_s + self.timeouts.item_s:
                continue
            if left <= 0:
                self.error = MissionTransferError("read", f"timeout: item not received ({self.timeouts.retries} "
                                                  f"resends)", seq=seq)
                self.done, self.next_deadline_s = True, float("inf")
                return []
            self._asked[seq] = (now_s, left - 1)
            self.resends += 1
            out.append(self._request(seq))
        self._deadline()
        return out


@dataclass(frozen=True)
class ReceiverOptions:
    """Behaviour of the vehicle side: ``of(flavour)`` takes it from a ``Dialect`` (defaults: PX4)."""

    flavour: Dialect = PX4  # storage model (read_back), home at seq 0, wrong-seq rule, clear-all rule
    request_int: bool = PX4.request_int  # request items with MISSION_REQUEST_INT (False: MISSION_REQUEST)
    max_items: int = 700  # COUNT above this: ACK NO_SPACE
    request_resend_s: float = PX4.rerequest_s  # re-request an item after this silence [s]
    upload_timeout_s: float | None = PX4.upload_timeout_s  # abandon an upload after this silence [s]
    requests_per_item: int | None = PX4.requests_per_item  # ... or after this many requests for one item

    @classmethod
    def of(cls, flavour: Dialect, **overrides) -> ReceiverOptions:
        base = cls(flavour=flavour, request_int=flavour.request_int, request_resend_s=flavour.rerequest_s,
                   upload_timeout_s=flavour.upload_timeout_s, requests_per_item=flavour.requests_per_item)
        return replace(base, **overrides)

    @classmethod
    def ardupilot(cls, **overrides) -> ReceiverOptions:
        """ArduPlane's habits (GCS_MAVLink/MissionItemProtocol.cpp, AP_Mission.cpp)."""
        return cls.of(ARDUPILOT, **overrides)

    @classmethod
    def px4(cls, **overrides) -> ReceiverOptions:
        """PX4's habits (src/modules/mavlink/mavlink_mission.cpp)."""
        return cls.of(PX4, **overrides)

    @classmethod
    def mavsdk(cls, **overrides) -> ReceiverOptions:
        """A vehicle on MAVSDK's MissionRawServer (mavlink_mission_transfer_server.cpp)."""
        return cls.of(MAVSDK, **overrides)

    @property
    def home_at_seq0(self) -> bool:
        return self.flavour.home_at_seq0


class MissionReceiver:
    """Vehicle side of the mission protocol (see the module docstring)."""

    def __init__(
        self,
        options: ReceiverOptions = ReceiverOptions(),
        *,
        mission: Sequence[MissionItem] = (),
        home: MissionItem | None = None,
    ):
        self.options = options
        self.home = home
        self.mission: list[MissionItem] = list(mission)
        self.current_seq = 0
        self.generation = 0
        self.receiving = False
        self.next_deadline_s = float("inf")
        self.invalid_sequence_acks = 0
        self._peer: tuple[int, int] = (0, 0)
        self._expected = 0
        self._count = 0
        self._last = -1  # the last seq of the transfer (count - 1, or a partial write's end_index)
        self._marked_current: int | None = None  # an item received with current=1 (PX4)
        self._requests_for_expected = 0
        self._buffer: list[MissionItem] = []
        self._last_rx_s = 0.0
        self._last_request_s = 0.0

    # -- helpers -------------------------------------------------------------------------
    def set_home(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> None:
        """The home a download returns at seq 0 (ArduPilot habit)."""
        self.home = MissionItem(
            seq=0, command=16, frame=int(MavFrame.GLOBAL), x=round(lat_deg * 1e7), y=round(lon_deg * 1e7), z=alt_amsl_m
        )

    def store_current_seq(self, seq: int) -> bool:
        """Make ``seq`` the stored current item; False if it is not a valid index."""
        if not 0 <= seq < len(self.mission) or (self.options.home_at_seq0 and seq == 0):
            return False
        self.current_seq = seq
        return True

    def mission_current_message(self) -> Message:
        return msg("MISSION_CURRENT", seq=self.current_seq, total=len(self.mission), mission_state=0, mission_mode=0)

    def _ack(self, peer: tuple[int, int], result: MavMissionResult, mission_type: int = 0) -> Message:
        return msg("MISSION_ACK", target_system=peer[0], target_component=peer[1], type=int(result), mission_type=mission_type)

    def _request(self, now_s: float) -> Message:
        self._last_request_s = now_s
        self._requests_for_expected += 1
        name = "MISSION_REQUEST_INT" if self.options.request_int else "MISSION_REQUEST"
        return msg(name, target_system=self._peer[0], target_component=self._peer[1], seq=self._expected, mission_type=0)

    def _request_next(self, now_s: float) -> list[Message]:
        self._requests_for_expected = 0
        out = [self._request(now_s)]
        self._update_deadline()
        return out

    def _update_deadline(self) -> None:
        if self.receiving:
            timeout_s = self.options.upload_timeout_s
            self.next_deadline_s = min(self._last_request_s + self.options.request_resend_s,
                                       float("inf") if timeout_s is None else self._last_rx_s + timeout_s)
        else:
            self.next_deadline_s = float("inf")

    def _stop_receiving(self) -> None:
        self.receiving = False
        self._buffer = []
        self._update_deadline()

    def _complete(self, peer: tuple[int, int]) -> list[Message]:
        flavour = self.options.flavour
        if not flavour.store_incrementally:
            self.mission = list(self._buffer)
        self.generation += 1
        if flavour.current_from_upload:  # PX4: the marked item, else the old index within the new count
            marked = self._marked_current
            self.current_seq = marked if marked is not None else min(self.current_seq, max(len(self.mission) - 1, 0))
        elif self.current_seq >= len(self.mission):
            self.current_seq = 0
        self._stop_receiving()
        return [self._ack(peer, MavMissionResult.ACCEPTED)]

    def _give_up(self) -> None:
        """An abandoned upload: MAVSDK's server keeps what arrived (mission_raw_server_impl.cpp)."""
        if self.options.flavour.keeps_partial_upload:
            self.mission = list(self._buffer)
            self.generation += 1
        self._stop_receiving()

    # -- protocol ------------------------------------------------------------------------
    def handle(self, message: Message, now_s: float) -> list[Message]:
        peer = (message.src_system, message.src_component)
        name = message.name
        if name in ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
                    "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_CLEAR_ALL"):
            mtype = _mission_type(message)
            if name == "MISSION_CLEAR_ALL":
                return self._clear_all(peer, mtype)
            if mtype != MavMissionType.MISSION:
                return [self._ack(peer, MavMissionResult.UNSUPPORTED, mtype)]
        if name == "MISSION_COUNT":
            return self._on_count(peer, int(message["count"]), now_s)
        if name == "MISSION_WRITE_PARTIAL_LIST" and _mission_type(message) == MavMissionType.MISSION:
            return self._on_partial(peer, int(message["start_index"]), int(message["end_index"]), now_s)
        if name in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            return self._item(peer, message, now_s)
        if name == "MISSION_REQUEST_LIST":
            if self.receiving:
                return [self._ack(peer, MavMissionResult.DENIED)]
            return [msg("MISSION_COUNT", target_system=peer[0], target_component=peer[1],
                        count=len(self.mission), mission_type=0)]
        if name in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return self._serve(peer, message)
        if name == "MISSION_SET_CURRENT":
            return [self.mission_current_message()] if self.store_current_seq(int(message["seq"])) else []
        return []

    def _on_count(self, peer: tuple[int, int], count: int, now_s: float) -> list[Message]:
        if self.receiving and peer != self._peer:
            return [self._ack(peer, MavMissionResult.DENIED)]
        if count > self.options.max_items:
            return [self._ack(peer, MavMissionResult.NO_SPACE)]
        self._peer = peer
        self._count = count
        self._expected, self._last, self._marked_current = 0, count - 1, None
        self._buffer = []
        if self.options.flavour.store_incrementally:
            self.mission = self.mission[:count]
        if count == 0:
            self.mission = []
            return self._complete(peer)
        self.receiving = True
        self._last_rx_s = now_s
        return self._request_next(now_s)

    def _on_partial(self, peer: tuple[int, int], start: int, end: int, now_s: float) -> list[Message]:
        """ArduPilot's partial write: items start..end (within the stored count) overwritten in place.

        MissionItemProtocol.cpp handle_mission_write_partial_list: ERROR when start or end lies
        beyond the count or end < start; init_send_requests(start, end); no truncation after.
        PX4 and MAVSDK have no handler: the message is ignored.
        """
        if not self.options.flavour.partial_write:
            return []
        if self.receiving:
            return [self._ack(peer, MavMissionResult.DENIED)]
        if start > len(self.mission) or end > len(self.mission) or end < start:
            return [self._ack(peer, MavMissionResult.ERROR)]
        self._peer, self._count = peer, len(self.mission)
        self._expected, self._last, self._marked_current = start, end, None
        self._buffer = []
        self.receiving = True
        self._last_rx_s = now_s
        return self._request_next(now_s)

    def _item(self, peer: tuple[int, int], message: Message, now_s: float) -> list[Message]:
        if not self.receiving:
            # GCS_Common.cpp handle_mission_item: no upload under way -> MISSION_ACK ERROR (ArduPilot);
            # PX4 and MAVSDK answer nothing
            return [self._ack(peer, MavMissionResult.ERROR)] if self.options.flavour.partial_write else []
        seq = int(message["seq"])
        rule = self.options.flavour.wrong_seq
        if seq != self._expected and rule is not WrongSeq.APPEND:
            if rule is WrongSeq.IGNORE:
                return []
            self.invalid_sequence_acks += 1
            return [self._ack(peer, MavMissionResult.INVALID_SEQUENCE)]
        if peer != self._peer:
            return [self._ack(peer, MavMissionResult.DENIED)]
        try:
            received = MissionItem.from_message(message)
            item = self.options.flavour.read_back(received)
        except ItemRefused as refused:
            self._stop_receiving()
            return [self._ack(peer, refused.result)]
        self._last_rx_s = now_s
        if rule is WrongSeq.APPEND:
            # MAVSDK: every item is appended; done when the one after the last expected arrives
            self._buffer.append(item.with_seq(len(self._buffer)))
            if self._expected + 1 == self._count:
                return self._complete(peer)
            self._expected = seq + 1
            return self._request_next(now_s)
        if self.options.flavour.store_incrementally:
            if seq < len(self.mission):
                self.mission[seq] = item
            else:
                self.mission.append(item)
        else:
            self._buffer.append(item)
        if received.current == 1:
            self._marked_current = seq
        self._expected += 1
        if self._expected > self._last:
            return self._complete(peer)
        return self._request_next(now_s)

    def _stored_item(self, seq: int) -> MissionItem:
        item = self.home if self.options.home_at_seq0 and seq == 0 and self.home is not None else self.mission[seq]
        return replace(item, seq=seq, current=int(seq == self.current_seq))

    def _serve(self, peer: tuple[int, int], message: Message) -> list[Message]:
        if self.receiving:
            return [self._ack(peer, MavMissionResult.DENIED)]
        seq = int(message["seq"])
        if not 0 <= seq < len(self.mission):
            return [self._ack(peer, MavMissionResult.INVALID_SEQUENCE)]
        item = self._stored_item(seq)
        if message.name == "MISSION_REQUEST_INT":
            return [msg("MISSION_ITEM_INT", **item.to_int_fields(peer[0], peer[1]))]
        return [msg("MISSION_ITEM", **item.to_float_fields(peer[0], peer[1]))]

    def _clear_all(self, peer: tuple[int, int], mission_type: int) -> list[Message]:
        if mission_type == MavMissionType.ALL and self.options.flavour.clear_all_type_all_unsupported:
            return [self._ack(peer, MavMissionResult.UNSUPPORTED, mission_type)]
        if mission_type not in (MavMissionType.MISSION, MavMissionType.ALL):
            return [self._ack(peer, MavMissionResult.UNSUPPORTED, mission_type)]
        if self.receiving:
            return [self._ack(peer, MavMissionResult.ERROR, mission_type)]
        self.mission = self.mission[:1] if self.options.home_at_seq0 else []
        self.current_seq = 0
        self.generation += 1
        return [self._ack(peer, MavMissionResult.ACCEPTED, mission_type)]

    def tick(self, now_s: float) -> list[Message]:
        if not self.receiving or now_s < self.next_deadline_s:
            return []
        timeout_s, limit = self.options.upload_timeout_s, self.options.requests_per_item
        if (timeout_s is not None and now_s - self._last_rx_s >= timeout_s) or (
                limit is not None and self._requests_for_expected >= limit):
            peer = self._peer
            self._give_up()
            return [self._ack(peer, MavMissionResult.OPERATION_CANCELLED)] if self.options.flavour.cancel_ack else []
        out = [self._request(now_s)]
        self._update_deadline()
        return out
