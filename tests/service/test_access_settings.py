"""The settings keys for who the service hears (issue 15): key files, allowlists, and the SITL camera's tag."""

from __future__ import annotations

import os
import socket
import textwrap
from pathlib import Path

import pytest

from tigris_companion.access import AccessError, AddressRule, parse_address_rule, read_key_file
from tigris_companion.errors import ConfigError, ExitCode
from tigris_companion.feed.wire import DropReason, open_datagram, parse_frame
from tigris_companion.service.settings import parse_settings
from tigris_companion.sitl.runner import SitlSession, SitlSettings

KEY_HEX = "00112233445566778899aabbccddeeff" * 2
BASE = "link:\n  url: udpin:127.0.0.1:14551\nmission_file: m.yaml\ndata_dir: runs\n"


def key_file(tmp_path: Path, text: str = KEY_HEX, mode: int = 0o600, name: str = "feed.key") -> Path:
    path = tmp_path / name
    path.write_text(text)
    os.chmod(path, mode)
    return path


def test_a_key_file_holds_64_hex_digits_readable_by_the_service_only(tmp_path):
    assert read_key_file(key_file(tmp_path, KEY_HEX + "\n")) == bytes.fromhex(KEY_HEX)
    assert read_key_file(key_file(tmp_path, mode=0o640)) == bytes.fromhex(KEY_HEX)
    for text, mode, match in ((KEY_HEX, 0o644, "readable or writable by every user"),
                              (KEY_HEX[:-2], 0o600, "64 hexadecimal digits"),
                              ("zz" * 32, 0o600, "not hexadecimal"),
                              ("\u00e9" * 32, 0o600, "not hexadecimal"),
                              (KEY_HEX * 100, 0o600, "64 hexadecimal digits")):
        with pytest.raises(AccessError, match=match) as info:
            read_key_file(key_file(tmp_path, text, mode))
        assert info.value.exit_code == ExitCode.CONFIG
    with pytest.raises(AccessError, match="cannot read key file"):
        read_key_file(tmp_path / "missing.key")
    with pytest.raises(AccessError, match="not a regular file"):
        read_key_file(tmp_path)


def test_address_rules():
    assert parse_address_rule("127.0.0.1") == AddressRule("127.0.0.1")
    assert parse_address_rule("10.0.0.5:5600") == AddressRule("10.0.0.5", 5600)
    assert AddressRule("127.0.0.1").matches(("127.0.0.1", 40000))
    assert not AddressRule("127.0.0.1", 5600).matches(("127.0.0.1", 5601))
    for bad in ("localhost", "127.0.0.1:0", "127.0.0.1:70000", "127.0.0.1:x", "::1", "", "1.2.3.4:" + "9" * 5000):
        with pytest.raises(AccessError):
            parse_address_rule(bad)


def test_bad_allow_from_entries_are_named_by_key_path():
    text = BASE.replace("14551\n", "14551\n  allow_from: [127.0.0.1, router]\n") + \
        "observations:\n  allow_from: ['10.0.0.1:99999']\n"
    with pytest.raises(ConfigError) as info:
        parse_settings(text, "s.yaml")
    assert {p.path for p in info.value.problems} == {"link.allow_from[1]", "observations.allow_from[0]"}
    with pytest.raises(ConfigError) as info:
        parse_settings(BASE + "observations:\n  camera_ids: []\n", "s.yaml")
    assert [p.path for p in info.value.problems] == ["observations.camera_ids"]


def test_key_files_are_relative_to_the_settings_file_and_name_their_key(tmp_path):
    (tmp_path / "m.yaml").write_text("")
    key_file(tmp_path)
    key_file(tmp_path, name="mavlink.key", mode=0o644)
    text = BASE.replace("14551\n", "14551\n  signing_key_file: mavlink.key\n") + textwrap.dedent("""\
        observations:
          key_file: feed.key
          camera_ids: [sitl-forward]
          allow_from: [127.0.0.1]
        """)
    s = parse_settings(text, "s.yaml", base_dir=tmp_path)
    policy = s.observations.policy()
    assert policy.key == bytes.fromhex(KEY_HEX) and policy.camera_ids == {"sitl-forward"}
    assert policy.allow_from == (AddressRule("127.0.0.1"),)
    with pytest.raises(AccessError, match=r"link.signing_key_file: key file .*mavlink.key is readable"):
        s.link.security()


def test_the_sitl_camera_tags_its_frames_with_the_feed_key(default_mission):
    key = bytes.fromhex(KEY_HEX)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as service:
        service.bind(("127.0.0.1", 0))
        service.settimeout(5.0)
        host, port = service.getsockname()
        settings = SitlSettings(mavlink_url="udpin:127.0.0.1:0", observations_url=f"udp:{host}:{port}",
                                observations_key=key, speedup=None, frame_rate_hz=40.0)
        with SitlSession(default_mission, settings) as session:
            while session.frames_sent < 1:
                session.step()
        datagram = service.recv(70_000)
    message = open_datagram(key, datagram)
    assert message == datagram[:-32] and parse_frame(message).camera_id == "sitl-forward"
    assert open_datagram(bytes(32), datagram).reason == DropReason.UNAUTHENTICATED


@pytest.mark.parametrize("name, camera", [("companion.yaml", "forward"), ("companion-sitl.yaml", "sitl-forward")])
def test_the_deploy_examples_turn_the_protections_on(name, camera):
    """The feed's key and allowlists in both; the aircraft's link also pins its sender and signs."""
    from tigris_companion.service.settings import load_settings
    from tigris_companion.sitl.runner import CAMERA_ID

    s = load_settings(Path(__file__).resolve().parents[2] / "deploy" / name)
    o = s.observations
    assert o.key_file is not None and o.camera_ids == [camera] and o.allow_from == ["127.0.0.1"]
    if name == "companion.yaml":
        assert s.link.allow_from == ["127.0.0.1"] and s.link.signing_key_file is not None
    else:
        assert camera == CAMERA_ID and s.link.url.startswith("udpout:")  # udpout hears only its peer


def test_serve_refuses_a_bad_key_file_before_it_creates_a_run_directory(tmp_path, capsys):
    """A key file every user can read is a settings error (exit 3) that leaves nothing behind."""
    from tigris_companion.cli import main
    from tigris_companion.config import DEFAULT_MISSION

    (tmp_path / "m.yaml").write_text(Path(DEFAULT_MISSION).read_text())
    key_file(tmp_path, mode=0o644)
    port = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    port.bind(("127.0.0.1", 0))
    free = port.getsockname()[1]
    port.close()
    text = BASE.replace("14551", str(free)) + f"observations:\n  url: udp:127.0.0.1:{free}\n  key_file: feed.key\n"
    (tmp_path / "s.yaml").write_text(text)
    assert main(["serve", "--config", str(tmp_path / "s.yaml")]) == ExitCode.CONFIG
    assert "observations.key_file" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()
