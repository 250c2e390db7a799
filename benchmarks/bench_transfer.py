"""Benchmark: wall time of a verified fleet upload to sitl_mock over loopback, with packet loss.

    python benchmarks/bench_transfer.py [--vehicles 5] [--items 31] [--loss 0,0.2] [--repeats 3]
                                        [--fence] [--flavour px4] [--shared] [--base-port 21300]

Each run: a fresh MockFleet, one link per vehicle (``--shared``: one link for all), every vehicle
gets ``--items`` mission items (``--fence``: plus 2 fence items and 1 rally point), uploaded in
parallel with QGC's timeouts, read back and compared.  Loss is applied by the mock in both
directions (seeded per run).  Prints per run: wall time, slowest / median vehicle, whole-transfer
attempts used, failures.  No assertion on timings.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mission_io.items import MissionItem  # noqa: E402
from mission_io.mavconn import MavConn  # noqa: E402
from mission_io.verified import VehicleUpload, upload_fleet  # noqa: E402
from sitl_mock.fleet import MockFleet  # noqa: E402

LAT0, LON0 = 473977418, 85455939


def mission(sysid: int, n: int, ardupilot: bool) -> tuple[MissionItem, ...]:
    out = [MissionItem(seq=0, frame=0, command=16, x=LAT0, y=LON0, z=488.0)] if ardupilot else []
    while len(out) < n:
        k = len(out)
        out.append(MissionItem(seq=k, frame=3, command=16, x=LAT0 + 97 * k, y=LON0 + 300 * sysid - 13 * k,
                               z=20.0 + 0.5 * k))
    return tuple(out)


FENCE = (MissionItem(seq=0, frame=0, command=5004, param1=25.0, x=LAT0 + 2000, y=LON0 + 2000, mission_type=1),
         MissionItem(seq=1, frame=0, command=5004, param1=40.0, x=LAT0 - 3000, y=LON0 + 500, mission_type=1))
RALLY = (MissionItem(seq=0, frame=3, command=5100, x=LAT0 + 800, y=LON0 - 800, z=30.0, mission_type=2),)


def run_once(args: argparse.Namespace, loss: float, seed: int) -> dict:
    ap = args.flavour == "ardupilot"
    gcs_port = args.base_port + 100 if args.shared else None
    with MockFleet(n_vehicles=args.vehicles, flavour=args.flavour, base_port=args.base_port, gcs_port=gcs_port,
                   seed=seed) as fleet:
        links = ([MavConn(fleet.gcs_url()).open()] * args.vehicles if args.shared
                 else [MavConn(fleet.url(s)).open() for s in fleet.sysids])
        try:
            for link in set(links):
                link.wait_autopilots(args.vehicles if args.shared else 1, timeout_s=10.0)
            for s in fleet.sysids:
                fleet.vehicle(s).faults.loss_in = loss
                fleet.vehicle(s).faults.loss_out = loss
            jobs = [(link, VehicleUpload(sysid=s, mission=mission(s, args.items, ap), flavour=3 if ap else 12,
                                         fence=FENCE if args.fence else (), rally=RALLY if args.fence else (),
                                         upload_fence=args.fence))
                    for link, s in zip(links, fleet.sysids)]
            t0 = time.monotonic()
            results = upload_fleet(jobs)
            wall = time.monotonic() - t0
        finally:
            for link in set(links):
                link.close()
    per = [r.elapsed_s for r in results]
    return {"wall_s": wall, "slowest_s": max(per), "median_s": statistics.median(per),
            "attempts": sum(d.attempts for r in results for d in r.done) - sum(len(r.done) for r in results),
            "failed": [r.detail for r in results if not r.ok]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=5)
    ap.add_argument("--items", type=int, default=31)
    ap.add_argument("--loss", default="0,0.2", help="comma-separated loss probabilities (each direction)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fence", action="store_true", help="also 2 fence items and 1 rally point per vehicle")
    ap.add_argument("--flavour", default="px4", choices=("px4", "ardupilot"))
    ap.add_argument("--shared", action="store_true", help="one link carrying every sysid")
    ap.add_argument("--base-port", type=int, default=21300)
    args = ap.parse_args()
    print(f"{args.vehicles} vehicles x {args.items} items, flavour {args.flavour}, fence {args.fence}, "
          f"{'shared link' if args.shared else 'one link per vehicle'}")
    for loss in (float(x) for x in args.loss.split(",")):
        rows = [run_once(args, loss, seed) for seed in range(args.repeats)]
        for seed, r in enumerate(rows):
            print(f"loss {loss:4.0%} seed {seed}: wall {r['wall_s']:5.1f} s  slowest {r['slowest_s']:5.1f} s  "
                  f"median {r['median_s']:5.1f} s  extra attempts {r['attempts']}  failed {len(r['failed'])}"
                  + (f"  ({'; '.join(r['failed'])})" if r["failed"] else ""))
        walls = [r["wall_s"] for r in rows]
        print(f"loss {loss:4.0%}: wall median {statistics.median(walls):.1f} s, max {max(walls):.1f} s, "
              f"failures {sum(len(r['failed']) for r in rows)} of {args.vehicles * len(rows)} vehicles")


if __name__ == "__main__":
    main()
