"""The MAVLink parameter protocol as pure state machines, for both ends of the link.

Driven like ``mission_protocol`` (``start``/``handle``/``tick``, ``done``, ``next_deadline_s``;
no sockets, no clock reads; ``now_s`` is a monotonic time [s]).

Companion side:
- ``ParamReader(names, target_system=, target_component=)`` sends PARAM_REQUEST_READ by name
  (``param_index`` -1) for every name, resends the ones still unanswered every ``timeout_s`` up to
  ``retries`` times, and is done when every name answered or the retries are spent. ``values``
  holds the answers, ``missing`` the names that never answered (an autopilot stays silent on
  a name it does not have: ArduPilot's ``GCS_MAVLINK::handle_param_request_read`` finds no
  parameter and sends nothing, as PX4's ``MavlinkParametersManager`` does).

Vehicle side:
- ``ParamServer(store)`` answers PARAM_REQUEST_READ by name (``param_index`` -1) or by index,
  PARAM_REQUEST_LIST with every parameter in index order, and PARAM_SET with the value the
  store kept, each as PARAM_VALUE (``param_count``, ``param_index`` filled in). A store is any
  object with ``names() -> list[str]``, ``get(name) -> float`` and ``set(name, value) -> float``.

Values travel as the float ``param_value`` with ``param_type`` MAV_PARAM_TYPE_REAL32, which is
how both autopilots send the float parameters read here (ArduPilot sends integer parameters
cast to float as well; PX4 would encode INT32 bytewise, which no parameter read here is).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

from tigris_companion.autopilot.messages import Message, msg

PARAM_ID_LEN = 16  # PARAM_VALUE.param_id is char[16], NUL-terminated only when shorter
MAV_PARAM_TYPE_REAL32 = 9
PARAM_MESSAGES = frozenset({"PARAM_REQUEST_READ", "PARAM_REQUEST_LIST", "PARAM_SET"})  # what a ParamServer answers


def param_name(value) -> str:
    """A received ``param_id`` (str or bytes, NUL padded) as a plain name."""
    if isinstance(value, (bytes, bytearray)):
        value = value.decode("ascii", errors="replace")
    return str(value).split("\x00", 1)[0]


def _check_name(name: str) -> str:
    if not 0 < len(name) <= PARAM_ID_LEN or not name.isascii():
        raise ValueError(f"parameter name must be 1..{PARAM_ID_LEN} ASCII characters, got {name!r}")
    return name


@dataclass(frozen=True)
class ParamTimeouts:
    timeout_s: float = 1.0  # wait for the PARAM_VALUE of a request before asking again [s]
    retries: int = 3  # resends of an unanswered name before it counts as missing

    def __post_init__(self) -> None:
        if not (self.timeout_s > 0 and self.retries >= 0):
            raise ValueError(f"bad parameter timeouts {self}")


class ParamReader:
    """Companion side: read named parameters (see the module docstring)."""

    def __init__(self, names: Iterable[str], *, target_system: int, target_component: int,
                 timeouts: ParamTimeouts = ParamTimeouts()):
        self.names = list(dict.fromkeys(_check_name(n) for n in names))
        self.target_system = target_system
        self.target_component = target_component
        self.timeouts = timeouts
        self.values: dict[str, float] = {}
        self.done = not self.names
        self.next_deadline_s = float("inf")
        self.resends = 0
        self._retries_left = timeouts.retries

    @property
    def missing(self) -> list[str]:
        return [n for n in self.names if n not in self.values]

    def _requests(self, names: Sequence[str]) -> list[Message]:
        return [msg("PARAM_REQUEST_READ", target_system=self.target_system, target_component=self.target_component,
                    param_id=n, param_index=-1) for n in names]

    def start(self, now_s: float) -> list[Message]:
        if self.done:
            return []
        self.next_deadline_s = now_s + self.timeouts.timeout_s
        return self._requests(self.names)

    def handle(self, message: Message, now_s: float) -> list[Message]:
        if self.done or message.name != "PARAM_VALUE":
            return []
        name = param_name(message["param_id"])
        if name in self.names:
            self.values[name] = float(message["param_value"])
            if not self.missing:
                self.done = True
                self.next_deadline_s = float("inf")
        return []

    def tick(self, now_s: float) -> list[Message]:
        if self.done or now_s < self.next_deadline_s:
            return []
        if self._retries_left <= 0:
            self.done = True
            self.next_deadline_s = float("inf")
            return []
        self._retries_left -= 1
        missing = self.missing
        self.resends += len(missing)
        self.next_deadline_s = now_s + self.timeouts.timeout_s
        return self._requests(missing)


class ParamStore(Protocol):
    def names(self) -> list[str]: ...
    def get(self, name: str) -> float: ...
    def set(self, name: str, value: float) -> float: ...


class DictStore:
    """A ``ParamStore`` over a dict of name -> value (kept in insertion order)."""

    def __init__(self, values: dict[str, float]):
        self._values = {_check_name(k): float(v) for k, v in values.items()}

    def names(self) -> list[str]:
        return list(self._values)

    def get(self, name: str) -> float:
        return self._values[name]

    def set(self, name: str, value: float) -> float:
        self._values[name] = float(value)
        return self._values[name]


class ParamServer:
    """Vehicle side: answers PARAM_REQUEST_READ / _LIST and PARAM_SET from ``store``."""

    def __init__(self, store: ParamStore):
        self.store = store

    def _value(self, name: str) -> Message:
        names = self.store.names()
        return msg("PARAM_VALUE", param_id=name, param_value=float(self.store.get(name)),
                   param_type=MAV_PARAM_TYPE_REAL32, param_count=len(names), param_index=names.index(name))

    def handle(self, message: Message, now_s: float = 0.0) -> list[Message]:
        """The PARAM_VALUE replies to one received message (none for anything else)."""
        names = self.store.names()
        if message.name == "PARAM_REQUEST_READ":
            index = int(message["param_index"])
            if index >= 0:
                return [self._value(names[index])] if index < len(names) else []
            name = param_name(message["param_id"])
            return [self._value(name)] if name in names else []
        if message.name == "PARAM_REQUEST_LIST":
            return [self._value(n) for n in names]
        if message.name == "PARAM_SET":
            name = param_name(message["param_id"])
            if name not in names:
                return []
            try:
                self.store.set(name, float(message["param_value"]))
            except ValueError:  # refused (out of range, not finite): the answer carries the value still in force
                pass
            return [self._value(name)]
        return []
