"""The mock's fence polygons: a concave exclusion polygon breaches only inside its arms, not in its
cup; an inclusion polygon breaches outside it (the negative controls of the polygon flight tests:
"no breach" there means something).  Real MAVLink over 127.0.0.1, ports 29370-29389."""

from __future__ import annotations

import os
import time

os.environ.setdefault("MAVLINK20", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from gcs_planner.geo import enu_to_geodetic  # noqa: E402
from gcs_planner.plan import GeoOrigin  # noqa: E402
from mission_io.items import MissionItem  # noqa: E402
from sitl_mock.fleet import MockFleet  # noqa: E402
from sitl_mock.testing import PymavlinkClient  # noqa: E402

HOME = (47.397742, 8.545594, 488.0)
O = GeoOrigin(lat_deg=HOME[0], lon_deg=HOME[1], alt_m=HOME[2])


def _ring(cmd: int, pts_en) -> list[MissionItem]:
    g = enu_to_geodetic(np.array([[e, n, 0.0] for e, n in pts_en]), O)
    return [MissionItem(seq=k, frame=0, command=cmd, autocontinue=0, param1=float(len(g)), x=round(a * 1e7),
                        y=round(b * 1e7), mission_type=1) for k, (a, b, _) in enumerate(g)]


def _u(dx: float) -> list[tuple[float, float]]:
    """A U open to the north, shifted ``dx`` m east: its cup spans x in (dx - 10, dx + 10), y > -10."""
    return [(dx - 30, -30), (dx + 30, -30), (dx + 30, 30), (dx + 10, 30), (dx + 10, -10), (dx - 10, -10),
            (dx - 10, 30), (dx - 30, 30)]


@pytest.mark.parametrize("flavour, port", [("px4", 29370), ("ardupilot", 29380)])
@pytest.mark.parametrize("where, breach", [("cup", False), ("arm", True), ("outside_area", True)])
def test_polygon_fence_breach_at_the_mock(flavour, port, where, breach):
    fence = _ring(5002, _u(-20.0 if where == "arm" else 0.0))  # home in the cup, or in the west arm
    area = [(-60, -60), (60, -60), (60, 60), (-60, 60)] if where != "outside_area" else [(100, 0), (200, 0),
                                                                                        (150, 80)]
    items = _ring(5001, area) + fence
    items = [MissionItem(**{**{k: getattr(it, k) for k in MissionItem.__slots__}, "seq": s}) for s, it in enumerate(items)]
    with MockFleet(n_vehicles=1, flavour=flavour, base_port=port, homes=[HOME], arm_delay_s=0.0) as fleet:
        v = fleet.vehicle(1)
        if flavour == "ardupilot":
            v.params.set("FENCE_ENABLE", 1.0)
        with PymavlinkClient(fleet.url(1)) as c:
            c.send_heartbeat()
            c.heartbeat(sysid=1)
            assert c.upload(items, mission_type=1, sysid=1) == 0
            mode = (1, 4) if flavour == "ardupilot" else (1, 4, 3)  # GUIDED / PX4 AUTO.LOITER: stays put
            assert c.command(176, *mode, sysid=1) == 0
            assert c.command(400, 1, sysid=1) == 0
            fleet.wait_until(lambda: v.armed, 5.0, what="armed")
            t_armed = time.monotonic()
            while time.monotonic() - t_armed < 2.0 and not v.fence_breach_count:  # the check runs while armed
                time.sleep(0.05)
        assert (v.fence_breach_count > 0) == breach, (where, v.fence_breach_count)
