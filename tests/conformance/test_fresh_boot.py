"""What a freshly booted PX4 does that the probes cannot record twice (they run on a vehicle that has
already talked to a client): measured on the rig right after a restart (probe ``storage.items`` as
first contact, 2026-12-20: requests ``["MISSION_REQUEST", "MISSION_REQUEST_INT"]`` for the first
mission, then ``_INT`` only), and held here against the mock.  Ports 27100-27109."""

from __future__ import annotations

from tests.conformance.framework import ProbeClient
from tests.conformance.probes_storage import sent_items
from tests.sitl.rigs import plan_homes
from sitl_mock.testing import mock_fleet


def test_a_fresh_px4_asks_with_mission_request_until_the_client_uses_int():
    home = plan_homes(1)[0]
    with mock_fleet(n_vehicles=1, flavour="px4", base_port=27100, homes=[home]) as fleet:
        items = [it for _n, it in sent_items("px4", home)["mission"]]
        with ProbeClient(fleet.url(1)) as c:
            c.heartbeat(5.0)
            first = c.upload(items, 0)
            again = c.upload(items, 0)
    assert first == {"ack": 0, "requests": ["MISSION_REQUEST", "MISSION_REQUEST_INT"]}
    assert again == {"ack": 0, "requests": ["MISSION_REQUEST_INT"]}
