"""Serial links for real: the clients open a tty (a pseudo-terminal bridged to a mock vehicle by
``sitl_mock.ptybridge``), so pymavlink goes through pyserial and MAVSDK through its serial
transport.  Ports 23000-23099."""

from __future__ import annotations

import asyncio
import math
import os
import sys
import time

os.environ.setdefault("MAVLINK20", "1")

import pytest  # noqa: E402

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="pseudo-terminals: Linux")
pytest.importorskip("termios")  # POSIX ttys (sitl_mock.ptybridge)

from gcs_planner.link import open_link  # noqa: E402
from mission_io.items import MissionItem, MissionType  # noqa: E402
from mission_io.mavconn import MavConn  # noqa: E402
from mission_io.verified import compare_items, upload_verified  # noqa: E402
from sitl_mock.fleet import MockFleet  # noqa: E402
from sitl_mock.ptybridge import PtyBridge  # noqa: E402

LAT0, LON0 = 473977418, 85455939


def _mission(n: int) -> tuple[MissionItem, ...]:
    items = [MissionItem(seq=0, frame=3, command=22, param4=math.nan, x=LAT0, y=LON0, z=20.0)]
    items += [MissionItem(seq=k, frame=3, command=16, param4=math.nan, x=LAT0 + 90 * k, y=LON0 - 40 * k,
                          z=20.0 + k) for k in range(1, n - 1)]
    items.append(MissionItem(seq=n - 1, frame=2, command=20))  # RTL
    return tuple(items)


def test_mission_and_fence_upload_over_a_serial_port():
    fence = (MissionItem(seq=0, frame=0, command=5004, param1=30.0, x=LAT0 + 2000, y=LON0,
                         mission_type=1),)
    with MockFleet(n_vehicles=1, flavour="px4", base_port=23000) as fleet, PtyBridge(23000) as bridge:
        assert bridge.device.startswith("/dev/")
        link = MavConn(f"serial://{bridge.device}:57600").open()
        try:
            mission = _mission(25)
            r = upload_verified(link, 1, mission, MissionType.MISSION)
            f = upload_verified(link, 1, fence, MissionType.FENCE)
        finally:
            link.close()
        assert r.n_items == 25 and f.n_items == 1
        compare_items(mission, fleet.vehicle(1).mission(0), sysid=1, mission_type=0, flavour=12)  # MAV_AUTOPILOT_PX4: its storage rules
        compare_items(fence, fleet.vehicle(1).mission(1), sysid=1, mission_type=1, flavour=12)  # MAV_AUTOPILOT_PX4: its storage rules
        assert bridge.to_vehicle_bytes > 25 * 20 and bridge.to_client_bytes > 0


@pytest.mark.parametrize("backend, flavour, port", [("pymavlink", "px4", 23010), ("mavsdk", "px4", 23020),
                                                    ("pymavlink", "ardupilot", 23030)])
def test_live_link_over_a_serial_port(backend, flavour, port):
    async def run():
        link = open_link(f"serial://{bridge.device}:115200", backend)
        await asyncio.wait_for(link.open(5.0), 8.0)
        try:
            got = await asyncio.wait_for(link.wait_heartbeat(1, 5.0), 8.0)
            assert got.name.lower().startswith(flavour[:3])
            deadline = time.monotonic() + 8.0
            tel = link.telemetry(1)
            while (tel is None or not tel.has_position) and time.monotonic() < deadline:
                await asyncio.sleep(0.05)
                tel = link.telemetry(1)
            assert tel is not None and tel.has_position
            lat, lon = fleet.vehicle(1).home[:2]
            assert tel.lat_deg == pytest.approx(lat, abs=1e-4) and tel.lon_deg == pytest.approx(lon, abs=1e-4)
        finally:
            await asyncio.wait_for(link.close(), 8.0)

    with MockFleet(n_vehicles=1, flavour=flavour, base_port=port) as fleet, PtyBridge(port) as bridge:
        asyncio.run(run())


def test_a_missing_serial_device_is_a_link_error():
    from gcs_planner.errors import LinkError

    with pytest.raises(LinkError, match="/dev/ttyNOPE0"):
        MavConn("serial:///dev/ttyNOPE0:57600").open()

    async def run():
        link = open_link("serial:///dev/ttyNOPE0:57600", "pymavlink")
        await asyncio.wait_for(link.open(2.0), 5.0)

    with pytest.raises(LinkError, match="/dev/ttyNOPE0"):
        asyncio.run(run())
