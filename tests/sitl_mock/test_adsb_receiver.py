"""The mock's traffic as a real receiver delivers it: a ground receiver on its own port and sysid
(HEARTBEAT MAV_TYPE_ADSB / MAV_AUTOPILOT_INVALID, then only ADSB_VEHICLE), reports tslc old, some
lost (seeded), none after the track's ``t_end_s``; the vehicles' links carry no traffic then.
Real pymavlink clients over 127.0.0.1.  Ports 20700-20799."""

from __future__ import annotations

import math
import time

import pytest

from gcs_planner.dwa.traffic import Traffic
from gcs_planner.errors import ConfigError
from sitl_mock.testing import PymavlinkClient

TREE = {"obstacle": [{"icao": 0xABC001, "callsign": "INTRUDR1", "radius_m": 3.0, "start_m": [0.0, 50.0, 30.0],
                      "velocity_mps": [5.0, 0.0, 0.0], "t_end_s": 3.0}]}


def _collect(c: PymavlinkClient, seconds: float) -> list:
    out, deadline = [], time.monotonic() + seconds
    while time.monotonic() < deadline:
        time.sleep(0.05)
        out.extend(c.collect())
    return out


def test_ground_receiver_sends_only_its_heartbeat_and_aged_lossy_reports_until_t_end(mock_fleet_factory):
    with PymavlinkClient("udpin://127.0.0.1:20709") as rx, PymavlinkClient("udpin://127.0.0.1:20700") as own:
        fleet = mock_fleet_factory(n_vehicles=2, flavour="px4", base_port=20700, adsb_port=20709,
                                   adsb_rate_hz=10.0, adsb_tslc_s=1.0, adsb_loss=0.3, seed=3,
                                   traffic=Traffic.from_dict(TREE))
        assert fleet.adsb_url() == "udpin://127.0.0.1:20709"
        assert any("ADS-B ground receiver (sysid 200" in line for line in fleet.describe())
        first = rx.wait("ADSB_VEHICLE", timeout_s=3.0)
        t_recv = fleet.traffic_time_s
        msgs = [first] + _collect(rx, 1.5)
        sent = fleet.adsb.n_sent
        assert {m.get_type() for m in msgs} <= {"HEARTBEAT", "ADSB_VEHICLE"}
        assert {(m.get_srcSystem(), m.get_srcComponent()) for m in msgs} == {(200, 156)}
        hbs = [m for m in msgs if m.get_type() == "HEARTBEAT"]
        assert hbs and all(m.type == 27 and m.autopilot == 8 for m in hbs)
        reports = [m for m in msgs if m.get_type() == "ADSB_VEHICLE"]
        assert all(m.tslc == 1 for m in reports)
        # the first report is the intruder as it was 1 s earlier (5 m/s east from x = 0 at t = 0)
        home = fleet.vehicle(1).home
        east_m = (first.lon / 1e7 - home[1]) * 111_200.0 * math.cos(math.radians(home[0]))
        assert 5.0 * (t_recv - 1.0) - 5.0 * 0.1 - 0.5 <= east_m <= 5.0 * (t_recv - 1.0) + 0.5, (east_m, t_recv)
        # some reports were lost (seeded), the others all arrived
        assert fleet.adsb.n_lost > 0
        assert sent - 2 <= len(reports) <= sent  # (one or two may still be on their way)
        assert 0.1 < fleet.adsb.n_lost / (fleet.adsb.n_lost + fleet.adsb.n_sent) < 0.6
        # the vehicles forward no traffic when a ground receiver is there
        assert not [m for m in _collect(own, 0.3) if m.get_type() == "ADSB_VEHICLE"]
        # out of coverage from t_end_s = 3 s on (the last report is of t < 3 s, sent before t = 4 s)
        fleet.wait_until(lambda: fleet.traffic_time_s > 4.2, 8.0, what="traffic time past t_end + tslc")
        rx.drain()
        late = _collect(rx, 1.2)
        assert [m.get_type() for m in late if m.get_type() == "ADSB_VEHICLE"] == []
        assert any(m.get_type() == "HEARTBEAT" for m in late)  # the receiver itself goes on


def test_receiver_model_rejects_bad_values(mock_fleet_factory):
    from sitl_mock.fleet import MockFleet

    with pytest.raises(ConfigError, match="adsb_loss"):
        MockFleet(n_vehicles=1, adsb_loss=1.0)
    with pytest.raises(ConfigError, match="adsb_rate"):
        MockFleet(n_vehicles=1, adsb_rate_hz=0.0)
    with pytest.raises(ConfigError, match="adsb_sysid"):
        MockFleet(n_vehicles=3, adsb_sysid=2)
