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
from .helpers import Sampler, homes_for, lanes_plan

ZONE = (38.0, -7.5, 8.0)  # x, y, radius [m]: across lanes y = -15 and y = 0 (lane y = +15 stays clear)


def _write_atomic(path, text):
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def test_zone_from_the_watched_file_is_replanned_around(tmp_path):
    plan = lanes_plan(3, length_m=60.0, speed_mps=6.0, spacing_m=15.0, alt_m=4.0, safety_m=5.0)
    zx, zy, zr = ZONE
    # the zone really lies across two lanes' remaining paths
    t = np.linspace(0, plan.arrival_time_s, 400)
    d = np.hypot(plan.position_at(t)[..., 0] - zx, plan.position_at(t)[..., 1] - zy).min(axis=1)
    assert (d < zr).sum() == 2
    zones = tmp_path / "zones.toml"
    _write_atomic(zones, "# zones appear here\n")
    events = []
    t_added = []

    def on_event(kind, t_plan_s, sysid, **fields):
        events.append((kind, t_plan_s, sysid, fields))

    async def main():
        with MockFleet(n_vehicles=3, flavour="px4", base_port=28400, gcs_port=28405, homes=homes_for(plan),
                       arm_delay_s=0.5) as fleet:
            link = open_link(fleet.gcs_url(), "pymavlink")
            await link.open(timeout_s=5.0)
            try:
                rec = open_recorder(tmp_path / "flights", plan, meta={"test": "replan"})
                loop = LiveLoop(plan, {s: link for s in plan.vehicle_sysids}, LiveConfig(), zones_file=zones,
                                replan_dir=tmp_path, on_event=on_event, recorder=rec)

                async def drop_zone():
                    while loop.t_plan_s < 1.5:
                        await asyncio.sleep(0.05)
                    _write_atomic(zones, f"[[nfz]]\nx_m = {zx}\ny_m = {zy}\nradius_m = {zr}\nheight_m = 100.0\n")
                    while not any(k == "zone_added" for k, *_ in events):
                        await asyncio.sleep(0.02)
                    t_added.append(__import__("time").monotonic())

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
