"""``gcs-planner fly`` against real autopilots (3 ArduCopter + 3 PX4 software-in-the-loop), both backends.

Run through the shipped rigs (``GCS_SITL_RIGS=/path/to/shared/sitl``, tests/sitl/rigs.py: homes at the
``copter-3uav-v`` plan's start slots) or your own SITL named by URL (docs/live.md, "Against a real
autopilot").  Each test flies both fleets at once when both are there, each with its own ``fly``.

* :func:`test_fly_the_plan_with_traffic_and_a_zone_update`: the embedded ``copter-3uav-v`` plan
  (seed 1) from its start slots, with a ground ADS-B feed on its own port (an intruder crossing the
  route at 5 m/s, 1 Hz, tslc 1, sysid 200; with the mavsdk backend the PX4 feed sends no HEARTBEAT
  from component 1, the ArduCopter feed sends one; with pymavlink the other way round) and a no-fly
  zone appended to ``--zones-updates`` late in the flight.  Every goal reached, no failsafe, the
  traffic seen (a finite separation, above the safety distance), no warning of a silent traffic link,
  no MAVSDK callback dropped, one replan that no vehicle broke (issue 20, finding 2, 3, the zone flow).
* :func:`test_fly_vehicles_already_flying`: a short flight ending in a hold, then a plan starting
  where they hover: continued from the air (no arm, no take-off); then a plan starting 40 m away:
  refused before anything moves, naming the state (finding 4).

Vehicles end landed away from home (the next test that needs them at home restarts the rig) or
flying (the harness restarts the rig after the test).
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gcs_planner.geo import enu_to_geodetic, geodetic_to_enu
from gcs_planner.link import open_link
from gcs_planner.plan import GeoOrigin, Plan
from gcs_planner.plan_file import read_plan, write_plan

pytestmark = pytest.mark.sitl
PLAN = Path(__file__).resolve().parents[1] / "dwa" / "data" / "copter-3uav-v-seed1.result.json"
FEED_PORT = {"px4": 14560, "ardupilot": 14570}  # UDP ports of the test's ADS-B feeds (the client: udpin)
FLY_TIMEOUT_S = 420


def _fleets(sitl_fleet) -> dict:
    """Every flavour available, its vehicles on their homes (the plan's start slots)."""
    out = {}
    for flavour in ("ardupilot", "px4"):
        try:
            out[flavour] = sitl_fleet(flavour, at_home=True)
        except pytest.skip.Exception:
            continue
    if not out:
        pytest.skip("no autopilot available")
    return out


def _fly_cmd(result: Path, urls: list[str], backend: str, flavour: str, *extra: str) -> list[str]:
    cmd = [sys.executable, "-m", "gcs_planner", "fly", str(result), "--backend", backend, "--flavour", flavour,
           "--connect-timeout", "60", "--quiet", *extra]
    for u in urls:
        cmd += ["--connect", u]
    return cmd


def _summary(record_parent: Path) -> dict:
    folders = sorted(p for p in record_parent.iterdir() if (p / "summary.json").is_file())
    assert folders, f"no flight record under {record_parent}"
    return json.loads((folders[-1] / "summary.json").read_text()) | {"folder": str(folders[-1])}


def _motion_urls(fleet) -> tuple[str, ...]:
    """Links the traffic feed watches for the flight's start: PX4's shared GCS port, or each
    ArduCopter's spare serial port (SERIAL2 = TCP 5763 + 10 i)."""
    if fleet.flavour == "px4":
        return ("udpin://127.0.0.1:14550",)
    from gcs_planner.link.url import parse_url

    return tuple(f"tcp://127.0.0.1:{parse_url(u).port + 3}" for u in fleet.urls)


def crossing_traffic_toml(plan: Plan, path: Path, *, t_cross_s: float, speed_mps: float = 5.0) -> Path:
    """One intruder crossing the route perpendicular to it at the formation's centre and altitude,
    at plan time ``t_cross_s`` (traffic time = plan time: the feed's clock starts with the motion)."""
    k = int(np.searchsorted(plan.times_s, t_cross_s))
    k = min(max(k, 1), len(plan.times_s) - 1)
    centre = plan.waypoints_m[:, k - 1:k + 1].mean(axis=(0, 1))
    leg = (plan.waypoints_m[:, k] - plan.waypoints_m[:, k - 1]).mean(axis=0)
    perp = np.array([-leg[1], leg[0], 0.0]) / max(1e-9, math.hypot(leg[0], leg[1]))
    start = centre - perp * speed_mps * t_cross_s
    vel = perp * speed_mps
    o = plan.origin
    path.write_text(
        f"[origin]\nlat_deg = {o.lat_deg!r}\nlon_deg = {o.lon_deg!r}\nalt_m = {o.alt_m!r}\n\n"
        f"[[obstacle]]\nicao = 0xABC001\ncallsign = \"INTRUDR1\"\nradius_m = 2.0\n"
        f"start_m = [{start[0]:.2f}, {start[1]:.2f}, {centre[2]:.2f}]\n"
        f"velocity_mps = [{vel[0]:.3f}, {vel[1]:.3f}, 0.0]\n", encoding="utf-8")
    return path


def _zone(plan: Plan, t_s: float) -> tuple[float, float, float]:
    """(x, y, radius) of a zone on the route ahead at plan time ``t_s``: across the middle of the
    formation's next leg, clear of every vehicle's path by its radius until shortly before."""
    k = int(np.searchsorted(plan.times_s, t_s)) + 1
    k = min(k, len(plan.times_s) - 2)
    c = plan.waypoints_m[:, k:k + 2, :2].mean(axis=(0, 1))
    return float(c[0]), float(c[1]), 8.0


def _start_unix_s(record_parent: Path, timeout_s: float) -> float:
    """UNIX time of the flight record's ``start`` event (the synchronized start), once it is there."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for ev in record_parent.glob("*/events.jsonl"):
            for line in ev.read_text().splitlines():
                if '"kind": "start"' in line:
                    return float(json.loads(line)["unix_s"])
        time.sleep(0.2)
    raise AssertionError(f"no synchronized start in {record_parent} within {timeout_s} s")


@pytest.mark.timeout(FLY_TIMEOUT_S + 400)
@pytest.mark.parametrize("backend", ["mavsdk", "pymavlink"])
def test_fly_the_plan_with_traffic_and_a_zone_update(backend, sitl_fleet, tmp_path):
    from sitl_mock.traffic_feed import ReceiverModel, TrafficSender

    fleets = _fleets(sitl_fleet)
    plan = read_plan(PLAN)
    t_zone = 0.6 * float(plan.times_s[-1])
    zx, zy, zr = _zone(plan, t_zone)
    procs, feeds, runs = {}, {}, {}
    try:
        for flavour, fleet in fleets.items():
            run = runs[flavour] = tmp_path / flavour
            run.mkdir()
            result = Path(shutil.copy(PLAN, run / "result.json"))
            traffic = crossing_traffic_toml(plan, run / "traffic.toml", t_cross_s=0.45 * float(plan.times_s[-1]))
            heartbeat = (flavour == "px4") != (backend == "mavsdk")  # mavsdk: PX4's feed has none
            feeds[flavour] = TrafficSender(traffic, FEED_PORT[flavour], model=ReceiverModel(rate_hz=1.0, tslc_s=1.0),
                                           sysid=200, compid=156 if heartbeat else 1, heartbeat=heartbeat,
                                           clock="motion", motion_urls=_motion_urls(fleet)).start()
            (run / "zones.toml").write_text("")
            cmd = _fly_cmd(result, fleet.urls + [f"udpin://127.0.0.1:{FEED_PORT[flavour]}"], backend, flavour,
                           "--on-arrival", "land", "--zones-updates", str(run / "zones.toml"),
                           "--record", str(run / "flights"), "--timeout", "300")
            procs[flavour] = subprocess.Popen(cmd, cwd=run, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                              env=dict(os.environ, MAVLINK20="1"))
        due = {f: _start_unix_s(run / "flights", 240.0) + t_zone for f, run in runs.items()}
        for flavour in sorted(due, key=due.get):  # the zone, late in each flight (plan time ~ t_zone)
            run = runs[flavour]
            time.sleep(max(0.0, due[flavour] - time.time()))
            (run / "zones.toml").write_text(f"[[nfz]]\nx_m = {zx:.2f}\ny_m = {zy:.2f}\nradius_m = {zr:.1f}\n"
                                            f"height_m = 1000.0\n")
        outs = {}
        for flavour, p in procs.items():
            try:
                out, err = p.communicate(timeout=FLY_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                p.kill()
                out, err = p.communicate()
            outs[flavour] = (p.returncode, out, err)
            print(f"\n--- fly {flavour} ({backend}):\n{out}\n{err}")
    finally:
        for f in feeds.values():
            f.close()
    for flavour, (rc, out, err) in outs.items():
        where = f"{flavour} + {backend}"
        assert rc == 0, f"{where}: exit {rc}\n{out}\n{err}"
        assert "Traceback" not in err
        s = _summary(runs[flavour] / "flights")
        vs = s["vehicles"]
        assert len(vs) == plan.n_vehicles and all(v["reached_goal"] for v in vs), (where, vs)
        assert all(v["failsafes"] == [] for v in vs), (where, [v["failsafes"] for v in vs])
        seps = [v["min_sep_traffic_m"] for v in vs]
        assert all(sep is not None and plan.safety_distance_m < sep < math.inf for sep in seps), (where, seps)
        assert not [w for w in s["warnings"] if "traffic link" in w], (where, s["warnings"])
        assert all(st.get("dropped_callbacks", 0) == 0 for st in s["link_stats"].values()), (where, s["link_stats"])
        assert feeds[flavour].n_sent > 0 and feeds[flavour].started
        assert "replan 1 (zone" in out and "feasible" in out, (where, out)
        _assert_outside_zone(Path(s["folder"]), plan, (zx, zy, zr), where)


def _assert_outside_zone(folder: Path, plan: Plan, zone: tuple[float, float, float], where: str) -> None:
    from gcs_planner.live.record import read_events, read_tracks

    t_added = min(e["t_plan_s"] for e in read_events(folder) if e["kind"] == "zone_added")
    x, y, r = zone
    for sid, tr in read_tracks(folder).items():
        after = np.asarray(tr["plan_t_s"], dtype=float) > t_added + 2.0  # 2 s to brake or turn
        d = np.hypot(np.asarray(tr["x_m"])[after] - x, np.asarray(tr["y_m"])[after] - y)
        assert d.size == 0 or d.min() > r, f"{where}: vehicle {sid} came {d.min():.1f} m from the zone's centre (r {r})"


# ------------------------------------------------------------------------------ already flying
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


def east_plan(homes: dict[int, tuple[float, float, float]], *, start_east_m: float = 0.0, leg_m: float = 30.0,
              speed_mps: float = 5.0) -> Plan:
    """Vehicle i from ``start_east_m`` east of its home, 10 + 5 i m up, ``leg_m`` further east."""
    sysids = tuple(sorted(homes))
    lat0, lon0, alt0 = homes[sysids[0]]
    origin = GeoOrigin(lat_deg=lat0, lon_deg=lon0, alt_m=alt0)
    start = geodetic_to_enu(np.array([homes[s] for s in sysids], dtype=float), origin).reshape(-1, 3)
    n = len(sysids)
    wp = np.zeros((n, 2, 3))
    wp[:, 0] = start + np.array([start_east_m, 0.0, 0.0])
    wp[:, 1] = wp[:, 0] + np.array([leg_m, 0.0, 0.0])
    wp[:, :, 2] = start[:, 2:3] + 10.0 + 5.0 * np.arange(n)[:, None]
    return Plan(scenario_name="sitl-east", origin=origin, waypoints_m=wp, times_s=np.array([0.0, leg_m / speed_mps]),
                safety_distance_m=3.0, speed_min_mps=0.0, speed_max_mps=speed_mps * 1.5, sysids=sysids)


def _run_all(cmds: dict[str, list[str]], cwd: Path) -> dict[str, tuple[int, str, str]]:
    procs = {f: subprocess.Popen(c, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 env=dict(os.environ, MAVLINK20="1")) for f, c in cmds.items()}
    out = {}
    for f, p in procs.items():
        try:
            o, e = p.communicate(timeout=FLY_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            p.kill()
            o, e = p.communicate()
        out[f] = (p.returncode, o, e)
        print(f"\n--- {' '.join(cmds[f][3:6])} {f}: exit {p.returncode}\n{o}\n{e}")
    return out


@pytest.mark.timeout(FLY_TIMEOUT_S + 300)
@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_fly_vehicles_already_flying(backend, sitl_fleet, tmp_path):
    fleets = _fleets(sitl_fleet)
    first, second, far = {}, {}, {}
    for flavour, fleet in fleets.items():
        homes = asyncio.run(_homes(fleet.urls, backend))
        assert len(homes) == len(fleet.urls), f"{flavour}: homes of {sorted(homes)} only"
        a = east_plan(homes)  # from home, 30 m east, hold there
        b = east_plan(homes, start_east_m=30.0)  # where a ends: continued from the air
        first[flavour] = write_plan(a, tmp_path / f"{flavour}-a.json")
        second[flavour] = write_plan(b, tmp_path / f"{flavour}-b.json")
        far[flavour] = write_plan(a, tmp_path / f"{flavour}-far.json")  # a again: its start is 60 m back
    urls = {f: fl.urls for f, fl in fleets.items()}
    got = _run_all({f: _fly_cmd(first[f], urls[f], backend, f, "--on-arrival", "hold", "--no-record")
                    for f in fleets}, tmp_path)
    for f, (rc, o, e) in got.items():
        assert rc == 0, f"{f}: first flight exit {rc}\n{o}\n{e}"
    got = _run_all({f: _fly_cmd(second[f], urls[f], backend, f, "--on-arrival", "hold", "--record",
                                str(tmp_path / f"rec-{f}")) for f in fleets}, tmp_path)
    for f, (rc, o, e) in got.items():
        assert rc == 0, f"{f}: the flight from the air: exit {rc}\n{o}\n{e}"
        s = _summary(tmp_path / f"rec-{f}")
        assert all(v["reached_goal"] and v["failsafes"] == [] for v in s["vehicles"]), (f, s["vehicles"])
        events = [json.loads(ln) for ln in (Path(s["folder"]) / "events.jsonl").read_text().splitlines() if ln]
        from_air = {e["sysid"] for e in events if e["kind"] == "airborne_at_start"}
        assert from_air == {v["sysid"] for v in s["vehicles"]}, (f, from_air)  # every vehicle: no take-off
    got = _run_all({f: _fly_cmd(far[f], urls[f], backend, f, "--no-record") for f in fleets}, tmp_path)
    for f, (rc, o, e) in got.items():
        assert rc == 7, f"{f}: a plan starting 30 m away must be refused (exit 7), got {rc}\n{o}\n{e}"
        assert "is already flying (armed, in air" in e and "from its start node" in e, (f, e)
        assert "Traceback" not in e
