"""Named errors of the autopilot package; each carries its data and an exit code."""

from __future__ import annotations

from enum import Enum

from tigris_companion.errors import ExitCode, TigrisError


class VehicleMission(Enum):
    """What the vehicle holds after a mission operation, as far as the companion can tell."""

    NEW = "new"  # the new mission, acknowledged (and verified when a download was done)
    OLD = "old"  # the vehicle refused before storing anything: its previous mission
    UNKNOWN = "unknown"  # possibly a mix of old and new items: do not fly it


class LinkError(TigrisError):
    """The connection could not be opened, or the vehicle went silent."""

    exit_code = ExitCode.LINK

    def __init__(self, url: str, reason: str):
        self.url = url
        self.reason = reason
        super().__init__(f"{url}: {reason}")


class SafetyError(TigrisError):
    """The mission would break a configured limit; nothing was sent."""

    exit_code = ExitCode.SAFETY

    def __init__(self, violations: list[str]):
        self.violations = list(violations)
        lines = "\n".join(f"  {v}" for v in self.violations)
        noun = "violation" if len(self.violations) == 1 else "violations"
        super().__init__(f"mission rejected, nothing sent: {len(self.violations)} safety {noun}:\n{lines}")


class MissionTransferError(TigrisError):
    """A mission upload, download, verification or set-current failed.

    ``stage`` is one of ``count``, ``items``, ``ack``, ``download``, ``verify``, ``set_current``;
    ``seq`` the item concerned (or None); ``result`` the MAV_MISSION_RESULT / MAV_RESULT name
    (or None on a timeout); ``vehicle_mission`` what the vehicle now holds.
    """

    exit_code = ExitCode.MISSION

    def __init__(
        self,
        stage: str,
        reason: str,
        *,
        seq: int | None = None,
        result: str | None = None,
        vehicle_mission: VehicleMission = VehicleMission.UNKNOWN,
    ):
        self.stage = stage
        self.reason = reason
        self.seq = seq
        self.result = result
        self.vehicle_mission = vehicle_mission
        parts = [f"mission {stage} failed: {reason}"]
        if seq is not None:
            parts.append(f"seq={seq}")
        if result is not None:
            parts.append(f"result={result}")
        text = ", ".join(parts)
        if vehicle_mission is VehicleMission.UNKNOWN:
            text += ". WARNING: the vehicle may hold a MIX of old and new items; do not fly AUTO until a mission is uploaded and verified"
        elif vehicle_mission is VehicleMission.OLD:
            text += ". The vehicle still holds its previous mission"
        else:
            text += ". The vehicle holds the new mission"
        super().__init__(text)

    def with_vehicle_mission(self, vehicle_mission: VehicleMission, note: str = "") -> MissionTransferError:
        """The same failure with a corrected classification (after a download settled it)."""
        reason = f"{self.reason}; {note}" if note else self.reason
        return MissionTransferError(
            self.stage, reason, seq=self.seq, result=self.result, vehicle_mission=vehicle_mission
        )


class CommandError(TigrisError):
    """A COMMAND_LONG (mode change, set current, stream rates) failed or was not confirmed."""

    exit_code = ExitCode.MISSION

    def __init__(self, command: str, stage: str, reason: str, *, result: str | None = None):
        self.command = command
        self.stage = stage
        self.reason = reason
        self.result = result
        self.verified = None  # a mode change after a verified stretch: its StretchReport (stretch_upload.py)
        extra = f", result={result}" if result else ""
        super().__init__(f"{command} failed at {stage}: {reason}{extra}")
