"""The MAVLink parameter protocol: the companion's reader against the vehicle side's server.

Pure machine against pure machine first (no sockets), then the reader over real UDP against
the test vehicle, which answers with the project's ParamServer.
"""

from __future__ import annotations

import pytest

from tigris_companion.autopilot.limits import default_params, read_limits
from tigris_companion.autopilot.messages import Message, msg
from tigris_companion.autopilot.param_protocol import (
    MAV_PARAM_TYPE_REAL32,
    DictStore,
    ParamReader,
    ParamServer,
    ParamTimeouts,
    param_name,
)
from tigris_companion.testing import vehicle_contract
from tigris_companion.testing.fake_vehicle import FakeVehicle


def _exchange(reader: ParamReader, server: ParamServer, out: list[Message], now_s: float) -> None:
    for request in out:
        for reply in server.handle(request, now_s):
            reader.handle(reply, now_s)


def test_reader_gets_every_named_value_from_the_server():
    server = ParamServer(DictStore({"A": 1.0, "ROLL_LIMIT_DEG": 45.0, "WP_RADIUS": 90.0}))
    reader = ParamReader(["ROLL_LIMIT_DEG", "WP_RADIUS"], target_system=1, target_component=1)
    out = reader.start(0.0)
    assert [m.name for m in out] == ["PARAM_REQUEST_READ"] * 2 and all(m["param_index"] == -1 for m in out)
    _exchange(reader, server, out, 0.0)
    assert reader.done and reader.values == {"ROLL_LIMIT_DEG": 45.0, "WP_RADIUS": 90.0} and reader.missing == []


def test_an_unknown_name_is_asked_again_then_missing():
    """A vehicle stays silent on a name it does not have (ArduPilot GCS_MAVLINK::handle_param_request_read
    returns without a reply when AP_Param::find fails); the reader resends only that name."""
    server = ParamServer(DictStore({"WP_RADIUS": 90.0}))
    reader = ParamReader(["WP_RADIUS", "NOPE"], target_system=1, target_component=1,
                         timeouts=ParamTimeouts(timeout_s=1.0, retries=2))
    _exchange(reader, server, reader.start(0.0), 0.0)
    assert not reader.done and reader.tick(0.5) == []  # not yet due
    resent = reader.tick(1.0)
    assert [param_name(m["param_id"]) for m in resent] == ["NOPE"]
    _exchange(reader, server, resent, 1.0)
    assert len(reader.tick(2.0)) == 1 and not reader.done
    assert reader.tick(3.0) == [] and reader.done
    assert reader.values == {"WP_RADIUS": 90.0} and reader.missing == ["NOPE"] and reader.resends == 2


def test_server_reads_by_index_lists_and_sets():
    server = ParamServer(DictStore({"A": 1.0, "B": 2.0, "C": 3.0}))
    by_index = server.handle(msg("PARAM_REQUEST_READ", param_id="", param_index=1))
    assert [(m["param_id"], m["param_value"], m["param_index"], m["param_count"]) for m in by_index] == [("B", 2.0, 1, 3)]
    assert server.handle(msg("PARAM_REQUEST_READ", param_id="", param_index=7)) == []
    listed = server.handle(msg("PARAM_REQUEST_LIST"))
    assert [m["param_index"] for m in listed] == [0, 1, 2] and {m["param_type"] for m in listed} == {MAV_PARAM_TYPE_REAL32}
    echoed = server.handle(msg("PARAM_SET", param_id=b"C\x00\x00", param_value=9.5, param_type=MAV_PARAM_TYPE_REAL32))
    assert [(m["param_id"], m["param_value"]) for m in echoed] == [("C", 9.5)]
    assert server.store.get("C") == 9.5
    assert server.handle(msg("PARAM_SET", param_id="Z", param_value=1.0, param_type=9)) == []


def test_names_longer_than_the_16_char_field_are_refused():
    with pytest.raises(ValueError, match="1..16"):
        ParamReader(["X" * 17], target_system=1, target_component=1)


@pytest.mark.parametrize("profile", ["ardupilot", "px4"])
def test_read_limits_over_udp_returns_the_vehicles_values(profile):
    params = default_params(profile)
    roll = "ROLL_LIMIT_DEG" if profile == "ardupilot" else "FW_R_LIM"
    params[roll] = 35.0
    with FakeVehicle(profile=profile, params=params) as vehicle:
        session = vehicle_contract.connect(vehicle.url)
        try:
            limits = read_limits(session, profile, ParamTimeouts(timeout_s=0.5, retries=2))
        finally:
            session.link.close()
    assert limits.roll_limit_deg == 35.0 and limits.defaulted == {}
    assert limits.params == params


def test_older_arduplane_names_are_read_when_the_new_ones_do_not_answer():
    """ArduPlane before 4.5: LIM_ROLL_CD [cdeg] and TRIM_ARSPD_CM [cm/s] (ArduPlane/Parameters.cpp,
    ASCALAR(roll_limit_cd, "LIM_ROLL_CD", HEAD_MAX_CENTIDEGREE)); 4.5 renamed them ROLL_LIMIT_DEG
    [deg] and AIRSPEED_CRUISE [m/s]; ALT_HOLD_RTL [cm] became RTL_ALTITUDE [m]. WP_LOITER_RAD is left out:
    it defaults, and is named."""
    old = {"LIM_ROLL_CD": 5000.0, "TRIM_ARSPD_CM": 1800.0, "ARSPD_FBW_MIN": 11.0, "WP_RADIUS": 50.0,
           "NAVL1_PERIOD": 15.0, "ALT_HOLD_RTL": 15000.0}
    with FakeVehicle(profile="ardupilot", params=old) as vehicle:
        session = vehicle_contract.connect(vehicle.url)
        try:
            limits = read_limits(session, "ardupilot", ParamTimeouts(timeout_s=0.3, retries=1))
        finally:
            session.link.close()
    assert limits.roll_limit_deg == pytest.approx(50.0)
    assert limits.values["cruise_airspeed_m_s"] == pytest.approx(18.0) and limits.min_airspeed_m_s == 11.0
    assert limits.rtl_altitude_m == pytest.approx(150.0)  # ALT_HOLD_RTL [cm], RTL_ALTITUDE [m] since 4.5
    assert limits.defaulted == {"loiter_radius_m": "WP_LOITER_RAD"} and limits.loiter_radius_m == 60.0
    assert any("WP_LOITER_RAD" in w for w in limits.warnings())


def test_status_shows_the_limits_and_names_a_parameter_that_did_not_answer(capsys):
    from tigris_companion.cli import main

    params = {**default_params("ardupilot"), "ROLL_LIMIT_DEG": 30.0}
    del params["NAVL1_PERIOD"]
    with FakeVehicle(profile="ardupilot", params=params) as vehicle:
        assert main(["status", "--connect", vehicle.url, "--once", "--gather-s", "0.3"]) == 0
    out = capsys.readouterr().out
    assert "limits    roll 30 deg  cruise 12 m/s  min 9 m/s  waypoint radius 90 m  loiter radius 60 m" in out
    assert "(defaults, no answer: NAVL1_PERIOD)" in out


def test_upload_refuses_a_plan_the_autopilots_roll_limit_cannot_fly(tmp_path, capsys):
    """The plan's 100 m turns at 20 m/s need 1.5 x 20^2 / (g tan 25 deg) = 131 m at a 25 deg roll limit."""
    from tigris_companion.testing.plan_builders import plan_dict, write_plan_and_mission

    from tigris_companion.cli import main
    from tigris_companion.errors import ExitCode

    path = write_plan_and_mission(tmp_path, plan_dict())
    with FakeVehicle(profile="ardupilot", params={**default_params("ardupilot"), "ROLL_LIMIT_DEG": 25.0}) as vehicle:
        assert main(["upload", str(path), "--connect", vehicle.url]) == ExitCode.SAFETY
        assert vehicle.uploads_accepted == 0 and "MISSION_COUNT" not in vehicle.received
    err = capsys.readouterr().err
    assert "turn radius 100 m at 20 m/s" in err and "roll limit is 25 deg" in err and "at least 131 m" in err
    with FakeVehicle(profile="ardupilot") as vehicle:  # the documented 45 deg: flyable
        assert main(["upload", str(path), "--connect", vehicle.url]) == 0
        assert vehicle.uploads_accepted == 1
    assert "limits: turn radius 100 m at 20 m/s within the roll limit 45 deg" in capsys.readouterr().out
