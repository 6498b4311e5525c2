"""The suite's shape: every folder of tests is a package, and no test module edits sys.path.

Helpers are imported as ``tests.<folder>.<module>`` or from ``tigris_companion.testing``. A folder
of test modules without ``__init__.py`` is imported by bare module names (pytest's default
"prepend" mode puts the folder itself on sys.path), so two modules of one name in two folders
collide and helpers in other folders are reachable only by editing sys.path.
"""

from __future__ import annotations

import re
from pathlib import Path

TESTS = Path(__file__).resolve().parent


def _up_to_tests(folder: Path):
    """``folder`` and each folder above it, up to and with tests/."""
    while folder != TESTS.parent:
        yield folder
        folder = folder.parent


def test_every_folder_of_test_modules_is_a_package():
    folders = {p.parent for p in TESTS.rglob("test_*.py")}
    missing = sorted({d.relative_to(TESTS.parent).as_posix() for f in folders for d in _up_to_tests(f)
                      if not (d / "__init__.py").exists()})
    assert not missing, f"add an __init__.py to {missing}"


def test_no_test_source_edits_sys_path():
    edits = re.compile(r"sys\.path\.(insert|append|extend)\(|sys\.path\s*=")
    offenders = sorted(p.relative_to(TESTS.parent).as_posix() for p in TESTS.rglob("*.py") if edits.search(p.read_text()))
    assert not offenders, f"import helpers as tests.<folder>.<module> instead: {offenders}"
