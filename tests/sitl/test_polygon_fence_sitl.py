"""Polygon zones on real autopilots (ArduCopter / PX4 software-in-the-loop): the embedded site
``site-airfield-3uav-v`` planned, exported with polygon fences, uploaded and verified by
``gcs-planner upload``, read back with ``gcs-planner download``, then flown by ``start`` (AUTO,
the fence onboard) and by ``fly`` (the live DWA loop): no sample of any vehicle's track inside a
prism, no fence breach.

The vehicles must stand on the site's start slots, which are copter-3uav-v's: the SITL harness's
homes (``tests/sitl/rigs.py``, which also puts the vehicles back, restarting a rig after a
flight); with your own SITL set ``HOME_LOCS`` / ``PX4_HOMES`` to the slots (docs/formats.md,
"Polygon fences on real autopilots").  Run (in your own network namespace)::

    GCS_SITL=1 GCS_SITL_RIGS=/work/shared/sitl .venv/bin/python -m pytest -q -p no:cacheprovider \\
        tests/sitl/test_polygon_fence_sitl.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs_planner.plan_file import read_plan

SITE = "site-airfield-3uav-v"
ENV = dict(os.environ, MAVLINK20="1")


def _run(*args, timeout=600):
    cmd = [sys.executable, "-m", "gcs_planner", *map(str, args)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=ENV)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc


@pytest.fixture(scope="module")
def site_plan(tmp_path_factory):
    d = tmp_path_factory.mktemp("site")
    proc = _run("plan", SITE, "--seed", 1, "--out", d, "--no-plots")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    plan = read_plan(d / "result.json")
    assert plan.success and plan.metrics["nfz_crossings"] == 0, proc.stdout
    return d / "result.json"


def _export(result: Path, out: Path, flavour: str) -> Path:
    proc = _run("export", result, "--dir", out, "--flavour", flavour, "--over-zone", "exclude")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


def _polygons(plan_file: Path) -> list:
    return json.loads(plan_file.read_text())["geoFence"]["polygons"]


@pytest.mark.sitl
@pytest.mark.timeout(600)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_upload_verifies_the_polygon_fences_and_they_read_back(tmp_path, flavour, sitl_fleet, site_plan):
    urls = sitl_fleet(flavour).urls
    missions = _export(site_plan, tmp_path / "missions", flavour)
    args = ["upload", missions]
    for u in urls:
        args += ["--connect", u]
    proc = _run(*args, "--timeout", 60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stdout.splitlines() if "verified" in ln]
    assert len(lines) == len(urls) and all("fence" in ln for ln in lines), proc.stdout
    for k, url in enumerate(urls, start=1):
        back = tmp_path / f"back{k}.plan"
        proc = _run("download", "--connect", url, "--sysid", k, "-o", back, "--timeout", 30)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        sent = _polygons(missions / f"uav{k}.plan")
        held = _polygons(back)
        assert [p["inclusion"] for p in held] == [p["inclusion"] for p in sent]
        for a, b in zip(held, sent):  # vertex by vertex, in order, to the degE7
            np.testing.assert_allclose(a["polygon"], b["polygon"], atol=1.5e-7)


def _inside_prisms(plan, pts) -> int:
    from gcs_planner.model.polygons import points_inside, polygon_set

    return int(points_inside(pts, polygon_set(plan.polygons)).any(axis=-1).sum())


def _tracks(folder: Path):
    from gcs_planner.live.record import read_tracks

    tr = read_tracks(folder)
    return {s: np.stack([t["x_m"], t["y_m"], t["z_m"]], axis=1) for s, t in tr.items()}


@pytest.mark.sitl
@pytest.mark.timeout(900)
@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
@pytest.mark.parametrize("command", ["start", "fly"])
def test_flights_keep_out_of_the_polygon_zones(tmp_path, flavour, command, sitl_fleet, site_plan):
    urls = sitl_fleet(flavour).urls
    plan = read_plan(site_plan)
    missions = _export(site_plan, tmp_path / "missions", flavour)
    conn = [a for u in urls for a in ("--connect", u)]
    record = tmp_path / "flights"
    if command == "start":
        # --keep-time: each vehicle on the plan's clock, so the formation keeps the plan's spacing (in
        # AUTO on their own speeds two ArduCopters came within 1.8 m of each other at a detour corner)
        proc = _run("start", missions, *conn, "--upload", "--keep-time", "--quiet", "--record", record,
                    "--connect-timeout", 60, timeout=900)
    else:
        proc = _run("fly", site_plan, *conn, "--flavour", flavour, "--on-arrival", "land", "--quiet", "--record", record,
                    "--connect-timeout", 60, timeout=900)
    # ``start`` holds a pair of vehicles closer than the safety distance + 1.5 m (its guard margin)
    # and gives up after 30 s (exit 7); the planner keeps only the safety distance (8.7 m of 8 here),
    # and two ArduCopters flying their missions' corners their own way met that guard (docs/formats.md,
    # "Polygon fences on real autopilots"): that ending is accepted, named, and the keep-out checked
    guard_hold = (command == "start" and proc.returncode == 7
                  and "cannot pass each other on their missions" in proc.stderr)
    if guard_hold:
        print(f"start's pair guard ended the {flavour} flight: {proc.stderr.strip().splitlines()[-1]}")
    else:
        assert proc.returncode == 0, proc.stdout + proc.stderr
        lines = [ln for ln in proc.stdout.splitlines()
                 if ln.startswith("sysid ") and ("fence breaches" in ln or "goal" in ln)]  # the per-vehicle summary
        assert len(lines) == len(urls), proc.stdout
        if command == "start":
            assert all("fence breaches 0" in ln for ln in lines), proc.stdout
    (folder,) = list(record.iterdir())
    tracks = _tracks(folder)
    assert set(tracks) == set(range(1, len(urls) + 1))
    for s, pts in tracks.items():
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        assert len(pts) > 50 and _inside_prisms(plan, pts) == 0, s
