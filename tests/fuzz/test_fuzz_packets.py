"""Fuzzed packets: hostile MAVLink frames injected over UDP during real uploads, at the client's
``udpin`` port and at the mock vehicle's own socket.  Nothing crashes, no false success (the
vehicle's store is read straight from the mock), the mock keeps running and its state stays
finite.  Real UDP over 127.0.0.1; ports 26450-26479."""

from __future__ import annotations

import os

import numpy as np

os.environ.setdefault("MAVLINK20", "1")

from benchmarks.bench_harsh_links import clear_failure, mission, same  # noqa: E402
from mission_io.items import MissionType  # noqa: E402
from mission_io.mavconn import MavConn  # noqa: E402
from mission_io.transfer import download  # noqa: E402
from mission_io.verified import VehicleUpload, upload_fleet  # noqa: E402
from sitl_mock.fleet import MockFleet  # noqa: E402
from tests.fuzz.packets import Injector, hostile_frame  # noqa: E402


def test_hostile_frames_are_seeded_and_varied():
    import random

    a = [hostile_frame(random.Random(4), to_vehicle=True) for _ in range(3)]
    assert a[0] == a[1] == a[2]
    frames = {hostile_frame(random.Random(s), to_vehicle=True) for s in range(200)}
    assert len(frames) > 150


def _mock_ok(fleet: MockFleet) -> None:
    assert fleet.loop_error is None
    assert fleet.errors == [], fleet.errors[:3]
    assert fleet._thread is not None and fleet._thread.is_alive()
    for v in fleet.vehicles:
        assert np.all(np.isfinite(v.position_ned_m))


def test_upload_and_download_under_hostile_frames_at_both_ends():
    with MockFleet(n_vehicles=1, flavour="px4", base_port=26450, seed=3) as fleet:
        link = MavConn(fleet.url(1)).open()
        try:
            link.wait_autopilots(1, timeout_s=10.0)
            sent = mission(1, 20, 0)
            at_client = Injector(26450, seed=1, to_vehicle=False)  # the client listens there (udpin)
            at_mock = Injector(fleet.vehicle(1).links[0].local_port, seed=2, to_vehicle=True)
            with at_client, at_mock:
                [r] = upload_fleet([(link, VehicleUpload(sysid=1, mission=sent, flavour=12, upload_fence=False))])
                held = fleet.vehicle(1).missions.items(0)
                if r.ok:
                    assert same(held, sent), "verified, but the vehicle holds something else"
                else:
                    assert clear_failure(r.error), r.error
                try:
                    got = download(link, 1, MissionType.MISSION)
                except Exception as exc:  # noqa: BLE001 - must be a clear error
                    assert clear_failure(exc), repr(exc)
                else:
                    assert same(got, fleet.vehicle(1).missions.items(0))
            assert at_client.sent > 50 and at_mock.sent > 50
            _mock_ok(fleet)
        finally:
            link.close()
