"""The planner's numba compiler, with its machine-code cache keyed by the compiled modules' sources.

numba re-validates a cached function only against its own file, but the planner's kernels call
each other across modules (tigris -> tree -> coverage, reward, dubins_closed_form). An edit to one
file would leave the callers' cached code stale: it would run the old callee. So every compiled
module takes `njit` from here, and the cache lives in a directory named by a digest of all of
them; any edit starts a fresh cache (compiling takes about 15 s once).

The base directory is $NUMBA_CACHE_DIR when set, else the package's own __pycache__ when it is
writable, else $XDG_CACHE_HOME/tigris-companion (or ~/.cache/tigris-companion).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numba
from numba.core import config

PACKAGE_DIR = Path(__file__).resolve().parent
COMPILED_MODULES = ("belief/coverage.py", "belief/reward.py", "belief/sensor.py", "planning/dubins_closed_form.py",
                    "planning/tree.py", "planning/tigris.py", "jit.py")


def source_digest() -> str:
    """A digest of the compiled modules' sources (16 hex digits)."""
    h = hashlib.sha256()
    for name in COMPILED_MODULES:
        h.update(name.encode())
        h.update((PACKAGE_DIR / name).read_bytes())
    return h.hexdigest()[:16]


def _user_cache_base() -> Path:
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        return Path(xdg) / "tigris-companion"
    try:
        return Path.home() / ".cache" / "tigris-companion"
    except RuntimeError:  # no home directory (a bare service account)
        return Path(tempfile.gettempdir()) / "tigris-companion"


def cache_dir() -> Path:
    """Where the compiled kernels of these sources are cached."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        base = Path(env)
    elif os.access(PACKAGE_DIR / "__pycache__", os.W_OK) or os.access(PACKAGE_DIR, os.W_OK):
        base = PACKAGE_DIR / "__pycache__"
    else:
        base = _user_cache_base()
    return base / f"numba-{source_digest()}"


config.CACHE_DIR = str(cache_dir())  # read when each function below is decorated


def njit(fn=None, **options):
    """numba.njit with the keyed cache; `@njit` or `@njit(fastmath=...)`."""
    if fn is None:
        return lambda f: numba.njit(cache=True, **options)(f)
    return numba.njit(cache=True, **options)(fn)
