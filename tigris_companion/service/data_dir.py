"""The settings' `data_dir`: a directory this user can write, or one it can make (docs/service.md, "Exit codes").

`data_dir_problem(path)` looks without creating anything, so that a bad `data_dir` ends the start
with exit code 3 (a settings-file error systemd does not restart) and leaves nothing behind: not
a regular file, a device (`/dev/null`) or another non-directory; not under `/proc`, `/sys` or
`/dev` (kernel file systems: not storage); a missing directory's nearest existing parent must be
a directory; the directory (or that parent) must be writable by this user. A directory on a
read-only or full file system passes: the run then starts degraded and keeps its records in
memory until the disk takes them (service/run_store.py), since the disk, not the file, is at fault.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

KERNEL_FILE_SYSTEMS = (Path("/proc"), Path("/sys"), Path("/dev"))


def _what(mode: int) -> str:
    for test, name in ((stat.S_ISREG, "a regular file"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a directory"


def _stat(path: Path) -> os.stat_result | None:
    """``path``'s stat, None if it does not exist (or a parent is not a directory); OSError otherwise."""
    try:
        return os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        return None


def _unwritable(directory: Path) -> bool:
    """This user may not make entries in ``directory`` (a read-only file system does not count: see above)."""
    if os.access(directory, os.W_OK | os.X_OK):
        return False
    try:
        return not os.statvfs(directory).f_flag & os.ST_RDONLY
    except OSError:
        return True


def data_dir_problem(path: Path) -> str | None:
    """Why ``path`` cannot be the data directory, or None; creates nothing."""
    try:
        resolved = Path(os.path.abspath(path)).resolve()
        st = _stat(resolved)
        if st is not None and not stat.S_ISDIR(st.st_mode):
            return f"{path} is {_what(st.st_mode)}, not a directory"
        for root in KERNEL_FILE_SYSTEMS:
            if resolved == root or root in resolved.parents:
                return f"{path} is under {root}, a kernel file system, not storage"
        if st is not None:
            if _unwritable(resolved):
                return f"{path} is not writable by this user (uid {os.getuid()})"
            return None
        for parent in resolved.parents:
            pst = _stat(parent)
            if pst is None:
                continue
            if not stat.S_ISDIR(pst.st_mode):
                return f"{path} cannot be created: {parent} is {_what(pst.st_mode)}, not a directory"
            if _unwritable(parent):
                return f"{path} cannot be created: {parent} is not writable by this user (uid {os.getuid()})"
            return None
    except (OSError, RuntimeError) as err:  # a name too long, a loop of symbolic links, no permission to look
        return f"cannot look at {path}: {getattr(err, 'strerror', None) or err}"
    return None
