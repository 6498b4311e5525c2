"""An error names keys, never echoes a file that is not YAML (issue 24, section 4: `mission_file: /etc/shadow`
printed the file's lines back as unknown keys).

The rule (yaml_validation.py): a top level whose keys are not names is refused whole without
quoting it; a nested key that is not a name is shown as "(a key that is not a name)"; custom
tags, alias names and what a YAML syntax error quotes are left out. Checked in the messages and in
the stdout/stderr of `tigris-companion serve --config` and `tigris-companion plan`.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tigris_companion.config import DEFAULT_MISSION, parse_mission
from tigris_companion.errors import ConfigError, ExitCode
from tigris_companion.service.settings import parse_settings

REPO = Path(__file__).resolve().parents[1]
SECRET = "Zq9hunter2SECRET"
SHADOW = (f"root:$6$abc{SECRET}def$ghijklmnopqrstuvwxyz0123456789ABCDEFGHIJ:19000:0:99999:7:::\n"
          "daemon:*:19000:0:99999:7:::\n"
          f"bob:$6${SECRET}2$xyzzy/plugh.abcdefghijklmnopqrstuv:19001:0:99999:7:::\n")


def _message(parse, text: str) -> str:
    with pytest.raises(ConfigError) as info:
        parse(text, "f.yaml")
    assert info.value.exit_code == ExitCode.CONFIG
    return str(info.value)


@pytest.mark.parametrize("text", [
    SHADOW,
    f"password: {SECRET}\n",  # a name is shown as an unknown key, its value never
    f"name: x\nvehicle:\n  password: {SECRET}\n",
    f"name: x\n*{SECRET}\n",  # an alias
    f"name: x\nfoo: *{SECRET}\n",
    f"!{SECRET} x: 1\n",  # a custom tag
    f"name: !{SECRET} x\n",
    f'name: "abc\\q{SECRET}"\n',  # an unknown escape
    f'"{SECRET} x": 1\n',
    f'name: x\nvehicle:\n  "{SECRET} x": 1\n',  # a nested key that is not a name
    f"name: x\nvehicle:\n  {{{SECRET}: 1}}: 2\n",  # a mapping as a key
    f"name: x\n'{SECRET}:': 1\n'{SECRET}:': 2\n",  # duplicated
    f"- {SECRET}\n",
    f"{SECRET}\n",
    f"name: x\n\t{SECRET}: 1\n",  # a tab
])
@pytest.mark.parametrize("parse", [parse_mission, parse_settings], ids=["mission", "settings"])
def test_no_message_quotes_the_file(parse, text):
    message = _message(parse, text)
    assert SECRET not in message, message


def test_a_key_that_is_a_name_is_still_named():
    message = _message(parse_mission, DEFAULT_MISSION.read_text().replace("  budget_m:", "  budget_mm:"))
    assert "vehicle.budget_mm: unknown key" in message and "vehicle.budget_m: Field required" in message


def test_shadow_is_not_a_mission_file():
    message = _message(parse_mission, SHADOW)
    assert message == ("f.yaml: 1 problem:\n  line 1: (top level): a mission file is a mapping of keys (name, origin, "
                       "area, ...); this file's keys are not names, so nothing of it is shown")


def _cli(*args, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tigris_companion.cli", *args], capture_output=True, text=True,
                          timeout=120, cwd=cwd, env={**os.environ, "PYTHONPATH": str(REPO)})


@pytest.fixture
def files(tmp_path):
    shadow = tmp_path / "shadow"
    shadow.write_text(SHADOW)
    shadow.chmod(0o640)
    binary = tmp_path / "binary"
    binary.write_bytes(bytes(range(256)) + SECRET.encode() + os.urandom(1024))
    utf8_binary = tmp_path / "utf8-binary"  # valid UTF-8 with control characters
    utf8_binary.write_text(f"\x01\x02{SECRET}\x7f\n")
    return {"shadow": shadow, "binary": binary, "utf8-binary": utf8_binary}


@pytest.mark.parametrize("which", ["shadow", "binary", "utf8-binary"])
def test_plan_and_serve_print_nothing_of_the_file(tmp_path, files, which):
    bad = files[which]
    settings = tmp_path / "companion.yaml"
    settings.write_text(f"link:\n  url: udpin:127.0.0.1:0\nmission_file: {bad}\ndata_dir: {tmp_path / 'runs'}\n")
    runs = [_cli("plan", str(bad), "--out", str(tmp_path / "plan.json"), cwd=tmp_path),
            _cli("serve", "--config", str(bad), cwd=tmp_path),  # the file as the settings
            _cli("serve", "--config", str(settings), cwd=tmp_path)]  # the file as the mission
    for proc in runs:
        assert proc.returncode == ExitCode.CONFIG, proc.stderr
        assert "Traceback" not in proc.stderr and str(bad) in proc.stderr
        assert SECRET not in proc.stdout + proc.stderr, proc.stderr
        assert "19000" not in proc.stderr and "$6$" not in proc.stderr
    assert not (tmp_path / "runs").exists() and not (tmp_path / "plan.json").exists()
