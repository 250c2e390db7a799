"""What the flight record costs the live loop's thread: one LoopSampler poll (M vehicles, each with a
new position) and one tlog tap call, measured on stand-ins (no sockets).  Prints; never passes or fails.

    PYTHONPATH=. python benchmarks/bench_record.py [--vehicles 7] [--polls 2000]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from gcs_planner.geo import enu_to_geodetic
from gcs_planner.live.record import FlightRecorder, LoopSampler
from gcs_planner.live.run import VehicleRun
from gcs_planner.live.state import VehicleState, VehicleStateMachine
from gcs_planner.plan import GeoOrigin, Plan
from tests.live.helpers import StandInLink


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--vehicles", type=int, default=7)
    ap.add_argument("--polls", type=int, default=2000)
    a = ap.parse_args()
    m = a.vehicles
    origin = GeoOrigin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
    wp = np.zeros((m, 3, 3))
    wp[:, :, 0] = [0.0, 50.0, 100.0]
    wp[:, :, 1] = np.arange(m)[:, None] * 10.0
    plan = Plan(scenario_name="bench", origin=origin, waypoints_m=wp, times_s=np.array([0.0, 10.0, 20.0]))
    link = StandInLink(tuple(float(c) for c in enu_to_geodetic(np.array([10.0, 20.0, 5.0]), origin).reshape(3)))
    runs = []
    for i, s in enumerate(plan.vehicle_sysids):
        sm = VehicleStateMachine(sysid=s)
        for st in (VehicleState.CONNECTED, VehicleState.HEALTHY, VehicleState.ARMED, VehicleState.AIRBORNE,
                   VehicleState.OFFBOARD, VehicleState.FOLLOWING):
            sm.to(st, 0.0)
        runs.append(VehicleRun(index=i, sysid=s, link=link, sm=sm, goal_m=wp[i, -1], streaming=True))

    class Loop:
        t_plan_s, started, traffic_links = 1.0, True, (link,)

    Loop.runs = runs
    with tempfile.TemporaryDirectory() as tmp:
        rec = FlightRecorder(Path(tmp) / "r", plan).open()
        smp = LoopSampler(Loop, rec)
        smp.poll()
        t0 = time.perf_counter()
        for k in range(a.polls):
            link.t += 0.05
            Loop.t_plan_s += 0.05
            smp.poll()
        dt_poll = (time.perf_counter() - t0) / a.polls
        tap = rec.tlog_tap("link1")
        frame = bytes(40)
        t0 = time.perf_counter()
        for _ in range(20000):
            tap(time.time(), frame)
        dt_tap = (time.perf_counter() - t0) / 20000
        t0 = time.perf_counter()
        rec.close()
        dt_close = time.perf_counter() - t0
        rows = rec.counts.get("vehicle_1.csv", 0)
    print(f"{m} vehicles: one poll (a new position for each) {dt_poll * 1e6:.0f} us on the loop's thread "
          f"({dt_poll * 1e6 / m:.0f} us per vehicle; at 50 polls/s {dt_poll * 50 * 100:.1f} % of a core)")
    print(f"one tlog tap call {dt_tap * 1e6:.2f} us; rows of vehicle 1: {rows}; dropped {rec.dropped}; "
          f"writer drained the rest in {dt_close:.2f} s at close")


if __name__ == "__main__":
    main()
