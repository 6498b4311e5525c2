"""The service's states, its counters (shared by the supervisor and its parts), and its one failure."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from tigris_companion.errors import ExitCode, TigrisError


class State(str, Enum):
    CONNECTING = "CONNECTING"
    WAITING_FOR_VEHICLE = "WAITING_FOR_VEHICLE"
    PLANNING = "PLANNING"
    UPLOADING = "UPLOADING"
    SEARCHING = "SEARCHING"
    REPLANNING = "REPLANNING"
    FINISHING = "FINISHING"
    DONE = "DONE"


IN_SEARCH = (State.SEARCHING, State.REPLANNING)  # the vehicle flies our mission and may be taken over


@dataclass
class Counters:
    frames_applied: int = 0  # own and the team's
    peer_frames: int = 0  # frames other aircraft took, folded once each (team/ledger.py)
    plan_conflicts: int = 0  # plans refused for crossing another aircraft's (team/separation.py)
    detections: int = 0
    plans: int = 0
    uploads: int = 0  # verified uploads of a new plan
    extensions: int = 0  # verified writes of a plan's next stretch
    passes: int = 0  # confirming passes over a possible sighting (service/look_again.py)
    upload_failures: int = 0
    replans: int = 0
    link_losses: int = 0
    operator_takeovers: int = 0
    plan_failures: int = 0  # plans that raised or had no edge
    safe_mode_switches: int = 0  # end_action mode commanded over an unknown mission in AUTO


class ServiceFailure(TigrisError):
    """An unexpected error inside the running loop (a bug): logged with its traceback, restarted by systemd."""

    exit_code = ExitCode.FAILURE

    def __init__(self, state: str, error: BaseException):
        super().__init__(f"unexpected error in state {state}: {error!r} (traceback in the log); "
                         f"exit {int(ExitCode.FAILURE)} so that systemd restarts the service")
