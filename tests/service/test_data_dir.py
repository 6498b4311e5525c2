"""A `data_dir` serve cannot keep its runs in ends the start with exit code 3, naming the setting and its line,
and leaves nothing behind (issue 24, section 4: these exited 1, which systemd restarts in a loop)."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tigris_companion.cli import main
from tigris_companion.config import DEFAULT_MISSION
from tigris_companion.errors import ExitCode
from tigris_companion.service import data_dir as data_dir_module
from tigris_companion.service.data_dir import data_dir_problem
from tigris_companion.service.run_store import RunStore, RunStoreError
from tests.service.test_run_store_full_disk import tmpfs

REPO = Path(__file__).resolve().parents[2]


def _settings(tmp_path: Path, data_dir: str) -> Path:
    path = tmp_path / "companion.yaml"
    path.write_text(f"link:\n  url: udpin:127.0.0.1:0\nmission_file: {DEFAULT_MISSION}\n"
                    f"observations:\n  url: udp:127.0.0.1:0\ndata_dir: {data_dir}\n")
    return path  # data_dir is on line 6


def _serve(settings: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tigris_companion.cli", "serve", "--config", str(settings)],
                          capture_output=True, text=True, timeout=120, cwd=settings.parent,
                          env={**os.environ, "PYTHONPATH": str(REPO)})


def _tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.mark.parametrize("name, data_dir, why", [
    ("a regular file", "{tmp}/runs", "{tmp}/runs is a regular file, not a directory"),
    ("/dev/null", "/dev/null", "/dev/null is a character device, not a directory"),
    ("under /proc", "/proc/tigris-companion-test/runs", "is under /proc, a kernel file system, not storage"),
    ("under /sys", "/sys/tigris-companion-test", "is under /sys, a kernel file system, not storage"),
    ("/proc itself", "/proc", "/proc is under /proc"),
    ("a parent that is a file", "{tmp}/runs/more/data", "{tmp}/runs/more/data cannot be created: {tmp}/runs is a "
                                                        "regular file, not a directory"),
    ("relative, under a file", "runs/data", "runs/data cannot be created: {tmp}/runs is a regular file"),
])
def test_serve_refuses_the_data_dir_with_exit_3_and_makes_nothing(tmp_path, name, data_dir, why):
    (tmp_path / "runs").write_text("a file where the runs should go\n")
    settings = _settings(tmp_path, data_dir.format(tmp=tmp_path))
    before = _tree(tmp_path)
    proc = _serve(settings)
    assert proc.returncode == ExitCode.CONFIG, proc.stderr
    assert "Traceback" not in proc.stderr
    assert f"serve: error: {settings}: 1 problem:\n  line 6: data_dir: " in proc.stderr, proc.stderr
    assert why.format(tmp=tmp_path) in proc.stderr, proc.stderr
    assert _tree(tmp_path) == before and (tmp_path / "runs").read_text() == "a file where the runs should go\n"
    assert not Path("/proc/tigris-companion-test").exists() and not Path("/sys/tigris-companion-test").exists()


def test_an_unwritable_data_dir_is_refused_by_name(tmp_path, monkeypatch, capsys):
    """As a user without write permission (the suite runs as root, which may write anywhere: the
    permission check is made to answer as it would for the service's user)."""
    locked = tmp_path / "locked"
    locked.mkdir()
    real = os.access
    monkeypatch.setattr(data_dir_module.os, "access", lambda p, mode: False if Path(p) == locked else real(p, mode))
    for data_dir, why in ((locked, f"{locked} is not writable by this user"),
                          (locked / "runs", f"{locked / 'runs'} cannot be created: {locked} is not writable by this user")):
        settings = _settings(tmp_path, str(data_dir))
        assert main(["serve", "--config", str(settings)]) == ExitCode.CONFIG
        err = capsys.readouterr().err
        assert f"line 6: data_dir: {why} (uid {os.getuid()})" in err, err
    assert list(locked.iterdir()) == []


def test_a_writable_or_creatable_data_dir_passes(tmp_path):
    assert data_dir_problem(tmp_path) is None
    assert data_dir_problem(tmp_path / "new" / "runs") is None
    assert not (tmp_path / "new").exists()  # looking creates nothing


def test_a_read_only_file_system_passes_the_run_starts_degraded(tmp_path):
    """The disk, not the setting, is at fault (an SD card remounted read-only): the run store keeps
    the run in memory (docs/service.md, "A full disk")."""
    with tmpfs(tmp_path / "ro") as mnt:
        subprocess.run(["mount", "-o", "remount,ro", str(mnt)], check=True)
        assert data_dir_problem(mnt) is None and data_dir_problem(mnt / "runs") is None
        store = RunStore.create(mnt / "runs", {"mission": "m"})
        assert store.degraded
        store.close()


def test_a_run_directory_cut_short_is_removed_with_the_dirs_it_made(tmp_path, monkeypatch):
    real = Path.mkdir

    def mkdir(self, *args, **kwargs):
        if self.name == "plans":
            raise OSError(errno.EACCES, os.strerror(errno.EACCES), str(self))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Path, "mkdir", mkdir)
    with pytest.raises(RunStoreError, match="cannot create a run directory: Permission denied"):
        RunStore.create(tmp_path / "a" / "b", {})
    assert list(tmp_path.iterdir()) == []


def test_the_deploy_settings_still_load_where_their_data_dir_is_not(tmp_path):
    """Only serve needs data_dir: `upload --settings` reads the limits of a file made for the aircraft."""
    from tigris_companion.service.settings import load_settings

    settings = load_settings(REPO / "deploy" / "companion.yaml")
    assert settings.data_dir == "/var/lib/tigris-companion"
