"""Named errors that carry data, and the one exit-code table.

Errors are raised, never printed; only ``cli.py`` turns them into a message and an exit code.
Every module defines its own error classes as subclasses of ``TigrisError`` and picks an
``exit_code`` from ``ExitCode``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class ExitCode(IntEnum):
    """Process exit codes of every ``tigris-companion`` command."""

    OK = 0
    FAILURE = 1  # the command ran and its job failed (e.g. a benchmark target not met)
    USAGE = 2  # bad command-line arguments (argparse's own code)
    CONFIG = 3  # a mission, settings or plan file is malformed or out of range
    SAFETY = 4  # a mission would violate the configured limits; nothing was sent
    LINK = 5  # the vehicle link failed or the vehicle did not answer
    MISSION = 6  # a MAVLink mission transfer or mode change failed
    MISSING_EXTRA = 7  # the command needs an optional extra that is not installed (e.g. [sitl])
    INTERRUPTED = 130  # Ctrl-C / SIGINT


class TigrisError(Exception):
    """Base of every error a user can cause or must be told about."""

    exit_code: ExitCode = ExitCode.FAILURE


@dataclass(frozen=True)
class InputProblem:
    """One problem in an input file: where it is and what is wrong."""

    path: str  # key path, e.g. "vehicle.airspeed_m_s" or "prior.gaussians[2].sigma_m"
    message: str
    line: int | None = None  # 1-based line in the file, when known

    def __str__(self) -> str:
        where = f"line {self.line}: " if self.line is not None else ""
        return f"{where}{self.path}: {self.message}"


class ConfigError(TigrisError):
    """An input file has one or more problems; all of them are listed."""

    exit_code = ExitCode.CONFIG

    def __init__(self, source: str, problems: list[InputProblem]):
        self.source = source
        self.problems = list(problems)
        lines = "\n".join(f"  {p}" for p in self.problems)
        noun = "problem" if len(self.problems) == 1 else "problems"
        super().__init__(f"{source}: {len(self.problems)} {noun}:\n{lines}")
