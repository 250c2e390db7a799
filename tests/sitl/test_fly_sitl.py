"""``gcs-planner fly`` against real autopilots (ArduCopter / PX4 software-in-the-loop), both backends.

Run (see docs/live.md, "Against a real autopilot"):

    GCS_SITL=1 GCS_SITL_PX4=udpin://127.0.0.1:14540,udpin://127.0.0.1:14541 \\
        .venv/bin/python -m pytest -q -p no:cacheprovider tests/sitl/test_fly_sitl.py

The plan is built from the vehicles' own homes (read over the link first): vehicle i climbs to
10 + 5 i m above its home and flies 40 m east at 5 m/s, so vehicles started on the same spot are
vertically apart.  Skips cleanly when no autopilot is named; CI does not run it.
"""

from __future__ import annotations

import asyncio
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from gcs_planner.geo import geodetic_to_enu
from gcs_planner.link import open_link
from gcs_planner.plan import GeoOrigin, Plan
from gcs_planner.plan_file import write_plan

LEG_M, SPEED_MPS = 40.0, 5.0


async def _homes(urls: list[str], backend: str, timeout_s: float = 60.0) -> dict[int, tuple[float, float, float]]:
    """sysid -> home (lat, lon, alt AMSL) of every autopilot heard on ``urls`` (bounded wait)."""
    links = [open_link(u, backend) for u in urls]
    for lk in links:
        await lk.open(timeout_s=10.0)
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            homes = {}
            for lk in links:
                for s in lk.vehicles():
                    t = lk.telemetry(s)
                    if t is not None and t.home_ok and math.isfinite(t.home_lat_deg):
                        homes[s] = (t.home_lat_deg, t.home_lon_deg, t.home_alt_amsl_m)
            if homes and len(homes) >= len(urls) or time.monotonic() > deadline:
                return homes
            await asyncio.sleep(0.2)
    finally:
        for lk in links:
            await lk.close()


def _plan(homes: dict[int, tuple[float, float, float]]) -> Plan:
    sysids = tuple(sorted(homes))
    lat0, lon0, alt0 = homes[sysids[0]]
    origin = GeoOrigin(lat_deg=lat0, lon_deg=lon0, alt_m=alt0)
    start = geodetic_to_enu(np.array([homes[s] for s in sysids], dtype=float), origin).reshape(-1, 3)
    n = len(sysids)
    wp = np.zeros((n, 2, 3))
    wp[:, 0] = start
    wp[:, 1] = start + np.array([LEG_M, 0.0, 0.0])
    wp[:, :, 2] = start[:, 2:3] + 10.0 + 5.0 * np.arange(n)[:, None]
    return Plan(scenario_name="sitl-east", origin=origin, waypoints_m=wp, times_s=np.array([0.0, LEG_M / SPEED_MPS]),
                safety_distance_m=3.0, speed_min_mps=0.0, speed_max_mps=SPEED_MPS * 1.5, sysids=sysids)


@pytest.mark.sitl
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_fly_reaches_every_goal_on_real_autopilots(tmp_path, flavour, backend, sitl_urls):
    urls = sitl_urls(flavour)
    homes = asyncio.run(_homes(urls, backend))
    assert homes, f"no autopilot with a home on {urls}"
    plan = _plan(homes)
    result = write_plan(plan, tmp_path / "result.json")
    cmd = [sys.executable, "-m", "gcs_planner", "fly", str(result), "--backend", backend, "--flavour", flavour,
           "--on-arrival", "hold", "--connect-timeout", "60", "--quiet"]
    for u in urls:
        cmd += ["--connect", u]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=dict(os.environ, MAVLINK20="1"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("sysid ")]
    assert len(lines) == len(homes), proc.stdout
    assert all("goal reached" in ln and "failsafes 0" in ln for ln in lines), proc.stdout
    assert "Traceback" not in proc.stderr
