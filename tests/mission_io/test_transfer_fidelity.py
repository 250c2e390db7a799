"""Verified uploads against the mock's ArduCopter storage (cm altitudes, dropped waypoint params,
home row, boot refusal): ok with warnings, and every genuine difference still caught.  Real UDP
over 127.0.0.1; ports 21300-21399."""

from __future__ import annotations

import math
import os
from dataclasses import replace

os.environ.setdefault("MAVLINK20", "1")

import pytest  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from gcs_planner.cli.app import app  # noqa: E402
from gcs_planner.errors import MissionTransferError  # noqa: E402
from mission_io.items import MissionItem, MissionType  # noqa: E402
from mission_io.mavconn import MavConn  # noqa: E402
from mission_io.transfer import Timeouts, download, upload  # noqa: E402
from mission_io.verified import VehicleUpload, compare_items, upload_vehicle  # noqa: E402
from mio_plans import make_plan  # noqa: E402
from sitl_mock.fleet import MockFleet  # noqa: E402

LAT0, LON0 = 473977418, 85455939
runner = CliRunner()


def ap_mission(n_wp: int = 6, *, shift_e7: int = 0) -> tuple[MissionItem, ...]:
    """Home row, takeoff, waypoints with fractional altitudes, a 2.5-s hold, radii and yaw, a speed
    change, land: every kind of field ArduCopter rounds or drops."""
    out = [MissionItem(seq=0, frame=0, command=16, x=LAT0, y=LON0, z=488.0),
           MissionItem(seq=1, frame=3, command=22, param4=math.nan, x=LAT0, y=LON0, z=19.851),
           MissionItem(seq=2, frame=2, command=178, param1=1.0, param2=6.5, param3=-1.0)]
    for k in range(n_wp):
        out.append(MissionItem(seq=len(out), frame=3, command=16, param1=2.5 if k == 2 else 0.0, param2=3.0,
                               param4=90.0 if k == 1 else 0.0, x=LAT0 + 900 * k + shift_e7, y=LON0 - 300 * k,
                               z=20.0 + 0.1234 * k))
    out.append(MissionItem(seq=len(out), frame=3, command=21, param4=math.nan, x=LAT0 + 900 * n_wp, y=LON0, z=0.0))
    return tuple(out)


FENCE = (MissionItem(seq=0, frame=0, command=5004, param1=25.0, x=LAT0 + 2000, y=LON0 + 2000, mission_type=1),)
RALLY = (MissionItem(seq=0, frame=3, command=5100, x=LAT0 + 800, y=LON0 - 800, z=15.55, mission_type=2),)


def test_ardupilot_upload_is_ok_with_one_warning_per_kind_and_download_holds_what_the_vehicle_keeps():
    with MockFleet(n_vehicles=1, flavour="ardupilot", base_port=21300) as fleet:
        with MavConn(fleet.url(1)) as link:
            r = upload_vehicle(link, VehicleUpload(sysid=1, mission=ap_mission(), fence=FENCE, rally=RALLY,
                                                   flavour=3))
            back = download(link, 1, MissionType.MISSION)
            rally = download(link, 1, MissionType.RALLY)
    assert r.ok, r.detail
    assert r.detail.startswith("mission 10, fence 1, rally 1 verified (item 0 = home not compared), 5 warnings")
    kinds = [w.rsplit(" (", 1)[0] for w in r.warnings]
    assert kinds == [
        "mission: ArduCopter keeps the hold time (param1) of NAV_WAYPOINT in whole seconds, truncated: the vehicle "
        "leaves that waypoint up to 1 s early",
        "mission: ArduCopter does not keep the acceptance radius (param2) of NAV_WAYPOINT: WPNAV_RADIUS applies",
        "mission: ArduCopter does not keep the yaw (param4) of NAV_WAYPOINT: WP_YAW_BEHAVIOR applies",
        "mission: ArduCopter keeps mission altitudes in whole centimetres, truncated toward zero",
        "rally: ArduCopter keeps rally point altitudes in whole metres, truncated: the vehicle returns to the "
        "lower altitude",
    ]
    assert "(6 items," in r.warnings[1]  # once for the kind, not per item
    # what was read back is what the vehicle holds, not what was sent
    assert back[1].z == pytest.approx(19.85, abs=1e-5) and back[1].param4 == 0.0
    assert back[2].frame == 0 and back[2].param2 == pytest.approx(6.5)
    assert back[5].param1 == 2.0 and all(it.param2 == 0.0 for it in back if it.command == 16)
    assert back[-1].param4 == 1.0  # NAV_LAND param4 NaN -> 1
    assert rally[0].z == 15.0


def test_a_mission_changed_behind_the_tools_back_is_reported():
    sent = ap_mission()
    with MockFleet(n_vehicles=1, flavour="ardupilot", base_port=21310, gcs_port=21315) as fleet:
        with MavConn(fleet.url(1)) as link:
            r = upload_vehicle(link, VehicleUpload(sysid=1, mission=sent, flavour=3, upload_fence=False))
            assert r.ok, r.detail
            # another ground station uploads a mission with one waypoint moved (plain upload, no check)
            with MavConn(fleet.gcs_url()) as other:
                other.wait_autopilot(1, timeout_s=5.0)
                moved = list(sent)
                moved[5] = replace(moved[5], x=moved[5].x + 40)
                upload(other, 1, moved)
            held = download(link, 1, MissionType.MISSION)
            with pytest.raises(MissionTransferError, match=r"item 5: vehicle holds a different item: .* position"):
                compare_items(sent, held, sysid=1, mission_type=0, skip_home=True, flavour=3)
            # the mock's store edited: an altitude 2 cm off, then another command
            store = fleet.vehicle(1).missions.held[0]
            store[4] = replace(store[4], z=store[4].z + 0.02)
            held = download(link, 1, MissionType.MISSION)
            with pytest.raises(MissionTransferError, match=r"item 4: .*: z 20.14 m, kept form 20.12 m"):
                compare_items(sent, held, sysid=1, mission_type=0, skip_home=True, flavour=3)
            store[4] = replace(store[4], z=store[4].z - 0.02, command=17)
            held = download(link, 1, MissionType.MISSION)
            with pytest.raises(MissionTransferError, match=r"item 4: .*command 17, kept form 16"):
                compare_items(sent, held, sysid=1, mission_type=0, skip_home=True, flavour=3)
            # and a count that differs
            with pytest.raises(MissionTransferError, match="vehicle holds 10 items after an upload of 11"):
                compare_items(ap_mission(7), held, sysid=1, mission_type=0, skip_home=True, flavour=3)


def test_an_upload_in_the_first_second_is_refused_then_retried():
    with MockFleet(n_vehicles=1, flavour="ardupilot", base_port=21320) as fleet:
        v = fleet.vehicle(1)
        v.missions.refuse_uploads_s = v.uptime_s() + 2.0  # refuse for 2 s more (the real figure: ~1 s)
        with MavConn(fleet.url(1)) as link:
            r = upload_vehicle(link, VehicleUpload(sysid=1, mission=ap_mission(), flavour=3, upload_fence=False))
        assert r.ok, r.detail
        counts = v.received_of("MISSION_COUNT")
        assert len(counts) >= 2  # refused, then taken
        assert len(v.mission(0)) == len(ap_mission())


def test_a_refusal_that_lasts_is_reported_with_the_acks_name():
    with MockFleet(n_vehicles=1, flavour="ardupilot", base_port=21330) as fleet:
        fleet.vehicle(1).missions.refuse_uploads_s = 1e9
        t = Timeouts(boot_retry_s=1.0)
        with MavConn(fleet.url(1)) as link:
            r = upload_vehicle(link, VehicleUpload(sysid=1, mission=ap_mission(), flavour=3), timeouts=t)
    assert not r.ok and r.exit_code == 6
    assert r.detail.startswith("vehicle sysid 1, mission: vehicle refused the upload of 10 items ")
    assert "MAV_MISSION_NO_SPACE" in r.detail and "the vehicle sent no STATUSTEXT" in r.detail


def test_home_row_reads_zeros_until_the_vehicle_has_a_home():
    with MockFleet(n_vehicles=1, flavour="ardupilot", base_port=21340) as fleet:
        v = fleet.vehicle(1)
        v.missions.home_set_s = v.uptime_s() + 600.0  # the EKF has no position yet (real: 30-40 s)
        with MavConn(fleet.url(1)) as link:
            r = upload_vehicle(link, VehicleUpload(sysid=1, mission=ap_mission(), flavour=3, upload_fence=False))
            assert r.ok, r.detail
            assert any("item 0 (home) reads all zeros" in w for w in r.warnings)
            zero = download(link, 1, MissionType.MISSION)[0]
            assert (zero.x, zero.y, zero.z) == (0, 0, 0.0)
            v.missions.home_set_s = 0.0  # home set
            home = download(link, 1, MissionType.MISSION)[0]
            assert home.x == round(v.home[0] * 1e7) and home.z == pytest.approx(v.home[2])


def test_cli_export_and_upload_to_ardupilot_warn_once_per_kind(tmp_path):
    result = tmp_path / "result.json"
    from gcs_planner.plan_file import write_plan

    write_plan(make_plan(hold=True), result)
    out = tmp_path / "m"
    r = runner.invoke(app, ["export", str(result), "--flavour", "ardupilot", "--dir", str(out)])
    assert r.exit_code == 0, r.output + r.stderr
    warn = [ln for ln in r.stderr.splitlines() if ln.startswith("warning: ArduCopter")]
    assert len(warn) == len({w.rsplit(" (", 1)[0] for w in warn})  # one line per kind, over the fleet
    assert any("acceptance radius (param2)" in w and "in uav1, uav2" in w for w in warn), r.stderr
    px4 = runner.invoke(app, ["export", str(result), "--flavour", "px4", "--dir", str(tmp_path / "p")])
    assert px4.exit_code == 0 and "ArduCopter" not in px4.stderr
    with MockFleet(n_vehicles=2, flavour="ardupilot", base_port=21350) as fleet:
        r = runner.invoke(app, ["upload", str(out), "-c", fleet.url(1), "-c", fleet.url(2), "--timeout", "5"])
    assert r.exit_code == 0, r.output + r.stderr
    assert r.stdout.count(" ok ") == 2
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("warning: sysid ")]
    assert any(ln.startswith("warning: sysid 1 uav1: mission: ArduCopter does not keep the acceptance radius")
               for ln in lines), r.stdout
    assert len(lines) == len(set(lines))
