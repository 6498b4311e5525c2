"""Peak resident memory of this process, per trial.

`ru_maxrss` only ever grows, and a spawned child starts with its parent's mark, so it cannot say
what one trial used. On Linux (4.0 and later) writing 5 to /proc/self/clear_refs restarts the
high-water mark (VmHWM) at the current resident size; elsewhere the figures fall back to
`ru_maxrss`, the process's peak so far.
"""

from __future__ import annotations

import resource
import sys
from pathlib import Path

CLEAR_REFS = Path("/proc/self/clear_refs")
STATUS = Path("/proc/self/status")


def reset_peak() -> bool:
    """Start a new peak window at the current resident size; False where the system cannot."""
    try:
        CLEAR_REFS.write_text("5")
    except OSError:
        return False
    return True


def peak_mb() -> float:
    """Peak resident set size since the last `reset_peak` (or since start, without one) [MB]."""
    try:
        for line in STATUS.read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024  # kB
    except OSError:
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 1024  # bytes on macOS, KiB on Linux
