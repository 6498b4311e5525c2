"""The compiled-code cache is keyed by every compiled module, so an edit to a callee invalidates its callers."""

from __future__ import annotations

import shutil

from tigris_companion import jit


def _package_copy(tmp_path, monkeypatch):
    copy = tmp_path / "pkg"
    for name in jit.COMPILED_MODULES:
        (copy / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(jit.PACKAGE_DIR / name, copy / name)
    monkeypatch.setattr(jit, "PACKAGE_DIR", copy)
    return copy


def test_any_compiled_module_edit_changes_the_cache_directory(tmp_path, monkeypatch):
    copy = _package_copy(tmp_path, monkeypatch)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    before = jit.cache_dir()
    assert before.parent == tmp_path / "cache"
    assert jit.cache_dir() == before  # stable while nothing changes
    seen = {before}
    for name in jit.COMPILED_MODULES:
        with open(copy / name, "a") as f:
            f.write("\n# edited\n")
        seen.add(jit.cache_dir())
    assert len(seen) == len(jit.COMPILED_MODULES) + 1


def test_an_unwritable_cache_falls_back_to_the_next_place(tmp_path, monkeypatch):
    """As under the systemd unit without its CacheDirectory: a read-only install and no home."""
    copy = _package_copy(tmp_path, monkeypatch)
    blocked = tmp_path / "not-a-dir"
    blocked.write_text("")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(blocked))
    assert jit.cache_dir().parent == copy / "__pycache__"
    shutil.rmtree(copy / "__pycache__")
    (copy / "__pycache__").write_text("")  # as if the package directory were read-only
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert jit.cache_dir().parent == tmp_path / "xdg" / "tigris-companion"
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocked))
    monkeypatch.setattr(jit.tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    assert jit.cache_dir().parent == tmp_path / "tmp" / "tigris-companion"


def test_every_module_that_compiles_is_keyed():
    """A module using the jit but missing from COMPILED_MODULES would reopen the stale-cache hole."""
    users = {p.relative_to(jit.PACKAGE_DIR).as_posix() for p in jit.PACKAGE_DIR.rglob("*.py")
             if "from tigris_companion.jit import njit" in p.read_text()}
    assert users and users <= set(jit.COMPILED_MODULES)


def test_nothing_else_compiles_around_the_keyed_cache():
    direct = [p.name for p in jit.PACKAGE_DIR.rglob("*.py") if p.name != "jit.py"
              and any(line.startswith(("import numba", "from numba")) for line in p.read_text().splitlines())]
    assert direct == []
