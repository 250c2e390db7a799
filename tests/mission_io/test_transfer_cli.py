"""CLI `upload` / `download` against sitl_mock: files from `export_fleet`, real UDP, ports 21200-21299."""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

from typer.testing import CliRunner  # noqa: E402

from gcs_planner.cli.app import app  # noqa: E402
from mission_io.export import export_fleet  # noqa: E402
from mission_io.fleet import load_fleet_missions  # noqa: E402
from mission_io.plan_json import read_plan_file  # noqa: E402
from mission_io.verified import compare_items  # noqa: E402
from mission_io.wpl import read_wpl_mission  # noqa: E402
from mio_plans import make_plan  # noqa: E402
from sitl_mock.fleet import MockFleet  # noqa: E402

runner = CliRunner()


def test_upload_dir_over_one_shared_link_then_download_plan(tmp_path):
    out = tmp_path / "missions"
    export_fleet(make_plan(), out, formats="plan", flavour="px4")
    _m, missions = load_fleet_missions(out)
    with MockFleet(n_vehicles=2, flavour="px4", base_port=21200, gcs_port=21210) as fleet:
        r = runner.invoke(app, ["upload", str(out), "--connect", fleet.gcs_url(), "--timeout", "5"])
        assert r.exit_code == 0, r.output + r.stderr
        assert "uav1" in r.stdout and "uav2" in r.stdout and r.stdout.count(" ok ") >= 2
        for vm in missions:
            compare_items(vm.items, fleet.vehicle(vm.sysid).mission(0), sysid=vm.sysid, mission_type=0)
            compare_items(vm.fence_items, fleet.vehicle(vm.sysid).mission(1), sysid=vm.sysid, mission_type=1)
            assert len(vm.fence_items) > 0
        dest = tmp_path / "back" / "uav2.plan"
        dest.parent.mkdir()
        r = runner.invoke(app, ["download", "--connect", fleet.gcs_url(), "--sysid", "2", "-o", str(dest)])
        assert r.exit_code == 0, r.output + r.stderr
        r = runner.invoke(app, ["download", "--connect", fleet.gcs_url(), "-o", str(tmp_path / "x.plan")])
        assert r.exit_code == 3 and "carries several vehicles [1, 2]: pick one with --sysid" in r.stderr
        assert not (tmp_path / "x.plan").exists()
    back = read_plan_file(dest, sysid=2)  # a .plan carries no sysid
    vm = missions[1]
    assert back.flavour == vm.flavour
    compare_items(vm.items, back.items, sysid=2, mission_type=0)  # raises on a difference
    compare_items(vm.fence_items, back.fence_items, sysid=2, mission_type=1)
    assert abs(back.home.lat_deg - fleet.vehicle(2).home[0]) < 1e-6  # home from HOME_POSITION


def test_ardupilot_one_link_per_vehicle_and_waypoints_download(tmp_path):
    out = tmp_path / "missions"
    export_fleet(make_plan(), out, formats="waypoints", flavour="ardupilot")
    _m, missions = load_fleet_missions(out)
    with MockFleet(n_vehicles=2, flavour="ardupilot", base_port=21220) as fleet:
        r = runner.invoke(app, ["upload", str(out), "-c", fleet.url(1), "-c", fleet.url(2), "--timeout", "5"])
        assert r.exit_code == 0, r.output + r.stderr
        assert "home not compared" in r.stdout
        # the exported waypoints carry an acceptance radius ArduCopter does not keep: one line per vehicle
        radius = [ln for ln in r.stdout.splitlines() if "does not keep the acceptance radius (param2)" in ln]
        assert [ln.split()[2] for ln in radius] == ["1", "2"], r.stdout
        dest = tmp_path / "uav1.waypoints"
        r = runner.invoke(app, ["download", "--connect", fleet.url(1), "-o", str(dest)])
        assert r.exit_code == 0, r.output + r.stderr
        assert (tmp_path / "uav1.fence.waypoints").exists()
    back = read_wpl_mission(dest, flavour="ardupilot", sysid=1, fence_path=tmp_path / "uav1.fence.waypoints")
    # item 0 is the vehicle's own home (overwritten); the rest is what ArduCopter keeps of the export,
    # and the file holds what the vehicle holds (no acceptance radius)
    warnings = compare_items(missions[0].items, back.items, sysid=1, mission_type=0, skip_home=True, flavour=3)
    assert any("acceptance radius (param2)" in w for w in warnings)
    assert all(it.param2 == 0 for it in back.items if it.command == 16)
    assert any(it.param2 > 0 for it in missions[0].items if it.command == 16)
    compare_items(missions[0].fence_items, back.fence_items, sysid=1, mission_type=1, flavour=3)


def test_failed_vehicle_gives_table_row_stderr_line_and_exit_6(tmp_path):
    out = tmp_path / "missions"
    export_fleet(make_plan(), out, formats="plan", flavour="px4")
    with MockFleet(n_vehicles=2, flavour="px4", base_port=21230) as fleet:
        fleet.vehicle(2).faults.reject_item(3, 0, 4)  # MAV_MISSION_NO_SPACE at item 3
        r = runner.invoke(app, ["upload", str(out), "-c", fleet.url(1), "-c", fleet.url(2), "--timeout", "5"])
    assert r.exit_code == 6
    assert "FAILED" in r.stdout and " ok " in r.stdout  # vehicle 1 still went through
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: 1 of 2 vehicle(s) failed: vehicle sysid 2, mission, item 3: ")
    assert "MAV_MISSION_NO_SPACE" in err[0]


def test_missing_vehicle_exits_5_and_unknown_sysid_exits_3(tmp_path):
    out = tmp_path / "missions"
    export_fleet(make_plan(), out, formats="plan", flavour="px4")
    with MockFleet(n_vehicles=1, flavour="px4", base_port=21240) as fleet:
        r = runner.invoke(app, ["upload", str(out), "-c", fleet.url(1), "--timeout", "1.5", "--no-fence"])
    assert r.exit_code == 5, r.output + r.stderr
    assert "vehicle sysid 2: no heartbeat" in r.stderr
    r = runner.invoke(app, ["upload", str(out), "-c", "udpin://127.0.0.1:21241", "--sysid", "9"])
    assert r.exit_code == 3 and "no vehicle with sysid 9" in r.stderr


def test_progress_bars_reach_the_end_for_verified_vehicles(tmp_path, monkeypatch):
    monkeypatch.setenv("GCS_PROGRESS", "1")
    out = tmp_path / "missions"
    export_fleet(make_plan(), out, formats="plan", flavour="px4")
    with MockFleet(n_vehicles=2, flavour="px4", base_port=21250) as fleet:
        fleet.vehicle(2).faults.reject_item(3, 0, 4)
        r = runner.invoke(app, ["upload", str(out), "-c", fleet.url(1), "-c", fleet.url(2), "--timeout", "5"])
    assert r.exit_code == 6
    n1 = len(load_fleet_missions(out)[1][0].items)
    assert "sysid 1 verified" in r.stderr and f"{2 * (n1 + 1)}/{2 * (n1 + 1)}" in r.stderr  # mission + 1 fence
    assert "sysid 2 FAILED" in r.stderr
