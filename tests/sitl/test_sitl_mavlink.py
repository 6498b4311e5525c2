"""The SITL's MAVLink endpoint over real loopback sockets: the project's vehicle contract, and a
plain pymavlink client doing upload, download, set-current and mode changes by hand."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tests.sitl.sitl_fixture import RunningSitl
from tigris_companion.sitl.flight_controller import Mode
from tigris_companion.testing import vehicle_contract

pytestmark = pytest.mark.slow

LAT, LON = 39.7000, -74.6000  # the default mission's origin (home)


@pytest.mark.parametrize("scheme", ["udpin", "tcpin"])
def test_vehicle_contract(scheme):
    with RunningSitl(scheme) as sitl:
        assert vehicle_contract.check_heartbeat(sitl.url) == "ardupilot"
        vehicle_contract.check_all(sitl.url)  # every check the companion's test vehicle passes
        assert sitl.session.aircraft.controller.mode == Mode.AUTO


class Client:
    """A GCS written straight on mavutil (sysid 255), independent of the project's link code."""

    def __init__(self, url: str):
        self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def wait(self, kind: str, timeout_s: float = 5.0, cond=lambda m: True):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            m = self.conn.recv_match(type=kind, blocking=True, timeout=0.2)
            if m is not None and cond(m):
                return m
            if m is None:
                self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        raise AssertionError(f"no {kind} within {timeout_s} s")

    def item(self, seq, command, lat=0.0, lon=0.0, alt=0.0, p1=0.0, p2=0.0, p3=0.0, frame=6):
        return mavlink.MAVLink_mission_item_int_message(
            1, 1, seq, frame, command, 0, 1, p1, p2, p3, 0.0, int(lat * 1e7), int(lon * 1e7), alt, 0)

    def upload(self, items) -> int:
        self.conn.mav.mission_count_send(1, 1, len(items), 0)
        while True:
            m = self.wait(["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"])
            if m.get_type() == "MISSION_ACK":
                return m.type
            self.conn.mav.send(items[m.seq])

    def download(self):
        self.conn.mav.mission_request_list_send(1, 1, 0)
        count = self.wait("MISSION_COUNT").count
        out = []
        for seq in range(count):
            self.conn.mav.mission_request_int_send(1, 1, seq, 0)
            out.append(self.wait("MISSION_ITEM_INT", cond=lambda m, s=seq: m.seq == s))
        self.conn.mav.mission_ack_send(1, 1, 0, 0)
        return out

    def command(self, command, *params):
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, command, 0, *p)
        return self.wait("COMMAND_ACK", cond=lambda m: m.command == command).result


@pytest.fixture
def connect():
    """Open plain pymavlink clients; all are closed after the test."""
    clients = []

    def open_client(url: str) -> Client:
        clients.append(Client(url))
        return clients[-1]

    yield open_client
    for c in clients:
        c.conn.close()


def _square(c: Client):
    d = 0.006  # about 670 m north, 510 m east
    return [
        c.item(0, 16, LAT, LON, 0.0, frame=0),
        c.item(1, 16, LAT + d, LON, 100.0, p2=30.0),
        c.item(2, 178, p2=18.0, frame=2),
        c.item(3, 16, LAT + d, LON + d, 100.0, p2=30.0),
        c.item(4, 17, LAT, LON, 100.0, p3=-150.0),
    ]


@pytest.mark.parametrize("request_int", [False, True])
def test_plain_pymavlink_upload_download_set_current_and_modes(request_int, connect):
    with RunningSitl("udpin", request_int=request_int) as sitl:
        c = connect(sitl.url)
        hb = c.wait("HEARTBEAT", cond=lambda m: m.get_srcSystem() == 1)
        assert (hb.type, hb.autopilot) == (mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)

        items = _square(c)
        c.conn.mav.mission_count_send(1, 1, len(items), 0)
        first = c.wait(["MISSION_REQUEST", "MISSION_REQUEST_INT"])
        assert first.get_type() == ("MISSION_REQUEST_INT" if request_int else "MISSION_REQUEST")
        assert first.seq == 0
        c.conn.mav.send(items[0])
        ack = None
        while ack is None:
            m = c.wait(["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"])
            if m.get_type() == "MISSION_ACK":
                ack = m
            else:
                c.conn.mav.send(items[m.seq])
        assert ack.type == mavlink.MAV_MISSION_ACCEPTED

        back = c.download()
        assert [m.command for m in back] == [16, 16, 178, 16, 17]
        assert back[0].frame == 0 and abs(back[0].z - 20.0) < 0.01, "seq 0 is home, AMSL"
        assert back[1].frame == 3, "ArduPilot returns the non-INT frame number"
        assert (back[3].x, back[3].y, back[4].param3) == (items[3].x, items[3].y, -150.0)

        assert c.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 3) == mavlink.MAV_RESULT_ACCEPTED
        c.wait("MISSION_CURRENT", cond=lambda m: m.seq == 3)
        assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10) == mavlink.MAV_RESULT_ACCEPTED
        c.wait("HEARTBEAT", cond=lambda m: m.custom_mode == 10 and m.get_srcSystem() == 1)
        assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 99) == mavlink.MAV_RESULT_FAILED
        c.conn.mav.mission_set_current_send(1, 1, 1)
        c.wait("MISSION_CURRENT", cond=lambda m: m.seq == 1)
        c.conn.mav.set_mode_send(1, 1, 12)
        c.wait("HEARTBEAT", cond=lambda m: m.custom_mode == 12)
        assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 11) == mavlink.MAV_RESULT_ACCEPTED
        c.wait("HEARTBEAT", cond=lambda m: m.custom_mode == 11)
        assert c.command(42424) == mavlink.MAV_RESULT_UNSUPPORTED, "every COMMAND_LONG gets an ACK"

        c.conn.mav.mission_clear_all_send(1, 1, 0)
        assert c.wait("MISSION_ACK").type == mavlink.MAV_MISSION_ACCEPTED
        c.conn.mav.mission_request_list_send(1, 1, 0)
        assert c.wait("MISSION_COUNT").count == 1, "home stays at seq 0"


def test_auto_flies_the_uploaded_mission_and_reports_reached_items(connect):
    with RunningSitl("udpin", speedup=None) as sitl:
        c = connect(sitl.url)
        c.wait("HEARTBEAT")
        assert c.upload(_square(c)) == mavlink.MAV_MISSION_ACCEPTED
        assert c.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 1) == mavlink.MAV_RESULT_ACCEPTED
        assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10) == mavlink.MAV_RESULT_ACCEPTED
        reached = c.wait("MISSION_ITEM_REACHED", timeout_s=30.0, cond=lambda m: m.seq == 3)
        assert reached.seq == 3
        hud = c.wait("VFR_HUD")
        assert abs(hud.airspeed - 18.0) < 2.0, "DO_CHANGE_SPEED took effect"
        current = c.wait("MISSION_CURRENT", cond=lambda m: m.seq == 4)
        assert current.mission_state == 3 and current.total == 5, "MISSION_STATE_ACTIVE, home included"


def test_message_interval_and_request_message(connect):
    with RunningSitl("udpin", speedup=5.0) as sitl:
        c = connect(sitl.url)
        c.wait("HEARTBEAT")
        assert c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 50_000) == mavlink.MAV_RESULT_ACCEPTED
        first = c.wait("GLOBAL_POSITION_INT")
        last = first
        for _ in range(20):
            last = c.wait("GLOBAL_POSITION_INT")
        per_msg_ms = (last.time_boot_ms - first.time_boot_ms) / 20
        assert 40 <= per_msg_ms <= 60, "20 Hz in simulated time"
        assert c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 242) == mavlink.MAV_RESULT_ACCEPTED
        home = c.wait("HOME_POSITION")
        assert abs(home.latitude / 1e7 - LAT) < 1e-6 and abs(home.altitude / 1000 - 20.0) < 0.01
        t = c.wait("SYSTEM_TIME")
        assert t.time_unix_usec > 1.6e15
        c.conn.mav.request_data_stream_send(1, 1, mavlink.MAV_DATA_STREAM_EXTRA2, 10, 1)  # VFR_HUD at 10 Hz
        first = c.wait("GLOBAL_POSITION_INT")
        huds = 0
        while True:
            m = c.wait(["VFR_HUD", "GLOBAL_POSITION_INT"])
            if m.get_type() == "VFR_HUD":
                huds += 1
            elif m.time_boot_ms >= first.time_boot_ms + 2000:
                break
        assert 15 <= huds <= 25, "about 10 Hz over 2 simulated seconds"


def test_mission_start_enters_auto_at_the_first_item(connect):
    with RunningSitl("udpin", speedup=None) as sitl:
        c = connect(sitl.url)
        c.wait("HEARTBEAT")
        assert c.command(300, 3, 0) == mavlink.MAV_RESULT_FAILED, "no mission yet"
        assert c.upload(_square(c)) == mavlink.MAV_MISSION_ACCEPTED
        assert c.command(300, 3, 0) == mavlink.MAV_RESULT_ACCEPTED
        c.wait("HEARTBEAT", cond=lambda m: m.custom_mode == 10)
        c.wait("MISSION_CURRENT", cond=lambda m: m.seq == 3)


def test_guided_reposition_circles_the_point(connect):
    from tigris_companion.geo import Origin

    origin = Origin(LAT, LON, 20.0)
    lat, lon, _ = origin.to_geodetic(-1500.0, -900.0, 0.0)  # 600 m north of the mission's start
    with RunningSitl("udpin", speedup=None) as sitl:
        c = connect(sitl.url)
        c.wait("HEARTBEAT")
        c.conn.mav.command_int_send(1, 1, 6, mavlink.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0, 0,
                                    int(float(lat) * 1e7), int(float(lon) * 1e7), 110.0)
        assert c.wait("COMMAND_ACK", cond=lambda m: m.command == mavlink.MAV_CMD_DO_REPOSITION).result == 0
        c.wait("HEARTBEAT", cond=lambda m: m.custom_mode == 15)
        first = c.wait("GLOBAL_POSITION_INT")
        pos = c.wait("GLOBAL_POSITION_INT", timeout_s=20.0, cond=lambda m: m.time_boot_ms > first.time_boot_ms + 150_000)
        east, north, _ = origin.to_enu(pos.lat / 1e7, pos.lon / 1e7, pos.alt / 1000)
        radius = float(((east + 1500.0) ** 2 + (north + 900.0) ** 2) ** 0.5)
        expected = sitl.session.aircraft.controller.loiter_radius_m()
        assert abs(radius - expected) < 0.1 * expected
        assert abs(pos.relative_alt / 1000 - 110.0) < 5.0


def test_reupload_in_auto_finishes_the_current_leg_until_set_current(connect):
    """ArduPlane: a mission uploaded while flying AUTO does not retarget the leg in progress."""
    from tigris_companion.geo import Origin

    origin = Origin(LAT, LON, 20.0)

    def ll(east, north):
        lat, lon, _ = origin.to_geodetic(east, north, 0.0)
        return float(lat), float(lon)

    def east_north(m):
        e, n, _ = origin.to_enu(m.lat / 1e7, m.lon / 1e7, m.alt / 1000)
        return float(e), float(n)

    with RunningSitl("udpin", speedup=50.0) as sitl:
        c = connect(sitl.url)
        c.wait("HEARTBEAT")
        home = c.item(0, 16, LAT, LON, 0.0, frame=0)
        far_north = c.item(1, 16, *ll(-1500.0, 6000.0), 120.0)  # 7.5 km: the leg outlasts the test
        assert c.upload([home, far_north]) == mavlink.MAV_MISSION_ACCEPTED
        assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10) == mavlink.MAV_RESULT_ACCEPTED
        e0, n0 = east_north(c.wait("GLOBAL_POSITION_INT"))
        far_east = c.item(1, 16, *ll(1500.0, n0), 120.0)
        assert c.upload([home, far_east]) == mavlink.MAV_MISSION_ACCEPTED
        start = c.wait("GLOBAL_POSITION_INT")
        later = c.wait("GLOBAL_POSITION_INT", timeout_s=10.0, cond=lambda m: m.time_boot_ms > start.time_boot_ms + 40_000)
        (e1, n1), (e2, n2) = east_north(start), east_north(later)
        assert n2 - n1 > 500.0 and abs(e2 - e1) < 100.0, "still on the old leg north"
        assert c.command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 1) == mavlink.MAV_RESULT_ACCEPTED
        again = c.wait("GLOBAL_POSITION_INT")
        after = c.wait("GLOBAL_POSITION_INT", timeout_s=10.0, cond=lambda m: m.time_boot_ms > again.time_boot_ms + 60_000)
        assert east_north(after)[0] - east_north(again)[0] > 500.0, "now on the new item, east"


def test_upload_of_a_tigris_plan_through_a_lossy_link():
    """The companion's own uploader, through a proxy dropping 10 % of datagrams each way and
    inserting garbage bytes, uploads the first 30 items of a recorded TIGRIS plan (see
    test_sitl_plan_flight.py), verifies them by download, sets item 1 current and AUTO.

    ArduPilot re-requests a lost item only after 1 s of silence, so the uploader's item
    timeout x retries must span more than one re-request: the spec's 0.25 s x 5 gives up after
    1.5 s, and fails whenever a request and its first re-request are both lost (about 1 % of
    items at 10 % loss each way). Here 0.5 s x 8 covers three re-requests."""
    import json

    from tigris_companion.testing.loopback import LossyUdpProxy
    from tigris_companion.autopilot.messages import MissionItem
    from tigris_companion.autopilot.mission_protocol import Timeouts
    from tigris_companion.autopilot.mission_upload import UploadConfig, upload_mission

    data = json.loads((Path(__file__).parent / "data" / "default_tigris_plan.json").read_text())
    items = [MissionItem(seq=s, command=c, frame=f, param1=p1, param2=p2, param3=p3, x=x, y=y, z=z)
             for s, c, f, p1, p2, p3, x, y, z in data["items"][:30]]
    with RunningSitl("udpin", speedup=5.0) as sitl:
        host, port = sitl.session.link.local_address
        with LossyUdpProxy(("127.0.0.1", port), loss=0.1, seed=3, garbage_every=7) as proxy:
            session = vehicle_contract.connect(proxy.url)
            try:
                config = UploadConfig(timeouts=Timeouts(default_s=1.5, item_s=0.5, retries=8),
                                      set_current=1, set_auto=True, timeout_s=90.0)
                report = upload_mission(session, items, kind="ardupilot", config=config)
            finally:
                session.link.close()
            assert proxy.dropped > 0
        assert report.verified and report.current_seq == 1
        assert sitl.session.aircraft.controller.mode == Mode.AUTO
        assert len(sitl.session.aircraft.controller.mission) == 30


def test_plain_client_square_is_flown_on_the_lines(connect):
    """Issue 11's new-user check over MAVLink: home placeholder, four NAV_WAYPOINT corners 600 m
    apart with a 30 m acceptance radius at 100 m, LOITER_UNLIM, AUTO from LOITER at the start.
    Every corner is reported reached, and the legs between corners are flown within 12 m RMS
    over their middle 60 % (an ArduPlane 4.7 SITL: 8-12 m; before the ArduPlane rules: 34 m)."""
    import numpy as np

    from tigris_companion.bench.flight_check import MIDDLE
    from tigris_companion.config import load_mission

    mission = load_mission()
    origin, s = mission.origin.geo(), mission.vehicle.start
    corners = [(s.north_m + 600.0, s.east_m), (s.north_m + 600.0, s.east_m + 600.0),
               (s.north_m, s.east_m + 600.0), (s.north_m, s.east_m)]
    with RunningSitl("udpin", speedup=None) as sitl:
        c = connect(sitl.url)
        c.wait("HEARTBEAT")
        geo = [origin.to_geodetic(e, n, 0.0)[:2] for n, e in corners + [(s.north_m + 300.0, s.east_m + 300.0)]]
        items = [c.item(0, 16, LAT, LON, 0.0, frame=0)]
        items += [c.item(k, 16, float(lat), float(lon), 100.0, p2=30.0) for k, (lat, lon) in enumerate(geo[:4], 1)]
        items.append(c.item(5, 17, float(geo[4][0]), float(geo[4][1]), 100.0))
        assert c.upload(items) == mavlink.MAV_MISSION_ACCEPTED
        assert c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 100_000) == mavlink.MAV_RESULT_ACCEPTED
        assert c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10) == mavlink.MAV_RESULT_ACCEPTED
        reached, rows, seq = set(), [], 1
        deadline = time.monotonic() + 120.0
        while 5 not in reached | {seq} and time.monotonic() < deadline:
            m = c.conn.recv_match(type=["GLOBAL_POSITION_INT", "MISSION_ITEM_REACHED", "MISSION_CURRENT"],
                                  blocking=True, timeout=0.5)
            if m is None:
                continue
            if m.get_type() == "MISSION_ITEM_REACHED":
                reached.add(m.seq)
            elif m.get_type() == "MISSION_CURRENT":
                seq = m.seq
            else:
                east, north, up = origin.to_enu(m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0)
                rows.append((float(north), float(east), seq))
    assert {1, 2, 3, 4} <= reached
    track = np.array(rows)
    for k in (2, 3, 4):
        a, b = np.asarray(corners[k - 2]), np.asarray(corners[k - 1])
        d = (b - a) / np.linalg.norm(b - a)
        rel = track[:, :2] - a
        along = rel @ d
        mask = (track[:, 2] == k) & (along > MIDDLE[0] * 600.0) & (along < MIDDLE[1] * 600.0)
        assert mask.sum() > 100, f"leg {k}"
        xt = rel[mask, 0] * d[1] - rel[mask, 1] * d[0]
        assert np.sqrt(np.mean(xt**2)) < 12.0, f"leg {k}"


def test_parameters_read_list_and_set_over_mavlink(connect):
    """The SITL answers the parameter protocol in ArduPlane's names with the values its autopilot flies by.

    As ArduPilot's ``GCS_MAVLINK::handle_param_request_read`` / ``handle_param_set``
    (libraries/GCS_MAVLink/GCS_Param.cpp): a read by name or index and a set are answered with
    PARAM_VALUE; a name it does not have gets no answer. A set the SITL's table refuses (out of
    range) is answered with the value still in force.
    """
    with RunningSitl("udpin") as sitl:
        c = connect(sitl.url)
        table = sitl.session.aircraft.parameters
        c.conn.mav.param_request_read_send(1, 1, b"ROLL_LIMIT_DEG", -1)
        m = c.wait("PARAM_VALUE", cond=lambda m: m.param_id == "ROLL_LIMIT_DEG")
        assert m.param_value == pytest.approx(table.get("ROLL_LIMIT_DEG")) and m.param_count == len(table.names())
        index = table.names().index("WP_RADIUS")
        c.conn.mav.param_request_read_send(1, 1, b"", index)
        m = c.wait("PARAM_VALUE", cond=lambda m: m.param_index == index)
        assert m.param_id == "WP_RADIUS" and m.param_value == pytest.approx(table.get("WP_RADIUS"))

        c.conn.mav.param_set_send(1, 1, b"ROLL_LIMIT_DEG", 30.0, mavlink.MAV_PARAM_TYPE_REAL32)
        m = c.wait("PARAM_VALUE", cond=lambda m: m.param_id == "ROLL_LIMIT_DEG")
        assert m.param_value == pytest.approx(30.0)
        assert sitl.session.aircraft.controller.p.bank_limit_rad == pytest.approx(math.radians(30.0))
        c.conn.mav.param_set_send(1, 1, b"ROLL_LIMIT_DEG", 120.0, mavlink.MAV_PARAM_TYPE_REAL32)  # beyond 90
        m = c.wait("PARAM_VALUE", cond=lambda m: m.param_id == "ROLL_LIMIT_DEG")
        assert m.param_value == pytest.approx(30.0)

        c.conn.mav.param_request_list_send(1, 1)
        seen = set()
        deadline = time.monotonic() + 5.0
        while len(seen) < len(table.names()) and time.monotonic() < deadline:
            m = c.conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
            if m is not None:
                seen.add(m.param_id)
        assert seen == set(table.names())


def test_the_companion_reads_the_sitl_autopilots_limits():
    """The companion reads ROLL_LIMIT_DEG, AIRSPEED_CRUISE, AIRSPEED_MIN, WP_RADIUS, WP_LOITER_RAD and
    NAVL1_PERIOD from the SITL: every one answers, none falls back to a default."""
    from tigris_companion.autopilot.limits import read_limits

    with RunningSitl("udpin") as sitl:
        table = sitl.session.aircraft.parameters
        session = vehicle_contract.connect(sitl.url)
        try:
            limits = read_limits(session, "ardupilot")
        finally:
            session.link.close()
    assert limits.defaulted == {}
    assert limits.roll_limit_deg == pytest.approx(table.get("ROLL_LIMIT_DEG"))
    assert limits.min_airspeed_m_s == pytest.approx(table.get("AIRSPEED_MIN"))
    assert limits.loiter_radius_m == pytest.approx(table.get("WP_LOITER_RAD"))


@pytest.mark.parametrize("mission_file, spacing", [(None, 0), ("mission/mountain-creek.yaml", 100)])
def test_terrain_report_says_whether_the_sitl_has_terrain_data(connect, mission_file, spacing):
    """AP_Terrain::send_terrain_report, asked for with MAV_CMD_REQUEST_MESSAGE: spacing TERRAIN_SPACING where
    the autopilot has terrain data (over a mission's DEM), 0 where it has none; no grid block pending."""
    from tigris_companion.config import load_mission

    mission = None if mission_file is None else load_mission(Path(__file__).parents[2] / mission_file)
    with RunningSitl(mission=mission) as sitl:
        c = connect(sitl.url)
        assert c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 136) == mavlink.MAV_RESULT_ACCEPTED
        report = c.wait("TERRAIN_REPORT")
        assert report.spacing == spacing and report.pending == 0
        if spacing:
            assert report.current_height == pytest.approx(sitl.session.aircraft.truth.alt_agl_m, abs=5.0)


def test_wind_is_sent_as_arduplane_sends_it(connect):
    """GCS_MAVLINK_Plane::send_wind: where the wind comes from, degrees(atan2(-wind.y, -wind.x)), and its speed.
    The SITL's steady wind blows to the east at 8 m/s: from the west, -90 degrees."""
    with RunningSitl(wind_en_m_s=(8.0, 0.0)) as sitl:
        c = connect(sitl.url)
        assert c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 168) == mavlink.MAV_RESULT_ACCEPTED
        wind = c.wait("WIND")
        assert wind.direction == pytest.approx(-90.0) and wind.speed == pytest.approx(8.0) and wind.speed_z == 0.0
