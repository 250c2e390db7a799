"""Both backends read ADSB_VEHICLE from a link no vehicle is on (the mock's ground receiver: its own
sysid, HEARTBEAT MAV_TYPE_ADSB / MAV_AUTOPILOT_INVALID), and from a feed that sends no HEARTBEAT at
all (a hand-made bridge), from the receiver's component 156 or from component 1 (which MAVSDK takes
for an autopilot's).  MAVSDK makes a system for it; its Transponder plugin still delivers the
traffic.  Real clients over 127.0.0.1.  Ports 25700-25759."""

from __future__ import annotations

import asyncio
import os
import time

os.environ.setdefault("MAVLINK20", "1")

import pytest

from gcs_planner.dwa.traffic import Traffic
from gcs_planner.link import open_link
from sitl_mock.fleet import MockFleet

TREE = {"obstacle": [{"icao": 0xABC00F, "radius_m": 3.0, "start_m": [0.0, 30.0, 10.0], "velocity_mps": [0.0, 4.0, 0.0]}]}


@pytest.mark.parametrize("backend, port, heartbeat, compid", [
    ("pymavlink", 25700, True, 156), ("mavsdk", 25710, True, 156),
    ("pymavlink", 25720, False, 156), ("mavsdk", 25730, False, 156),
    ("pymavlink", 25740, False, 1), ("mavsdk", 25750, False, 1)])
def test_traffic_from_a_receiver_only_link(backend, port, heartbeat, compid):
    async def main():
        link = open_link(f"udpin://127.0.0.1:{port + 9}", backend)
        await link.open(timeout_s=5.0)
        try:
            deadline = time.monotonic() + 10.0
            while not link.traffic() and time.monotonic() < deadline:
                await asyncio.sleep(0.05)
            return link.traffic(), link.vehicles()
        finally:
            await link.close()

    with MockFleet(n_vehicles=1, flavour="px4", base_port=port, adsb_port=port + 9, adsb_tslc_s=1.0,
                   traffic=Traffic.from_dict(TREE), adsb_heartbeat=heartbeat, adsb_compid=compid) as fleet:
        traffic, vehicles = asyncio.run(main())
        assert fleet.adsb.n_sent > 0
    assert vehicles == ()  # the receiver is no vehicle
    assert [t.icao for t in traffic] == [0xABC00F]
    (tr,) = traffic
    assert tr.tslc_s == 1.0 and tr.vel_ned_mps[0] == pytest.approx(4.0, abs=0.02)
