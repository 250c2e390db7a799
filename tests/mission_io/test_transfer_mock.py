"""Mission transfer client against sitl_mock: both flavours, error ACKs, loss, outage, a shared
link.  Real UDP over 127.0.0.1; ports 21100-21199."""

from __future__ import annotations

import math
import os

os.environ.setdefault("MAVLINK20", "1")

import pytest  # noqa: E402

from gcs_planner.errors import MissionTransferError  # noqa: E402
from mission_io.items import MissionItem, MissionType  # noqa: E402
from mission_io.mavconn import MavConn  # noqa: E402
from mission_io.transfer import Timeouts, download, upload  # noqa: E402
from mission_io.verified import VehicleUpload, compare_items, upload_fleet, upload_vehicle  # noqa: E402
from sitl_mock.fleet import MockFleet  # noqa: E402

LAT0, LON0 = 473977418, 85455939


def mission(sysid: int, n: int, *, ardupilot: bool) -> tuple[MissionItem, ...]:
    """n items, different per vehicle; ArduPilot: a home item at seq 0 first."""
    out = []
    if ardupilot:
        out.append(MissionItem(seq=0, frame=0, command=16, x=LAT0, y=LON0, z=488.0))
    out.append(MissionItem(seq=len(out), frame=3, command=22, param1=15.0, param4=math.nan,
                           x=LAT0, y=LON0 + 300 * sysid, z=20.0))
    while len(out) < n - 1:
        k = len(out)
        if k % 9 == 4:
            out.append(MissionItem(seq=k, frame=2, command=178, param1=1.0, param2=6.0 + 0.1 * sysid, param3=-1.0))
        else:
            out.append(MissionItem(seq=k, frame=3, command=16, param4=math.nan, x=LAT0 + 97 * k + sysid,
                                   y=LON0 + 300 * sysid - 13 * k, z=20.0 + 0.5 * k))
    out.append(MissionItem(seq=n - 1, frame=2, command=20))
    return tuple(out)


FENCE = (MissionItem(seq=0, frame=0, command=5004, param1=25.0, x=LAT0 + 2000, y=LON0 + 2000, mission_type=1),
         MissionItem(seq=1, frame=0, command=5004, param1=40.0, x=LAT0 - 3000, y=LON0 + 500, mission_type=1))
RALLY = (MissionItem(seq=0, frame=3, command=5100, x=LAT0 + 800, y=LON0 - 800, z=30.0, mission_type=2),)


@pytest.mark.parametrize("flavour,base", [("px4", 21100), ("ardupilot", 21110)])
def test_mission_fence_rally_verified_on_both_flavours(flavour, base):
    ap = flavour == "ardupilot"
    with MockFleet(n_vehicles=2, flavour=flavour, base_port=base) as fleet:
        links = [MavConn(fleet.url(s)).open() for s in fleet.sysids]
        try:
            jobs = [(link, VehicleUpload(sysid=s, mission=mission(s, 32, ardupilot=ap), fence=FENCE, rally=RALLY,
                                         flavour=3 if ap else 12)) for link, s in zip(links, fleet.sysids)]
            results = upload_fleet(jobs)
        finally:
            for link in links:
                link.close()
        for (_l, job), r in zip(jobs, results):
            assert r.ok, r.detail
            assert r.detail.startswith("mission 32, fence 2, rally 1 verified")
            assert ("item 0 = home not compared" in r.detail) == ap
            veh = fleet.vehicle(job.sysid)  # what the mock itself holds
            fl = job.flavour  # what that autopilot keeps (ArduCopter: DO_CHANGE_SPEED in frame 0, NaN -> 0)
            compare_items(job.mission, veh.mission(0), sysid=job.sysid, mission_type=0, skip_home=ap, flavour=fl)
            compare_items(FENCE, veh.mission(1), sysid=job.sysid, mission_type=1, flavour=fl)
            compare_items(RALLY, veh.mission(2), sysid=job.sysid, mission_type=2, flavour=fl)
            if ap:  # the mock stores as ArduCopter does: not what it was sent
                assert veh.mission(0)[4].frame == 0 and job.mission[4].frame == 2
                with pytest.raises(MissionTransferError, match="item 4: vehicle holds a different item"):
                    compare_items(job.mission, veh.mission(0), sysid=job.sysid, mission_type=0, skip_home=True)


def test_error_ack_at_item_k_names_vehicle_item_meaning_and_partial_state():
    with MockFleet(n_vehicles=1, flavour="ardupilot", base_port=21120) as fleet:
        fleet.vehicle(1).faults.reject_item(7, 0, 6)  # MAV_MISSION_INVALID_PARAM1 at item 7
        with MavConn(fleet.url(1)) as link:
            r = upload_vehicle(link, VehicleUpload(sysid=1, mission=mission(1, 31, ardupilot=True), fence=FENCE,
                                                   flavour=3))
        assert not r.ok and r.exit_code == 6
        e = r.error
        assert isinstance(e, MissionTransferError)
        assert (e.sysid, e.mission_type, e.seq) == (1, "mission", 7)
        assert e.result == "MAV_MISSION_INVALID_PARAM1 (param1 has an invalid value)"
        assert str(e).startswith("vehicle sysid 1, mission, item 7: vehicle rejected the upload of 31 items")
        # ArduPilot uploads are not atomic: what the vehicle now holds is said, and is true
        held = len(fleet.vehicle(1).mission(0))
        assert f"the vehicle now holds {held} mission items (sent 31)" in str(e)
        assert fleet.vehicle(1).mission(1) == []  # the fence was not attempted after the failure


def test_bar_five_vehicles_31_items_20pct_loss_each_way_verified():
    with MockFleet(n_vehicles=5, flavour="px4", base_port=21130, seed=11) as fleet:
        for s in fleet.sysids:
            fleet.vehicle(s).faults.loss_in = 0.2
            fleet.vehicle(s).faults.loss_out = 0.2
        links = [MavConn(fleet.url(s)).open() for s in fleet.sysids]
        try:
            jobs = [(link, VehicleUpload(sysid=s, mission=mission(s, 31, ardupilot=False), flavour=12,
                                         upload_fence=False)) for link, s in zip(links, fleet.sysids)]
            results = upload_fleet(jobs)
            for s in fleet.sysids:
                fleet.vehicle(s).faults.clear()
        finally:
            for link in links:
                link.close()
        for (_l, job), r in zip(jobs, results):
            assert r.ok, r.detail
            assert r.done[0].n_items == 31
            compare_items(job.mission, fleet.vehicle(job.sysid).mission(0), sysid=job.sysid, mission_type=0, flavour=12)


def test_outage_longer_than_the_retries_fails_naming_vehicle_and_item():
    fast = Timeouts(count_s=0.4, item_s=0.1, retries=3, heartbeat_s=3.0)
    with MockFleet(n_vehicles=1, flavour="px4", base_port=21140) as fleet:
        veh = fleet.vehicle(1)

        def progress(sysid: int, label: str, done: int, total: int) -> None:
            if done == 10:
                veh.faults.outage(20.0)

        with MavConn(fleet.url(1)) as link:
            r = upload_vehicle(link, VehicleUpload(sysid=1, mission=mission(1, 31, ardupilot=False), flavour=12),
                               attempts=2, timeouts=fast, progress=progress)
        veh.faults.clear()
    assert not r.ok and r.exit_code == 6
    e = r.error
    assert (e.sysid, e.mission_type) == (1, "mission")
    assert e.seq is not None and 10 <= e.seq <= 11
    assert str(e).startswith(f"vehicle sysid 1, mission, item {e.seq}: ") and "(gave up after 2 attempts)" in str(e)
    assert f"attempt 1 failed at item {e.seq}: " in str(e)
    assert "what the vehicle holds now is unknown" in str(e)


def test_one_shared_link_carrying_three_sysids():
    with MockFleet(n_vehicles=3, flavour="px4", base_port=21150, gcs_port=21160) as fleet:
        with MavConn(fleet.gcs_url()) as link:
            assert set(link.wait_autopilots(3, timeout_s=5.0)) == {1, 2, 3}
            jobs = [(link, VehicleUpload(sysid=s, mission=mission(s, 31, ardupilot=False), flavour=12,
                                         upload_fence=False)) for s in fleet.sysids]
            results = upload_fleet(jobs)
            assert all(r.ok for r in results), [r.detail for r in results]
            for s in fleet.sysids:  # each vehicle holds its own mission, none of the others'
                back = download(link, s, MissionType.MISSION)
                compare_items(mission(s, 31, ardupilot=False), back, sysid=s, mission_type=0, flavour=12)
                assert fleet.vehicle(s).mission(0)[1].y == LON0 + 300 * s - 13


def test_px4_files_to_an_ardupilot_vehicle_are_refused():
    with MockFleet(n_vehicles=1, flavour="ardupilot", base_port=21170) as fleet:
        with MavConn(fleet.url(1)) as link:
            r = upload_vehicle(link, VehicleUpload(sysid=1, mission=mission(1, 5, ardupilot=False), flavour=12))
    assert not r.ok and "made for MAV_AUTOPILOT_PX4 (no home item)" in r.detail
    assert "MAV_AUTOPILOT_ARDUPILOTMEGA" in r.detail
    assert fleet.vehicle(1).received_of("MISSION_COUNT") == []  # nothing was sent
