"""Who imports whom: the SITL stays outside the product's path (docs/sitl.md, "Modules"), and the
lower layers (belief/, planning/, feed/, terrain/, autopilot/) never import the ones above them."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import tigris_companion

PACKAGE = Path(tigris_companion.__file__).resolve().parent
SITL_IMPORTERS = {"commands/sitl.py", "bench/flight_check.py", "bench/chord_bench.py", "bench/wind_tracking.py",
                  "closed_loop/lockstep.py", "closed_loop/team_flight.py"}  # the SITL command, its flight benches, lock-step


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            found |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
    return found


def _reaching(folder: str, *names: str) -> set[str]:
    """The modules under ``folder`` that import any of ``names`` (a module, or a package and its modules)."""
    offenders = set()
    for path in (PACKAGE / folder).rglob("*.py"):
        if any(found == name or found.startswith(f"{name}.") for found in _imports(path) for name in names):
            offenders.add(path.relative_to(PACKAGE).as_posix())
    return offenders


def test_only_the_sitl_command_its_flight_bench_and_lockstep_import_sitl():
    importers = set()
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel.startswith("sitl/"):
            continue
        if any(name == "tigris_companion.sitl" or name.startswith("tigris_companion.sitl.") for name in _imports(path)):
            importers.add(rel)
    assert importers == SITL_IMPORTERS


def test_the_sitl_imports_nothing_from_the_service():
    """The SITL stands in for the aircraft and its camera: it reaches the service only over MAVLink and
    the observation feed, as a real aircraft does, and takes the feed's format from feed/wire.py."""
    assert _reaching("sitl", "tigris_companion.service") == set()


def test_the_autopilot_imports_neither_the_service_nor_argparse():
    """autopilot/ is the MAVLink layer under the service, the commands and the SITL: it must not reach
    up into the service, and command lines belong in commands/ (e.g. commands/operator_args.py)."""
    assert _reaching("autopilot", "tigris_companion.service", "argparse") == set()


def test_planning_does_not_import_the_autopilot():
    """The planner writes plan.json and the autopilot stage reads it: the writer must not depend on its
    reader. Both take the format's name and version from plan_format.py."""
    assert _reaching("planning", "tigris_companion.autopilot") == set()


@pytest.mark.parametrize("folder", ["belief", "planning", "feed", "terrain", "team"])
def test_the_pure_layers_import_neither_the_service_nor_the_autopilot_nor_the_sitl(folder):
    """belief/, planning/, feed/, terrain/ and team/ sit under the service, the autopilot stage and the SITL, which all
    use them: an import upwards would make a cycle and pull sockets and MAVLink into pure code."""
    assert _reaching(folder, "tigris_companion.service", "tigris_companion.autopilot", "tigris_companion.sitl") == set()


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
