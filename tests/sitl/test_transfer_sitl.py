"""`gcs-planner upload` (verified) and `download` through the CLI against real autopilots (SITL).

For each autopilot named in GCS_SITL_ARDUPILOT / GCS_SITL_PX4 (tests/sitl/conftest.py): read its
sysid and home, plan a short mission around that home (fractional altitudes, a 2.5-s hold, an
acceptance radius, a speed change, a no-fly-zone fence circle, a rally point at the goal), export
it for the autopilot's flavour, upload it with the CLI (exit 0, every vehicle ok; on ArduCopter
the warnings name the fields it drops), then download it with the CLI and compare with what that
autopilot keeps (mission_io.storage).  Then the README's own export (``plan copter-3uav-v --seed 1``,
``export --flavour ...``) to all three vehicles, and each end action.  Skipped unless an autopilot
is named or the rigs are given (tests/sitl/conftest.py); the vehicles are cleared afterwards.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from typer.testing import CliRunner

from gcs_planner.cli.app import app
from gcs_planner.plan import GeoOrigin, NoFlyZoneM, Plan
from mission_io.export import export_fleet
from mission_io.fleet import load_fleet_missions
from mission_io.mavconn import MavConn
from mission_io.plan_json import read_plan_file
from mission_io.transfer import request_home
from mission_io.verified import compare_items

pytestmark = pytest.mark.sitl
runner = CliRunner()
HOME_WAIT_S = 90.0  # ArduCopter sets its home 30-40 s after boot


def _vehicle(url: str) -> tuple[int, int, tuple[float, float, float]]:
    """(sysid, MAV_AUTOPILOT, home lat/lon/alt) of the autopilot on ``url``; waits for its home."""
    with MavConn(url) as link:
        info = link.wait_autopilot(timeout_s=30.0)
        deadline = time.monotonic() + HOME_WAIT_S
        while True:
            home = request_home(link, info.sysid, compid=info.compid)
            if home is not None and (home[0] or home[1]):
                return info.sysid, info.autopilot, home
            if time.monotonic() > deadline:
                pytest.fail(f"{url}: sysid {info.sysid} reported no home within {HOME_WAIT_S:.0f} s")
            time.sleep(2.0)


def _plan_at(home: tuple[float, float, float], sysid: int, *, hold: bool) -> Plan:
    """One vehicle, 5 nodes about ``home`` (fractional altitudes; ``hold``: a 2.5-s wait at node 2)."""
    wp = np.zeros((1, 5, 3))
    wp[0, :, 0] = [0.0, 20.0, 40.0, 40.0 if hold else 60.0, 80.0]
    wp[0, :, 2] = [10.851, 12.6449, 12.6449, 12.6449, 10.0]
    times = np.array([0.0, 6.0, 12.0, 14.5, 22.0])
    return Plan(scenario_name="sitl", origin=GeoOrigin(lat_deg=home[0], lon_deg=home[1], alt_m=home[2]),
                waypoints_m=wp, times_s=times, nfz=(NoFlyZoneM(x_m=40.0, y_m=60.0, radius_m=10.0, height_m=100.0),),
                safety_distance_m=5.0, sysids=(sysid,), algorithm="sitl-test")


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_cli_upload_verified_then_download(flavour, sitl_fleet, tmp_path):
    for i, url in enumerate(sitl_fleet(flavour).urls):
        sysid, autopilot, home = _vehicle(url)
        assert autopilot == {"ardupilot": 3, "px4": 12}[flavour], f"{url} is not {flavour}"
        out = tmp_path / f"m{i}"
        export_fleet(_plan_at(home, sysid, hold=True), out, formats="plan", flavour=flavour, rally_at_goal=True)
        _m, (vm,) = load_fleet_missions(out)
        r = runner.invoke(app, ["upload", str(out), "--connect", url, "--timeout", "30"])
        assert r.exit_code == 0, r.output + r.stderr
        assert " ok " in r.stdout
        warnings = [ln for ln in r.stdout.splitlines() if ln.startswith(f"warning: sysid {sysid} ")]
        if flavour == "ardupilot":
            assert any("does not keep the acceptance radius (param2) of NAV_WAYPOINT" in w for w in warnings), r.stdout
        else:
            assert warnings == [], r.stdout
        dest = tmp_path / f"back{i}.plan"
        r = runner.invoke(app, ["download", "--connect", url, "--sysid", str(sysid), "-o", str(dest), "--timeout", "30"])
        assert r.exit_code == 0, r.output + r.stderr
        back = read_plan_file(dest, sysid=sysid)
        ap = flavour == "ardupilot"
        compare_items(vm.items, back.items, sysid=sysid, mission_type=0, skip_home=ap, flavour=autopilot)
        compare_items(vm.fence_items, back.fence_items, sysid=sysid, mission_type=1, flavour=autopilot)
        compare_items(vm.rally_items, back.rally_items, sysid=sysid, mission_type=2, flavour=autopilot)


# ----------------------------------------------------------------------------- the default export
def _connects(urls: list[str]) -> list[str]:
    return [a for u in urls for a in ("--connect", u)]


def _compare_download(flow, folder: str, flavour: str, url: str, sysid: int, dest: str) -> None:
    """``download`` vehicle ``sysid`` and compare it with what that autopilot keeps of the files."""
    r = flow.run("download", "--connect", url, "--sysid", str(sysid), "-o", dest, "--timeout", "30")
    assert "Traceback" not in r.stderr
    _m, vms = load_fleet_missions(flow.root / folder)
    (vm,) = [v for v in vms if v.sysid == sysid]
    back = read_plan_file(flow.root / dest, sysid=sysid)
    ap = 3 if flavour == "ardupilot" else 12
    compare_items(vm.items, back.items, sysid=sysid, mission_type=0, skip_home=ap == 3, flavour=ap)
    compare_items(vm.fence_items, back.fence_items, sysid=sysid, mission_type=1, flavour=ap)
    compare_items(vm.rally_items, back.rally_items, sysid=sysid, mission_type=2, flavour=ap)


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_the_default_export_uploads_verified_to_three_vehicles(flavour, sitl_fleet, readme_flow):
    """Issue 20, finding 1: ``plan copter-3uav-v --seed 1`` exported for the autopilot (end action
    land) uploads, verified, to 3 real vehicles at once; each one's download is what it keeps."""
    fleet = sitl_fleet(flavour)
    folder = readme_flow.export(flavour, "land")
    r = readme_flow.run("upload", folder, *_connects(fleet.urls), "--timeout", "60", check=False)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count(" ok ") == 3 and "FAILED" not in r.stdout, r.stdout
    if flavour == "ardupilot":  # what ArduCopter drops is said, once per kind and vehicle
        for s in (1, 2, 3):
            assert f"warning: sysid {s} uav{s}: mission: ArduCopter does not keep the acceptance radius" in r.stdout
    else:
        assert "warning:" not in r.stdout, r.stdout
    for s, url in enumerate(fleet.urls, start=1):
        _compare_download(readme_flow, folder, flavour, url, s, f"back-{flavour}-uav{s}.plan")


@pytest.mark.parametrize("end_action", ["rtl", "loiter"])
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_every_end_action_uploads_verified(flavour, end_action, sitl_fleet, readme_flow):
    """The other end actions ``export`` writes (NAV_RETURN_TO_LAUNCH, NAV_LOITER_UNLIM; NAV_LAND is the
    default export's, above) as the last item, on vehicle 1: uploaded verified, read back as the
    autopilot keeps it."""
    fleet = sitl_fleet(flavour)
    folder = readme_flow.export(flavour, end_action)
    _m, vms = load_fleet_missions(readme_flow.root / folder)
    assert vms[0].items[-1].command == {"rtl": 20, "loiter": 17}[end_action]
    r = readme_flow.run("upload", folder, "--connect", fleet.urls[0], "--sysid", "1", "--timeout", "60", check=False)
    assert r.returncode == 0 and " ok " in r.stdout, r.stdout + r.stderr
    _compare_download(readme_flow, folder, flavour, fleet.urls[0], 1, f"back-{flavour}-{end_action}.plan")
