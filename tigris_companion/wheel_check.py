"""Can the aircraft install the base package from wheels? One wheel per base dependency and platform.

    python -m tigris_companion.wheel_check [--python-version 3.10 3.11 3.12] [--add REQ ...] [--dest DIR]

Companion computers are linux-aarch64 boards with no compiler to spare, so every base
dependency (the installed distribution's requirements that no extra guards) must have a
wheel for linux-aarch64, and for linux-x86_64, at its minimum version (`numpy>=1.26` is asked
as `numpy==1.26`). Each is asked of pip's configured index with
`pip download --no-deps --only-binary=:all: --platform ... --python-version ...`, which
builds nothing. `--add` checks more requirements as if they were base dependencies.

Prints one line per requirement, platform and Python, then a verdict. Exit code 0: every one
has a wheel; 1: some have none (named); 2: no package index answered (pip could not connect,
so nothing was checked; the test suite skips with that line as its reason).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from importlib.metadata import requires
from pathlib import Path

from packaging.requirements import Requirement

DISTRIBUTION = "tigris-companion"
PLATFORMS = {  # the manylinux tags pip accepts for each: glibc 2.17 (manylinux2014) and 2.28
    "linux-aarch64": ("manylinux2014_aarch64", "manylinux_2_28_aarch64"),
    "linux-x86_64": ("manylinux2014_x86_64", "manylinux_2_28_x86_64"),
}
PYTHON_VERSIONS = ("3.10", "3.11", "3.12")  # JetPack 6 (Ubuntu 22.04), Raspberry Pi OS 12, Ubuntu 24.04
LOWER_BOUNDS = (">=", "==", "~=", "===")
EXIT_MISSING = 1
EXIT_NO_INDEX = 2
PIP_TIMEOUT_S = 20  # per connection; pip's configured default (180 s here) would stall an offline run
# What pip prints when it could not reach an index (urllib3's retry warning, pip's fetch warning).
_UNREACHABLE = re.compile(r"connection broken by|Could not fetch URL|NewConnectionError|ConnectTimeoutError|"
                          r"Max retries exceeded|Network is unreachable|Temporary failure in name resolution")
_NOT_FOUND = re.compile(r"No matching distribution found for (\S+)")
_SAVED = re.compile(r"^(?:Saved|File was already downloaded) (\S+)", re.MULTILINE)


@dataclass(frozen=True)
class Answer:
    """What the index said about one requirement on one platform and Python."""

    requirement: str  # as asked, e.g. "numpy==1.26"
    platform: str  # a key of PLATFORMS
    python_version: str
    wheel: str | None  # the wheel's file name, when there is one
    reached_index: bool  # False: pip could not reach an index, so "no wheel" means nothing

    @property
    def verdict(self) -> str:
        if self.wheel:
            return self.wheel
        return "NO WHEEL (would build from source)" if self.reached_index else "no index answered"


def base_requirements(distribution: str = DISTRIBUTION) -> list[Requirement]:
    """The distribution's requirements that no extra guards, from its installed metadata."""
    reqs = [Requirement(text) for text in requires(distribution) or []]
    return [r for r in reqs if r.marker is None or r.marker.evaluate({"extra": ""})]


def at_minimum(req: Requirement) -> str:
    """`name==lowest allowed version` (the requirement unchanged when it has no lower bound)."""
    lows = [spec.version for spec in req.specifier if spec.operator in LOWER_BOUNDS]
    return f"{req.name}=={lows[0]}" if lows else f"{req.name}{req.specifier}"


def ask_index(requirements: list[str], platform: str, python_version: str, dest: Path) -> list[Answer]:
    """Ask pip for binary-only downloads of `requirements` on `platform` (never builds).

    One pip process asks for all of them. It stops at the first requirement without a wheel
    and names it; the rest are asked again without it, so that every missing one is named.
    When pip could not reach an index, none of them got an answer.
    """
    platform_args = [arg for tag in PLATFORMS[platform] for arg in ("--platform", tag)]
    cmd = [sys.executable, "-m", "pip", "download", "--no-deps", "--only-binary=:all:", *platform_args,
           "--python-version", python_version, "--dest", str(dest),
           "--timeout", str(PIP_TIMEOUT_S), "--retries", "1", "--disable-pip-version-check", *requirements]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    output = done.stdout + done.stderr
    if done.returncode == 0:
        wheels = [Path(path).name for path in _SAVED.findall(output)]
        if len(wheels) == len(requirements):  # pip reports them in the order asked
            return [Answer(r, platform, python_version, w, True) for r, w in zip(requirements, wheels)]
    if _UNREACHABLE.search(output):  # no answer about any of them
        return [Answer(r, platform, python_version, None, reached_index=False) for r in requirements]
    named = _NOT_FOUND.search(output)
    if named and named.group(1) in requirements:
        rest = [r for r in requirements if r != named.group(1)]
        answers = [Answer(named.group(1), platform, python_version, None, True)]
        answers += ask_index(rest, platform, python_version, dest) if rest else []
        return sorted(answers, key=lambda a: requirements.index(a.requirement))
    if len(requirements) > 1:  # pip failed without naming one: ask each alone
        return [a for r in requirements for a in ask_index([r], platform, python_version, dest)]
    return [Answer(requirements[0], platform, python_version, None, reached_index=True)]


def check(requirements: list[str], python_versions: tuple[str, ...], dest: Path, jobs: int = 3) -> list[Answer]:
    """Ask for every requirement on every platform and Python, `jobs` pip processes at a time."""
    asks = [(requirements, platform, py, dest / platform / py) for platform in PLATFORMS for py in python_versions]
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        return [a for answers in pool.map(lambda ask: ask_index(*ask), asks) for a in answers]


def verdict(answers: list[Answer]) -> tuple[int, str]:
    """Exit code and closing line: no index at all, some wheels missing, or all present."""
    if not any(a.reached_index for a in answers):
        return EXIT_NO_INDEX, "wheel check skipped: no package index answered (pip could not connect)"
    missing = [a for a in answers if not a.wheel]
    if missing:
        names = ", ".join(f"{a.requirement} ({a.platform}, Python {a.python_version}: {a.verdict})" for a in missing)
        return EXIT_MISSING, f"wheel check FAILED: {len(missing)} of {len(answers)} without a wheel: {names}"
    return 0, f"wheel check passed: {len(answers)} wheels, none to build"


def main(argv: list[str] | None = None) -> int:
    """Run the check; print one line per answer and the verdict; return the exit code."""
    parser = argparse.ArgumentParser(prog="python -m tigris_companion.wheel_check", description=__doc__.split("\n")[0])
    parser.add_argument("--python-version", nargs="+", default=list(PYTHON_VERSIONS), metavar="X.Y",
                        help=f"the boards' Pythons (default {' '.join(PYTHON_VERSIONS)})")
    parser.add_argument("--add", nargs="+", default=[], metavar="REQ", help="more requirements to check as base ones")
    parser.add_argument("--dest", type=Path, help="keep the downloaded wheels here (default: a temporary folder)")
    args = parser.parse_args(argv)
    requirements = [at_minimum(r) for r in base_requirements()] + [at_minimum(Requirement(t)) for t in args.add]
    with tempfile.TemporaryDirectory(prefix="wheel-check-") as tmp:
        answers = check(requirements, tuple(args.python_version), args.dest or Path(tmp))
    for a in answers:
        print(f"{a.requirement:24} {a.platform:14} py{a.python_version}  {a.verdict}")
    code, line = verdict(answers)
    print(line)
    return code


if __name__ == "__main__":
    sys.exit(main())
