"""Who imports whom (docs/sitl.md, "Modules"): the SITL stays outside the product's path."""

from __future__ import annotations

import ast
from pathlib import Path

import tigris_companion

PACKAGE = Path(tigris_companion.__file__).resolve().parent
SITL_IMPORTERS = {"commands/sitl.py", "bench/flight_check.py", "closed_loop/lockstep.py"}  # the SITL command, its flight bench, lock-step


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            found |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
    return found


def test_only_the_sitl_command_its_flight_bench_and_lockstep_import_sitl():
    importers = set()
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel.startswith("sitl/"):
            continue
        if any(name == "tigris_companion.sitl" or name.startswith("tigris_companion.sitl.") for name in _imports(path)):
            importers.add(rel)
    assert importers == SITL_IMPORTERS


def test_nothing_below_the_demo_command_imports_it():
    """service/demo.py is the `demo` command's flight: what lock-step flights, the campaign and the
    service share with it lives below it (service/flight_summary.py, service/sitl_settings.py)."""
    importers = set()
    for folder in ("closed_loop", "service"):
        for path in (PACKAGE / folder).rglob("*.py"):
            rel = path.relative_to(PACKAGE).as_posix()
            if rel != "service/demo.py" and any(n == "tigris_companion.service.demo" for n in _imports(path)):
                importers.add(rel)
    assert importers == set()
