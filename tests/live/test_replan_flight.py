"""In-flight replanning through sitl_mock with a real client: a no-fly zone appended to the zones
file ``fly --zones-updates`` watches, mid-flight, across two vehicles' remaining paths; the loop
replans in a worker, switches every vehicle at one instant, and they reach their goals without
entering the zone.  Ports 28400-28499 (this file's range); every wait is bounded."""

from __future__ import annotations

import asyncio
import os

os.environ.setdefault("MAVLINK20", "1")

import numpy as np

from gcs_planner.link import open_link
from gcs_planner.live.loop import LiveConfig, LiveLoop
from gcs_planner.live.record import open_recorder, read_events
from gcs_planner.plan_file import read_plan
from sitl_mock.fleet import MockFleet
from .helpers import FAST, Sampler, homes_for, lanes_plan

ZONE = (38.0, -7.5, 8.0)  # x, y, radius [m]: across lanes y = -15 and y = 0 (lane y = +15 stays clear)


def _write_atomic(path, text):
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


# a U opening east across the same two lanes (y = -15 in its south arm, y = 0 in its north arm)
U_ZONE = ((30.0, -17.0), (46.0, -17.0), (46.0, -12.0), (36.0, -12.0), (36.0, -4.0), (46.0, -4.0), (46.0, 2.0),
          (30.0, 2.0))


def _plan():
    return lanes_plan(3, length_m=60.0, speed_mps=6.0, spacing_m=15.0, alt_m=4.0, safety_m=5.0)


def test_zone_from_the_watched_file_is_replanned_around(tmp_path):
    plan = _plan()
    zx, zy, zr = ZONE
    # the zone really lies across two lanes' remaining paths
    t = np.linspace(0, plan.arrival_time_s, 400)
    d = np.hypot(plan.position_at(t)[..., 0] - zx, plan.position_at(t)[..., 1] - zy).min(axis=1)
    assert (d < zr).sum() == 2
    text = f"[[nfz]]\nx_m = {zx}\ny_m = {zy}\nradius_m = {zr}\nheight_m = 100.0\n"
    report, loop, smp, folder, events, t_added = _fly(tmp_path, plan, text, 28400)
    # the flight record got the zone and the replan too (the loop feeds the recorder and the callback)
    recorded = [e["kind"] for e in read_events(folder)]
    assert "zone_added" in recorded and "replan" in recorded, recorded
    assert report.all_arrived and not report.interrupted
    kinds = [k for k, *_ in events]
    assert "zone_added" in kinds and "replan" in kinds, kinds
    ev = next(f for k, _, _, f in events if k == "replan")
    assert "file zones.toml" in ev["reason"] and ev["feasible"]
    # the new plan was written next to the flight as a result file the tools read back
    new = read_plan(ev["plan_file"])
    assert len(new.nfz) == 1 and new.times_s[0] > 0 and loop.plan.times_s[0] == new.times_s[0]
    # ground truth at the mock: nobody inside the zone after it appeared, nobody too close
    keep = [i for i, ts in enumerate(smp.s.t) if ts >= t_added[0]]
    e = np.array([smp.s.enu[i] for i in keep])  # (T, M, 3)
    assert np.hypot(e[..., 0] - zx, e[..., 1] - zy).min() >= zr
    vv, _ = smp.min_separations()
    assert vv > plan.safety_distance_m
    # the vehicles followed the new plan: it keeps out of the zone, and so did they
    assert new.success and new.metrics["nfz_crossings"] == 0


def test_polygon_zone_from_the_watched_file_is_replanned_around(tmp_path):
    from gcs_planner.model.polygons import points_inside, polygon_set
    from gcs_planner.plan import PolygonZoneM

    plan = _plan()
    zone = PolygonZoneM(outer_m=U_ZONE, ceiling_m=100.0, name="u")
    ps = polygon_set([zone])
    t = np.linspace(0, plan.arrival_time_s, 400)
    assert points_inside(plan.position_at(t), ps)[..., 0].any(axis=1).sum() == 2  # across two lanes
    pts = ", ".join(f"[{x}, {y}]" for x, y in U_ZONE)
    text = f'[[nfz_polygon]]\nname = "u"\npoints_m = [{pts}]\nceiling_m = 100.0\n'
    report, loop, smp, folder, events, t_added = _fly(tmp_path, plan, text, 28410)
    assert report.all_arrived and not report.interrupted
    ev = next(f for k, _, _, f in events if k == "replan")
    assert ev["feasible"] and ev["n_zones"] == 1
    new = read_plan(ev["plan_file"])
    assert new.polygons == (zone,) and new.success and new.metrics["polygon_crossings"] == 0
    # ground truth at the mock: nobody inside the prism after it appeared, nobody too close
    keep = [i for i, ts in enumerate(smp.s.t) if ts >= t_added[0]]
    e = np.array([smp.s.enu[i] for i in keep])  # (T, M, 3)
    assert not points_inside(e, ps).any()
    vv, _ = smp.min_separations()
    assert vv > plan.safety_distance_m


def _fly(tmp_path, plan, zone_text, base_port):
    """Fly ``plan`` through a mock fleet at ``base_port`` (GCS at + 5); ``zone_text`` is written to
    the watched zones file at plan time 1.5 s.  (report, loop, sampler, record folder, events,
    [monotonic time the zone was taken])."""
    zones = tmp_path / "zones.toml"
    _write_atomic(zones, "# zones appear here\n")
    events = []
    t_added = []

    def on_event(kind, t_plan_s, sysid, **fields):
        events.append((kind, t_plan_s, sysid, fields))

    async def main():
        with MockFleet(n_vehicles=3, flavour="px4", base_port=base_port, gcs_port=base_port + 5,
                       homes=homes_for(plan), arm_delay_s=0.5, clock=FAST) as fleet:
            link = open_link(fleet.gcs_url(), "pymavlink", clock=FAST)
            await link.open(timeout_s=5.0)
            try:
                rec = open_recorder(tmp_path / "flights", plan, meta={"test": "replan"}, clock=FAST)
                loop = LiveLoop(plan, {s: link for s in plan.vehicle_sysids}, LiveConfig(), zones_file=zones,
                                replan_dir=tmp_path, on_event=on_event, recorder=rec, clock=FAST)

                async def drop_zone():
                    while loop.t_plan_s < 1.5:
                        await FAST.sleep(0.05)
                    _write_atomic(zones, zone_text)
                    while not any(k == "zone_added" for k, *_ in events):
                        await FAST.sleep(0.02)
                    t_added.append(FAST.now_s())  # the Sampler's clock

                with Sampler(fleet, plan, period_s=0.05) as smp:
                    task = asyncio.create_task(drop_zone())
                    try:
                        report = await asyncio.wait_for(loop.run(), timeout=90.0)
                    finally:
                        task.cancel()
                        rec.close(vehicles=[])
                return report, loop, smp, rec.folder
            finally:
                await link.close()

    report, loop, smp, folder = asyncio.run(main())
    return report, loop, smp, folder, events, t_added
