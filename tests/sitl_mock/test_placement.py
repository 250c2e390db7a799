"""``gcs-planner mock --plan``: vehicle i on the ground under the plan's start slot i, with the plan's
sysid, from a ``result.json`` or an export's ``fleet.json``; checked at the mock and over a real
pymavlink link (its GLOBAL_POSITION_INT).  Ports 27800-27899."""

from __future__ import annotations

import os
import subprocess
import sys
import time

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
import pytest
from pymavlink import mavutil
from typer.testing import CliRunner

from gcs_planner.cli.app import app
from gcs_planner.geo import geodetic_to_enu
from gcs_planner.plan import GeoOrigin, Plan
from gcs_planner.plan_file import write_plan
from sitl_mock.fleet import MockFleet
from sitl_mock.placement import placement_from_file

ORIGIN = GeoOrigin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)


def _plan(sysids=None) -> Plan:
    wp = np.zeros((3, 3, 3))
    wp[:, :, 0] = [0.0, 30.0, 60.0]
    wp[:, :, 1] = np.array([-20.0, 0.0, 20.0])[:, None]
    wp[:, :, 2] = 6.0
    return Plan(scenario_name="placement", origin=ORIGIN, waypoints_m=wp, times_s=np.array([0.0, 5.0, 10.0]),
                safety_distance_m=5.0, speed_min_mps=0.0, speed_max_mps=9.0, sysids=sysids)


def _enu(homes) -> np.ndarray:
    return geodetic_to_enu(np.asarray(homes, float), ORIGIN).reshape(-1, 3)


def test_result_json_places_each_vehicle_under_its_start_slot(tmp_path):
    plan = _plan(sysids=(4, 5, 6))
    placed = placement_from_file(write_plan(plan, tmp_path / "result.json"))
    assert placed.sysid_base == 4 and placed.n_vehicles == 3
    enu = _enu(placed.homes)
    np.testing.assert_allclose(enu[:, :2], plan.waypoints_m[:, 0, :2], atol=0.05)
    np.testing.assert_allclose(enu[:, 2], 0.0, atol=0.05)  # on the ground (no terrain: the origin's altitude)


def test_fleet_json_places_each_vehicle_at_its_exported_home(tmp_path):
    plan = _plan()
    result = write_plan(plan, tmp_path / "result.json")
    res = CliRunner().invoke(app, ["export", str(result), "--dir", str(tmp_path / "m"), "--flavour", "px4"])
    assert res.exit_code == 0, res.output
    placed = placement_from_file(tmp_path / "m")  # the folder: its fleet.json
    enu = _enu(placed.homes)
    np.testing.assert_allclose(enu[:, :2], plan.waypoints_m[:, 0, :2], atol=0.05)
    assert placed.sysid_base == 1


def test_sysids_the_mock_cannot_number_are_one_line_errors(tmp_path):
    result = write_plan(_plan(sysids=(1, 3, 4)), tmp_path / "result.json")
    res = CliRunner().invoke(app, ["mock", "--plan", str(result), "--duration", "0.1"])
    assert res.exit_code == 4 and "consecutively" in res.output and "Traceback" not in res.output
    res = CliRunner().invoke(app, ["mock", "--plan", str(tmp_path / "missing.json"), "--duration", "0.1"])
    assert res.exit_code == 4 and "missing.json" in res.output
    ok = write_plan(_plan(), tmp_path / "ok.json")
    res = CliRunner().invoke(app, ["mock", "--plan", str(ok), "--vehicles", "2", "--duration", "0.1"])
    assert res.exit_code == 3 and "the plan has 3 vehicles" in res.output


def test_mock_cli_with_plan_reports_positions_at_the_start_slots(tmp_path):
    plan = _plan(sysids=(2, 3, 4))
    result = write_plan(plan, tmp_path / "result.json")
    port = 27800
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port + 1}", source_system=255)  # the second vehicle's link
    proc = subprocess.Popen([sys.executable, "-m", "gcs_planner", "mock", "--plan", str(result), "--base-port",
                             str(port), "--duration", "20"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ, MAVLINK20="1"))
    try:
        deadline, msg = time.monotonic() + 15.0, None
        while time.monotonic() < deadline:
            m = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=0.5)
            if m is not None and m.get_srcSystem() == 3:
                msg = m
                break
        assert msg is not None, "no GLOBAL_POSITION_INT from sysid 3 (the plan's second vehicle) on its link"
        enu = _enu([(msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1e3)])[0]
        np.testing.assert_allclose(enu[:2], plan.waypoints_m[1, 0, :2], atol=0.1)
    finally:
        proc.terminate()
        proc.communicate(timeout=10)
        conn.close()


def test_the_fleet_api_takes_the_placement(tmp_path):
    placed = placement_from_file(write_plan(_plan(), tmp_path / "result.json"))
    with MockFleet(n_vehicles=placed.n_vehicles, base_port=27810, homes=placed.homes,
                   sysid_base=placed.sysid_base) as fleet:
        enu = _enu([fleet.vehicle(s).geodetic_now() for s in (1, 2, 3)])
    np.testing.assert_allclose(enu[:, :2], _plan().waypoints_m[:, 0, :2], atol=0.05)
