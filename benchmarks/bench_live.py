"""Live-loop bar: 7 vehicles at once against sitl_mock, setpoint rate measured at the mock.

    python benchmarks/bench_live.py [--vehicles 7] [--backend pymavlink|mavsdk] [--flavour px4|ardupilot]
                                    [--rate-hz 15] [--length-m 80] [--port 22500] [--own-links] [--record]

Flies a copter-scale lanes plan (one shared GCS link carrying every sysid, or with ``--own-links`` one
link per vehicle as PX4 SITL's 14540 + i) with the DWA, optionally writing a flight record with a
.tlog per link (``--record``, into a temporary folder), and prints,
for the time every vehicle was following: each vehicle's setpoint rate at the mock (mean and the
lowest 1-s window), the loop's own measured rate, and the CPU share of the process split by thread
(GCS event loop, DWA worker, mock, other = MAVSDK's C++ threads) from /proc (Linux).
Measures and prints; never passes or fails.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import os
import sys
import threading
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from gcs_planner.link import open_link  # noqa: E402
from gcs_planner.live.loop import LiveConfig, LiveLoop  # noqa: E402
from gcs_planner.live.state import VehicleState  # noqa: E402
from sitl_mock.fleet import MockFleet  # noqa: E402
from tests.live.helpers import ensure_avoidance_param, homes_for, lanes_plan  # noqa: E402

TICKS = os.sysconf("SC_CLK_TCK")


def thread_cpu_s() -> dict[int, float]:
    """native thread id -> CPU seconds (user + system) of this process's threads."""
    out = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/stat") as fh:
                f = fh.read().rsplit(")", 1)[1].split()
            out[int(tid)] = (int(f[11]) + int(f[12])) / TICKS
        except (FileNotFoundError, IndexError, ValueError):
            pass
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=7)
    ap.add_argument("--backend", default="pymavlink", choices=("pymavlink", "mavsdk"))
    ap.add_argument("--flavour", default="px4", choices=("px4", "ardupilot"))
    ap.add_argument("--rate-hz", type=float, default=15.0)
    ap.add_argument("--length-m", type=float, default=80.0)
    ap.add_argument("--port", type=int, default=22500)
    ap.add_argument("--own-links", action="store_true", help="one link per vehicle (else the shared GCS link)")
    ap.add_argument("--record", action="store_true", help="write a flight record (tracks, events, a tlog per link)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")

    n = args.vehicles
    plan = lanes_plan(n, length_m=args.length_m, speed_mps=6.0, spacing_m=10.0, alt_m=4.0)
    ids: dict[str, int] = {"gcs loop": threading.get_native_id()}
    windows: list[list[float]] = []
    cpu: dict[str, float] = {}

    with MockFleet(n_vehicles=n, flavour=args.flavour, base_port=args.port, gcs_port=args.port + 50,
                   homes=homes_for(plan), arm_delay_s=0.5) as fleet:
        ensure_avoidance_param(fleet, args.flavour, 0.0)
        ids["mock"] = next(t.native_id for t in threading.enumerate() if t.name == "sitl_mock")

        async def run():
            import tempfile

            from gcs_planner.live.record import open_recorder

            urls = [fleet.url(s) for s in plan.vehicle_sysids] if args.own_links else [fleet.gcs_url()]
            links = [open_link(u, args.backend) for u in urls]
            rec = open_recorder(tempfile.mkdtemp(prefix="bench-live-"), plan) if args.record else None
            for k, lk in enumerate(links):
                if rec is not None:
                    lk.set_raw_tap(rec.tlog_tap(f"link{k + 1}"))
                await lk.open(timeout_s=5.0)
            mapping = {s: links[i if args.own_links else 0] for i, s in enumerate(plan.vehicle_sysids)}
            loop = LiveLoop(plan, mapping, LiveConfig(rate_hz=args.rate_hz), recorder=rec)

            async def measure():
                while not (loop.started and loop.t_plan_s > 1.5):
                    await asyncio.sleep(0.05)
                ids["dwa worker"] = loop._pool.submit(threading.get_native_id).result()
                c0, w0 = thread_cpu_s(), time.monotonic()
                sent0 = [v.n_sent for v in loop.runs]
                c1, w1, sent1 = c0, w0, sent0
                while all(v.sm.state is VehicleState.FOLLOWING for v in loop.runs):
                    windows.append([fleet.vehicle(s).setpoint_rate_hz(1.0) for s in plan.vehicle_sysids])
                    c1, w1, sent1 = thread_cpu_s(), time.monotonic(), [v.n_sent for v in loop.runs]
                    await asyncio.sleep(0.25)
                wall = w1 - w0
                named = set(ids.values())
                for name, tid in ids.items():
                    cpu[name] = (c1.get(tid, 0.0) - c0.get(tid, 0.0)) / wall
                cpu["other"] = sum(c1[t] - c0.get(t, 0.0) for t in c1 if t not in named) / wall
                cpu["loop_rate"] = float(np.mean([(s1 - s0) / wall for s1, s0 in zip(sent1, sent0)]))
                cpu["wall"] = wall

            m = asyncio.create_task(measure())
            try:
                report = await loop.run()
            finally:
                for lk in links:
                    await lk.close()
                if rec is not None:
                    rec.close()
                    cpu["record"] = str(rec.folder)
            await asyncio.wait_for(m, 5.0)
            return report

        report = asyncio.run(run())

    w = np.array(windows[4:])  # skip the first second (window filling)
    print(f"{n} vehicles, {args.flavour} + {args.backend}, {'own links' if args.own_links else 'one shared link'}, "
          f"{'record on' if args.record else 'no record'}, loop rate {args.rate_hz:g} Hz, "
          f"{cpu['wall']:.1f} s measured while all followed; arrived {sum(v.reached_goal for v in report.vehicles)}/{n}")
    print("setpoint rate at the mock [Hz]:")
    for i, s in enumerate(plan.vehicle_sysids):
        print(f"  sysid {s}: mean {w[:, i].mean():5.1f}   lowest 1-s window {w[:, i].min():5.1f}")
    print(f"  all vehicles: lowest 1-s window {w.min():.1f} Hz; loop's own send rate {cpu['loop_rate']:.1f} Hz/vehicle; "
          f"longest sender pause {report.max_tick_gap_s:.3f} s")
    tot = sum(cpu[k] for k in ("gcs loop", "dwa worker", "mock", "other"))
    print(f"CPU share of one core: total {100 * tot:.0f}%  (gcs loop {100 * cpu['gcs loop']:.0f}%, "
          f"dwa worker {100 * cpu['dwa worker']:.0f}%, mock {100 * cpu['mock']:.0f}%, other {100 * cpu['other']:.0f}%)")


if __name__ == "__main__":
    main()
