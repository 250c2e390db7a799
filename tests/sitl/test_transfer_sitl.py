"""`gcs-planner upload` (verified) and `download` through the CLI against real autopilots (SITL).

For each autopilot named in GCS_SITL_ARDUPILOT / GCS_SITL_PX4 (tests/sitl/conftest.py): read its
sysid and home, plan a short mission around that home (fractional altitudes, a 2.5-s hold, an
acceptance radius, a speed change, a no-fly-zone fence circle, a rally point at the goal), export
it for the autopilot's flavour, upload it with the CLI (exit 0, every vehicle ok; on ArduCopter
the warnings name the fields it drops), then download it with the CLI and compare with what that
autopilot keeps (mission_io.storage).  Skipped unless an autopilot is named.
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
def test_cli_upload_verified_then_download(flavour, sitl_urls, tmp_path):
    for i, url in enumerate(sitl_urls(flavour)):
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
