"""``gcs-planner fly``: Ctrl-C over a real flight (subprocess, SIGINT) and one-line errors (in-process)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from typer.testing import CliRunner

from gcs_planner.cli.app import app
from gcs_planner.plan_file import write_plan
from sitl_mock.fleet import MockFleet
from sitl_mock.modes import Px4Mode
from .helpers import ensure_avoidance_param, homes_for, lanes_plan


def test_ctrl_c_lands_every_vehicle_and_exits_130(tmp_path):
    plan = lanes_plan(2, length_m=60.0, speed_mps=6.0, spacing_m=12.0, alt_m=4.0)
    result = write_plan(plan, tmp_path / "result.json")
    with MockFleet(n_vehicles=2, flavour="px4", base_port=22060, homes=homes_for(plan), arm_delay_s=0.5) as fleet:
        ensure_avoidance_param(fleet, "px4", 0.0)
        cmd = [sys.executable, "-m", "gcs_planner", "fly", str(result), "--connect", fleet.url(1),
               "--connect", fleet.url(2), "--backend", "pymavlink", "--on-stop", "land", "--connect-timeout", "10"]
        env = dict(os.environ, MAVLINK20="1")
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        try:
            v1, v2 = fleet.vehicle(1), fleet.vehicle(2)
            fleet.wait_until(lambda: all(v.mode is Px4Mode.OFFBOARD and v.setpoint_rate_hz(1.0) >= 10.0
                                         and abs(v.velocity_ned_mps[1]) > 2.0 for v in (v1, v2)),
                             timeout_s=40.0, what="both vehicles following in OFFBOARD")
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=20.0)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        modes = [v1.mode, v2.mode]
    assert proc.returncode == 130, err
    assert modes == [Px4Mode.LAND, Px4Mode.LAND]  # --on-stop land
    assert "interrupted" in err and "Traceback" not in err
    assert out.count("goal NOT reached") == 2  # the per-vehicle summary still printed
    assert "sp=" in err  # plain status lines on a non-terminal stderr


@pytest.mark.parametrize("args, code, text", [
    (["--backend", "grpc"], 3, "unknown backend"),
    (["--on-arrival", "circle"], 3, "on-arrival"),
    (["--connect-timeout", "0.5"], 5, "sysid"),  # nobody there: LinkTimeout naming the vehicle
])
def test_fly_errors_are_one_line_with_exit_codes(tmp_path, args, code, text):
    result = write_plan(lanes_plan(1), tmp_path / "result.json")
    r = CliRunner().invoke(app, ["fly", str(result), "--connect", "udpin://127.0.0.1:22070", "--quiet", *args])
    assert r.exit_code == code, r.output
    assert text in r.output and "Traceback" not in r.output
