"""Both backends read ADSB_VEHICLE from a link no vehicle is on (the mock's ground receiver: its own
sysid, HEARTBEAT MAV_TYPE_ADSB / MAV_AUTOPILOT_INVALID).  MAVSDK makes a system without an autopilot
for it; its Transponder plugin still delivers the traffic.  Real clients over 127.0.0.1.  Ports 25700-25719."""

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


@pytest.mark.parametrize("backend, port", [("pymavlink", 25700), ("mavsdk", 25710)])
def test_traffic_from_a_receiver_only_link(backend, port):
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
                   traffic=Traffic.from_dict(TREE)):
        traffic, vehicles = asyncio.run(main())
    assert vehicles == ()  # the receiver is no vehicle
    assert [t.icao for t in traffic] == [0xABC00F]
    (tr,) = traffic
    assert tr.tslc_s == 1.0 and tr.vel_ned_mps[0] == pytest.approx(4.0, abs=0.02)
