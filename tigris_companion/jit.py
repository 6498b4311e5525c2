"""The planner's numba compiler, with its machine-code cache keyed by the compiled modules' sources.

numba re-validates a cached function only against its own file, but the planner's kernels call
each other across modules (tigris -> tree -> coverage, reward, dubins_closed_form). An edit to one
file would leave the callers' cached code stale: it would run the old callee. So every compiled
module takes `njit` from here, and the cache lives in a directory named by a digest of all of
them; any edit starts a fresh cache (compiling takes about 15 s once).

The base directory is the first writable one of: $NUMBA_CACHE_DIR (the systemd unit sets it to
its CacheDirectory), the package's own __pycache__, $XDG_CACHE_HOME/tigris-companion (or
~/.cache/tigris-companion), the temporary directory. With none writable nothing is cached and
every process compiles again.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numba
from numba.core import config

PACKAGE_DIR = Path(__file__).resolve().parent
COMPILED_MODULES = ("belief/coverage.py", "belief/relief.py", "belief/reward.py", "belief/sensor.py", "planning/dubins_closed_form.py", "planning/trochoid.py",
                    "planning/tree.py", "planning/tigris.py", "jit.py")


def source_digest() -> str:
    """A digest of the compiled modules' sources (16 hex digits)."""
    h = hashlib.sha256()
    for name in COMPILED_MODULES:
        h.update(name.encode())
        h.update((PACKAGE_DIR / name).read_bytes())
    return h.hexdigest()[:16]


def _user_cache_base() -> Path | None:
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        return Path(xdg) / "tigris-companion"
    try:
        return Path.home() / ".cache" / "tigris-companion"
    except RuntimeError:  # no home directory (a bare service account)
        return None


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            return True
    except OSError:
        return False


def cache_dir() -> Path | None:
    """Where the compiled kernels of these sources are cached (created), or None when nowhere is writable."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    bases = [Path(env) if env else None, PACKAGE_DIR / "__pycache__", _user_cache_base(),
             Path(tempfile.gettempdir()) / "tigris-companion"]
    name = f"numba-{source_digest()}"
    return next((base / name for base in bases if base is not None and _writable(base / name)), None)


CACHE_DIR = cache_dir()
if CACHE_DIR is not None:
    config.CACHE_DIR = str(CACHE_DIR)  # read when each function below is decorated


def njit(fn=None, **options):
    """numba.njit with the keyed cache (when there is one); `@njit` or `@njit(fastmath=...)`."""
    if fn is None:
        return lambda f: numba.njit(cache=CACHE_DIR is not None, **options)(f)
    return numba.njit(cache=CACHE_DIR is not None, **options)(fn)
