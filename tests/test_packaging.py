"""Install on the aircraft: the base package without jsbsim, the `[sitl]` extra, data in the wheel.

The aircraft installs the base package only (jsbsim has no linux-aarch64 wheels), so the
onboard commands must run with `import jsbsim` failing, and `sitl`/`demo` must name the extra
instead of raising; an installed wheel must carry the default mission and the airframe; every
base dependency must have wheels for the boards (tigris_companion.wheel_check).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import zipfile
from importlib.metadata import requires
from pathlib import Path

import pytest
from packaging.requirements import Requirement

from tigris_companion import wheel_check
from tigris_companion.errors import ExitCode
from tigris_companion.wheel_check import EXIT_MISSING, EXIT_NO_INDEX, Answer

REPO = Path(__file__).resolve().parents[1]
NO_JSBSIM = "import sys; sys.modules['jsbsim'] = None  # `import jsbsim` now fails, as on the aircraft\n"
RUN_CLI = NO_JSBSIM + "from tigris_companion.cli import main; sys.exit(main(sys.argv[1:]))"
# `COMMAND --help` for each command given, in one interpreter: {command: [exit code, stdout]}
HELP_EACH = NO_JSBSIM + (
    "import contextlib, io, json\n"
    "from tigris_companion.cli import main\n"
    "out = {}\n"
    "for command in sys.argv[1:]:\n"
    "    printed = io.StringIO()\n"
    "    try:\n"
    "        with contextlib.redirect_stdout(printed):\n"
    "            code = main([command, '--help'])\n"
    "    except SystemExit as end:\n"
    "        code = end.code\n"
    "    out[command] = [code, printed.getvalue()]\n"
    "print(json.dumps(out))"
)
ONBOARD_COMMANDS = ("serve", "plan", "mission", "upload", "status")


def _python(code: str, *args: str, cwd: Path = REPO, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600, check=False)


def _checkout_packages() -> set[str]:
    return {".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "tigris_companion").rglob("__init__.py")}


# --- the base package without jsbsim ---------------------------------------------------------

def test_every_module_imports_without_jsbsim():
    """Importing the whole package (the SITL's modules too) never needs jsbsim: only building a
    JSBSimModel does, so no command can fail at import time on the aircraft."""
    code = NO_JSBSIM + (
        "import importlib, pkgutil, tigris_companion\n"
        "names = [m.name for m in pkgutil.walk_packages(tigris_companion.__path__, 'tigris_companion.')]\n"
        "for name in names: importlib.import_module(name)\n"
        "print(len(names))"
    )
    done = _python(code)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout) > 50  # it walked the package, not an empty path


@pytest.mark.slow
def test_plan_and_the_onboard_commands_run_without_jsbsim(tmp_path):
    """`plan` on the embedded default mission writes a plan, and every onboard command parses
    its arguments (--help), with `import jsbsim` failing (the --help of all of them in one
    interpreter: the CLI's parser imports every command's module whichever runs)."""
    out = tmp_path / "plan.json"
    done = _python(RUN_CLI, "plan", "--planning-iterations", "3", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert json.loads(out.read_text())["tree_size"] > 1
    helped = _python(HELP_EACH, *ONBOARD_COMMANDS)
    assert helped.returncode == 0, helped.stderr
    answers = json.loads(helped.stdout)
    assert list(answers) == list(ONBOARD_COMMANDS)
    for command, (code, printed) in answers.items():
        assert code == 0 and f"usage: tigris-companion {command}" in printed, (command, code, printed, helped.stderr)


@pytest.mark.parametrize("command", ["sitl", "demo"])
def test_a_command_whose_extra_is_missing_names_it(command, tmp_path):
    """`sitl` and `demo` without jsbsim: the extra to install, exit code 7, no traceback (and the
    demo starts nothing: no report folder)."""
    done = _python(RUN_CLI, command, *(["--out", str(tmp_path / "demo")] if command == "demo" else []))
    assert done.returncode == ExitCode.MISSING_EXTRA == 7
    assert "Traceback" not in done.stderr
    assert f"tigris-companion {command}: error:" in done.stderr
    assert "pip install 'tigris-companion[sitl]'" in done.stderr and "jsbsim is not installed" in done.stderr
    assert not (tmp_path / "demo").exists()


def test_jsbsim_is_required_only_by_the_sitl_extra():
    """The installed metadata: no base requirement is jsbsim; the [sitl] extra brings it, and
    [test] brings [sitl] (the suite flies the SITL)."""
    base = {r.name.lower() for r in wheel_check.base_requirements()}
    assert "jsbsim" not in base and {"numpy", "pymavlink", "numba", "ompl"} <= base
    extras = [r for r in (requires("tigris-companion") or []) if r.startswith(("jsbsim", "tigris-companion"))]
    assert any(r.startswith("jsbsim") and 'extra == "sitl"' in r for r in extras), extras
    assert any("[cluster,sitl]" in r.replace(" ", "") and 'extra == "test"' in r for r in extras), extras


def test_the_readme_commands_install_the_extras_they_run():
    """Line 1 flies `demo` (needs [sitl]); line 2 runs the suite (needs [test], which has [sitl])."""
    block = re.search(r"```sh\n(.*?)```", (REPO / "README.md").read_text(), re.S).group(1).splitlines()
    assert "'.[sitl]'" in block[0] and block[0].endswith("tigris-companion demo")
    assert "'.[test]'" in block[1] and "pytest" in block[1]


# --- the data in the wheel --------------------------------------------------------------------

@pytest.fixture(scope="module")
def built_wheel(tmp_path_factory) -> Path:
    """A wheel built from a copy of the sources (the checkout gets no build/ folder)."""
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, src / name)
    for name in ("tigris_companion", "mission", "sim"):
        shutil.copytree(REPO / name, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    dist = tmp_path_factory.mktemp("dist")
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
                           "-q", "-w", str(dist), str(src)], capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    (wheel,) = dist.glob("tigris_companion-*.whl")
    return wheel


def test_the_wheel_carries_every_package_the_missions_and_the_airframe(built_wheel):
    """Every package of the checkout is in the wheel (pyproject.toml lists them by hand), and
    mission/*.yaml (with the mountain mission's .tif DEM) and sim/jsbsim_aircraft/**/*.xml are in it byte for byte."""
    with zipfile.ZipFile(built_wheel) as wheel:
        names = set(wheel.namelist())
        packages = {str(Path(n).parent).replace("/", ".") for n in names if n.endswith("/__init__.py")}
        assert _checkout_packages() <= packages, _checkout_packages() - packages
        data = {"mission": "tigris_companion/missions", "sim/jsbsim_aircraft": "tigris_companion/jsbsim_aircraft"}
        files = [(src, f"{dst}/{src.relative_to(REPO / folder).as_posix()}")
                 for folder, dst in data.items() for src in (REPO / folder).rglob("*") if src.suffix in (".yaml", ".xml", ".tif")]
        assert len(files) >= 4
        for src, inside in files:
            assert wheel.read(inside) == src.read_bytes(), inside
        metadata = wheel.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    assert "Provides-Extra: sitl" in metadata
    assert [line for line in metadata.splitlines() if line.startswith("Requires-Dist: jsbsim")] == \
        ['Requires-Dist: jsbsim>=1.2; extra == "sitl"']


def test_an_installed_wheel_finds_the_default_mission_and_the_airframe(built_wheel, tmp_path):
    """Installed (not editable) into a folder first on sys.path, the package reads its default
    mission and JSBSim loads its airframe from inside site-packages, not from the checkout."""
    site = tmp_path / "site"
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "-q",
                           "--target", str(site), str(built_wheel)], capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    code = (
        "import json, tigris_companion\n"
        "from tigris_companion.config import DEFAULT_MISSION, load_mission\n"
        "from tigris_companion.sitl.jsbsim_model import AIRCRAFT_DIR, JSBSimModel\n"
        "JSBSimModel()\n"
        "print(json.dumps([tigris_companion.__file__, str(DEFAULT_MISSION), str(AIRCRAFT_DIR), load_mission().name]))"
    )
    env = {**os.environ, "PYTHONPATH": str(site)}
    ran = _python(code, cwd=tmp_path, env=env)
    assert ran.returncode == 0, ran.stderr
    package, mission, aircraft, name = json.loads(ran.stdout)
    assert Path(package).parent == site / "tigris_companion"
    assert Path(mission) == site / "tigris_companion" / "missions" / "default.yaml"
    assert Path(aircraft) == site / "tigris_companion" / "jsbsim_aircraft"
    assert name  # the mission validated


# --- the wheel check ----------------------------------------------------------------------------

def test_at_minimum_asks_for_the_lowest_allowed_version():
    assert wheel_check.at_minimum(Requirement("numpy>=1.26")) == "numpy==1.26"
    assert wheel_check.at_minimum(Requirement("scipy<2,>=1.11.2")) == "scipy==1.11.2"
    assert wheel_check.at_minimum(Requirement("tqdm")) == "tqdm"


def test_the_verdict_skips_only_when_no_index_answered_anything():
    found = Answer("numpy==1.26", "linux-aarch64", "3.11", "numpy-1.26.0-cp311-...whl", True)
    unreachable = Answer("scipy==1.11.2", "linux-aarch64", "3.11", None, False)
    missing = Answer("jsbsim==1.2", "linux-aarch64", "3.11", None, True)
    assert wheel_check.verdict([unreachable, unreachable])[0] == EXIT_NO_INDEX
    assert wheel_check.verdict([found, unreachable])[0] == EXIT_MISSING  # an index answered: a gap is a failure
    code, line = wheel_check.verdict([found, missing])
    assert code == EXIT_MISSING and "jsbsim==1.2 (linux-aarch64, Python 3.11: NO WHEEL" in line
    assert wheel_check.verdict([found])[0] == 0


def test_the_check_says_no_index_answered_when_pip_cannot_connect(tmp_path):
    """pip pointed at a closed loopback port (no config, no find-links): exit 2 and the reason."""
    with socket.socket() as closed:
        closed.bind(("127.0.0.1", 0))  # bound, never listening: connections are refused
        env = {k: v for k, v in os.environ.items() if not k.startswith("PIP_")}
        env.update(PIP_CONFIG_FILE=os.devnull, PIP_INDEX_URL=f"http://127.0.0.1:{closed.getsockname()[1]}/simple")
        done = subprocess.run([sys.executable, "-m", "tigris_companion.wheel_check", "--python-version", "3.11",
                               "--dest", str(tmp_path)], cwd=tmp_path, env=env, capture_output=True, text=True,
                              timeout=300, check=False)
    assert done.returncode == EXIT_NO_INDEX, done.stdout + done.stderr
    assert done.stdout.splitlines()[-1] == "wheel check skipped: no package index answered (pip could not connect)"


def _wheel_check(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-m", "tigris_companion.wheel_check", "--dest", str(tmp_path), *args],
                          cwd=tmp_path, capture_output=True, text=True, timeout=900, check=False)
    if done.returncode == EXIT_NO_INDEX:
        pytest.skip(done.stdout.splitlines()[-1])  # the only skip: no index answered (printed by -ra)
    return done


@pytest.mark.slow
def test_every_base_dependency_has_wheels_for_the_boards(tmp_path):
    """linux-aarch64 and linux-x86_64, Python 3.10-3.12, each base dependency at its minimum."""
    done = _wheel_check(tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.splitlines()[-1].startswith("wheel check passed")
    assert "linux-aarch64  py3.11  numpy-1.26.0-cp311-cp311-" in done.stdout


@pytest.mark.slow
def test_the_wheel_check_fails_for_a_dependency_without_aarch64_wheels(tmp_path):
    """jsbsim (the [sitl] extra) as if it were a base dependency: the check fails and names it."""
    done = _wheel_check(tmp_path, "--python-version", "3.11", "--add", "jsbsim>=1.2")
    assert done.returncode == EXIT_MISSING, done.stdout + done.stderr
    verdict = done.stdout.splitlines()[-1]
    assert verdict.startswith("wheel check FAILED: 1 of ") and "jsbsim==1.2 (linux-aarch64, Python 3.11" in verdict


# --- the start-up bench's /proc readers (docs/deployment.md's memory figures) -------------------

def test_the_startup_bench_sums_a_process_and_its_children():
    """`_tree` finds a child process, `_status_kb` reads its VmRSS, and a finished one reads 0."""
    from tigris_companion.bench.startup_bench import _status_kb, _tree

    child = subprocess.Popen([sys.executable, "-c", "import sys; print('up', flush=True); sys.stdin.read()"],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        assert child.stdout.readline() == b"up\n"  # the interpreter runs (right after fork its RSS is a few kB)
        assert {os.getpid(), child.pid} <= set(_tree(os.getpid()))
        assert _status_kb(child.pid, "VmRSS") > 1000  # a Python interpreter: several MB
    finally:
        child.communicate(b"")
    assert _status_kb(child.pid, "VmRSS") == 0
