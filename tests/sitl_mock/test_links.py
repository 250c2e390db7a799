"""Shared GCS link, peer positions, ADSB traffic, params, the mock CLI."""

import math
import struct
import subprocess
import sys
import time

import pytest

from gcs_planner.dwa.traffic import Traffic
from sitl_mock.testing import PymavlinkClient


def test_shared_gcs_link_carries_all_sysids(mock_fleet_factory):
    with PymavlinkClient("udpin://127.0.0.1:20520") as c:
        fleet = mock_fleet_factory(n_vehicles=3, flavour="ardupilot", base_port=20500,
                                   gcs_port=20520, arm_delay_s=0.0)
        assert fleet.gcs_url() == "udpin://127.0.0.1:20520"
        seen = set()
        deadline = time.monotonic() + 3.0
        while seen != {1, 2, 3} and time.monotonic() < deadline:
            seen.add(c.heartbeat().get_srcSystem())
        assert seen == {1, 2, 3}
        # one source address for every sysid (pymavlink udpin answers the last sender)
        assert len({(v.links[-1].local_port) for v in fleet.vehicles}) == 1
        # a command for sysid 3 reaches only vehicle 3
        assert c.command(400, 1, sysid=3) == 0
        assert [v.armed for v in fleet.vehicles] == [False, False, True]
        # target_system 0 reaches everyone
        c.mav.command_long_send(0, 0, 511, 0, 33, 200_000, 0, 0, 0, 0, 0)
        fleet.wait_until(lambda: all(33 in v.telemetry.intervals for v in fleet.vehicles), 2.0)
        got = {c.wait("GLOBAL_POSITION_INT").get_srcSystem() for _ in range(30)}
        assert got == {1, 2, 3}


TRAFFIC_TOML = """
[[obstacle]]
icao = 0xABC001
callsign = "INTRUDR1"
radius_m = 3.0
start_m = [0.0, 50.0, 30.0]     # ENU about the first vehicle's home
velocity_mps = [5.0, 0.0, 1.0]
"""


@pytest.mark.parametrize("from_file", [False, True])
def test_peer_positions_and_adsb_traffic(mock_fleet_factory, tmp_path, from_file):
    tree = {"obstacle": [{"icao": 0xABC001, "callsign": "INTRUDR1", "radius_m": 3.0,
                          "start_m": [0.0, 50.0, 30.0], "velocity_mps": [5.0, 0.0, 1.0]}]}
    traffic = Traffic.from_dict(tree)
    if from_file:
        traffic = tmp_path / "traffic.toml"
        traffic.write_text(TRAFFIC_TOML)
    port = 20590 if from_file else 20530
    with PymavlinkClient(f"udpin://127.0.0.1:{port}") as c:
        fleet = mock_fleet_factory(n_vehicles=2, flavour="px4", base_port=port,
                                   adsb_rate_hz=5.0, adsb_tslc_s=0.0, traffic=traffic)  # tslc 0: the current state
        v1 = fleet.vehicle(1)
        # the other vehicle's own GLOBAL_POSITION_INT, relayed with its sysid
        gp2 = c.wait("GLOBAL_POSITION_INT", sysid=2)
        lat2, lon2, _ = fleet.vehicle(2).home
        assert abs(gp2.lat / 1e7 - lat2) < 1e-6 and abs(gp2.lon / 1e7 - lon2) < 1e-6
        # traffic as ADSB_VEHICLE
        m = c.wait("ADSB_VEHICLE", timeout_s=2.0)
        t = fleet.sim_time
        assert m.ICAO_address == 0xABC001 and m.callsign == "INTRUDR1"
        assert m.flags & 64 and m.flags & 1 and m.flags & 8  # simulated, coords, velocity
        assert abs(m.heading - 9000) <= 1  # course east
        assert m.hor_velocity == 500 and m.ver_velocity == 100  # cm/s, vertical positive up
        north_m = (m.lat / 1e7 - v1.home[0]) * 111_200.0
        assert abs(north_m - 50.0) < 1.0
        east_m = (m.lon / 1e7 - v1.home[1]) * 111_200.0 * math.cos(math.radians(v1.home[0]))
        assert 0.0 <= east_m <= 5.0 * t + 0.5
        assert abs(m.altitude / 1000 - (v1.home[2] + 30.0 + east_m / 5.0)) < 0.6


def test_params_read_list_set_px4_bytewise(mock_fleet_factory):
    with PymavlinkClient("udpin://127.0.0.1:20541") as c:  # vehicle 2's link
        fleet = mock_fleet_factory(n_vehicles=2, flavour="px4", base_port=20540)
        c.heartbeat(sysid=2)
        c.mav.param_request_read_send(2, 1, b"MAV_SYS_ID", -1)
        p = c.wait("PARAM_VALUE", lambda m: m.param_id == "MAV_SYS_ID", sysid=2)
        assert p.param_type == 6  # INT32, sent as the int's raw bytes
        assert struct.unpack("<i", struct.pack("<f", p.param_value))[0] == 2
        c.mav.param_request_list_send(2, 1)
        names = {c.wait("PARAM_VALUE", sysid=2).param_id for _ in range(len(fleet.vehicle(2).params))}
        assert {"MIS_TAKEOFF_ALT", "COM_OF_LOSS_T", "NAV_ACC_RAD"} <= names
        c.mav.param_set_send(2, 1, b"MIS_TAKEOFF_ALT", 7.5, 9)
        p = c.wait("PARAM_VALUE", lambda m: m.param_id == "MIS_TAKEOFF_ALT", sysid=2)
        assert p.param_value == pytest.approx(7.5)
        assert fleet.vehicle(2).params.get("MIS_TAKEOFF_ALT") == pytest.approx(7.5)


def test_ardupilot_params_c_cast_and_autopilot_version(mock_fleet_factory):
    with PymavlinkClient("udpin://127.0.0.1:20550") as c:
        mock_fleet_factory(n_vehicles=1, flavour="ardupilot", base_port=20550)
        c.heartbeat()
        c.mav.param_request_read_send(1, 1, b"MAV_SYSID", -1)
        p = c.wait("PARAM_VALUE", lambda m: m.param_id == "MAV_SYSID")
        assert p.param_value == 1.0
        assert c.command(512, 148) == 0
        av = c.wait("AUTOPILOT_VERSION")
        need = 4 | 8 | 128 | 16384 | 32768  # MISSION_INT, COMMAND_INT, SET_POSITION_TARGET_LOCAL_NED, FENCE, RALLY
        assert av.capabilities & need == need


def test_mock_cli_prints_urls(tmp_path):
    path = tmp_path / "traffic.toml"
    path.write_text(TRAFFIC_TOML)
    out = subprocess.run(
        [sys.executable, "-m", "sitl_mock", "--vehicles", "2", "--flavour", "ardupilot",
         "--base-port", "20560", "--gcs-port", "20570", "--traffic", str(path),
         "--duration", "0.5"],
        capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    assert "udpin://127.0.0.1:20560" in out.stdout and "udpin://127.0.0.1:20561" in out.stdout
    assert "udpin://127.0.0.1:20570" in out.stdout
    assert "traffic: 1 obstacles" in out.stdout
    bad = subprocess.run([sys.executable, "-m", "sitl_mock", "--flavour", "inav",
                          "--duration", "0.1"], capture_output=True, text=True, timeout=30)
    assert bad.returncode != 0 and "flavour" in bad.stderr and "Traceback" not in bad.stderr


def test_ardupilot_request_data_stream(mock_fleet_factory):
    with PymavlinkClient("udpin://127.0.0.1:20580") as c:
        fleet = mock_fleet_factory(n_vehicles=1, flavour="ardupilot", base_port=20580)
        c.heartbeat()
        assert fleet.vehicle(1).telemetry.intervals == {}
        c.mav.request_data_stream_send(1, 1, 0, 10, 1)  # all streams at 10 Hz
        got = {c.wait(("GLOBAL_POSITION_INT", "ATTITUDE", "SYS_STATUS")).get_type()
               for _ in range(12)}
        assert got == {"GLOBAL_POSITION_INT", "ATTITUDE", "SYS_STATUS"}
        c.mav.request_data_stream_send(1, 1, 0, 0, 0)  # stop
        fleet.wait_until(lambda: fleet.vehicle(1).telemetry.intervals == {}, 1.0)


@pytest.mark.parametrize("kwargs, field", [
    ({"flavour": "inav"}, "flavour"), ({"n_vehicles": 0}, "vehicles"),
    ({"sysid_base": 250, "n_vehicles": 10}, "sysid_base"), ({"base_port": 80}, "base_port"),
    ({"gcs_port": 70000}, "gcs_port"), ({"speedup": 0}, "speedup"),
    ({"homes": [(47.0, 8.0, 400.0)], "n_vehicles": 2}, "homes"),
])
def test_bad_configuration_is_a_config_error(kwargs, field):
    from gcs_planner.errors import ConfigError
    from sitl_mock import MockFleet

    with pytest.raises(ConfigError, match=field):
        MockFleet(**kwargs)


def test_traffic_clock_motion_starts_with_the_first_horizontal_flight(mock_fleet_factory):
    from sitl_mock import Px4Mode

    tree = {"obstacle": [{"icao": 0xABC002, "radius_m": 3.0, "start_m": [0.0, 60.0, 30.0],
                          "velocity_mps": [4.0, 0.0, 0.0]}]}
    with PymavlinkClient("udpin://127.0.0.1:20620") as c:
        fleet = mock_fleet_factory(n_vehicles=1, flavour="px4", base_port=20620, adsb_rate_hz=10.0, adsb_tslc_s=0.0,
                                   traffic=Traffic.from_dict(tree), traffic_clock="motion", speedup=4.0)
        v = fleet.vehicle(1)

        def east_m():
            m = c.wait("ADSB_VEHICLE", timeout_s=2.0)
            return (m.lon / 1e7 - v.home[1]) * 111_200.0 * math.cos(math.radians(v.home[0]))

        c.heartbeat()
        assert c.command(400, 1) == 0  # arm and take off straight up: the clock must not start
        assert c.command(22, 0, 0, 0, math.nan, math.nan, math.nan, v.home[2] + 5.0) == 0
        fleet.wait_until(lambda: v.mode is Px4Mode.HOLD and v.airborne, 6, what="takeoff")
        c.drain()
        assert fleet.traffic_t0_s is None and fleet.traffic_time_s == 0.0 and fleet.sim_time > 1.0
        assert abs(east_m()) < 0.2  # parked at its t = 0 position
        # offboard: fly north; the clock starts with the motion and runs with the simulation
        c.stream_velocity(0.3, 3.0, 0.0)
        assert c.command(176, 1, 6, 0) == 0  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4 OFFBOARD
        c.stream_velocity(1.5, 3.0, 0.0)
        t0 = fleet.traffic_t0_s
        assert t0 is not None and 1.0 < t0 < fleet.sim_time
        c.drain()
        tt_before = fleet.traffic_time_s  # the next ADSB_VEHICLE is sent after this moment
        e = east_m()
        tt_after = fleet.traffic_time_s
        assert tt_after == pytest.approx(fleet.sim_time - t0, abs=0.5)
        assert 1.0 < e  # it has moved since t0 ...
        assert 4.0 * tt_before - 0.5 <= e <= 4.0 * tt_after + 0.5  # ... at 4 m/s of traffic time


def test_traffic_clock_is_checked(mock_fleet_factory):
    from gcs_planner.errors import ConfigError

    with pytest.raises(ConfigError, match="traffic_clock"):
        mock_fleet_factory(n_vehicles=1, base_port=20630, traffic_clock="takeoff")
