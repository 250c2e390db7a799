"""Write the embedded fleet scenarios ``fleet-{20,50,100}uav-v-{Z}nfz`` (and plan them).

    python benchmarks/fleet_scenarios.py --write        # regenerate the embedded TOMLs
    python benchmarks/fleet_scenarios.py [--seeds 20] [--sizes 20,50,100]

How the map is sized so the formation fits (docs/scenarios.md): a V heading east with spacing
``SPACING_M``; its wings reach ``back = ceil(M / 2) * SPACING_M / sqrt(2)`` behind and to each side
of the leader.  The start centroid and the goal centroid are ``max(8000, 2 * back)`` m apart on one east-west line;
the box is the bounding box of all start and goal slots plus ``MARGIN_M`` on every side (terrain
flat: the paper's hills sit at fixed places and do not scale).  The paper's 11 zones (from ``paper-5uav-v-11nfz``) are
mapped affinely into the band every UAV crosses (between the start leader and the goal's rearmost
slots) over the fleet's width; zones within radius + 300 m of a slot are dropped.

Measures and prints; never passes or fails.
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import resource
import statistics
import time
import tracemalloc
from pathlib import Path

import numpy as np

from gcs_planner.scenario import Scenario, list_scenarios, load_scenario, to_toml

SPACING_M = 400.0
MARGIN_M = 2000.0
EMBEDDED = Path(__file__).resolve().parents[1] / "gcs_planner" / "scenario" / "embedded"


def fleet_scenario(M: int) -> Scenario:
    base = load_scenario("paper-5uav-v-11nfz")
    t = copy.deepcopy(base.to_dict())
    back = math.ceil(M / 2) * SPACING_M / math.sqrt(2.0)
    track = max(8000.0, 2.0 * back)
    x0, y0 = back + MARGIN_M, back + MARGIN_M
    t["bounds"] = {"x_min_m": 0.0, "x_max_m": x0 + track + MARGIN_M, "y_min_m": 0.0,
                   "y_max_m": 2.0 * y0}
    t["start_m"] = [x0, y0, 400.0]
    t["goal_m"] = [x0 + track, y0, 400.0]
    t["formation"].update(kind="v", n_uav=M, spacing_m=SPACING_M)
    t["terrain"] = {"kind": "analytic", "base_m": 0.0, "hills": []}  # flat: the paper hills do not scale
    lo_x, hi_x = x0 + 1000.0, x0 + track - back - 1000.0
    if hi_x <= lo_x:
        lo_x, hi_x = x0 + 0.2 * track, x0 + 0.8 * track
    zones = []
    for z in base.to_dict()["nfz"]:
        u, v = (z["x_m"] - 1200.0) / 7600.0, (z["y_m"] - 1200.0) / 7600.0
        zones.append({**z, "x_m": lo_x + u * (hi_x - lo_x), "y_m": y0 - back + v * 2.0 * back})
    t["bounds"] = {"x_min_m": -1e6, "x_max_m": 1e6, "y_min_m": -1e6, "y_max_m": 1e6}
    probe = Scenario.from_dict({**t, "nfz": []}, "<fleet>")
    slots = np.vstack([probe.starts_m(), probe.goals_m()])[:, :2]
    lo, hi = slots.min(axis=0) - MARGIN_M, slots.max(axis=0) + MARGIN_M  # the slots' box + margin
    t["bounds"] = {"x_min_m": float(lo[0]), "x_max_m": float(hi[0]), "y_min_m": float(lo[1]),
                   "y_max_m": float(hi[1])}
    t["nfz"] = [z for z in zones
                if np.min(np.hypot(slots[:, 0] - z["x_m"], slots[:, 1] - z["y_m"])) > z["radius_m"] + 300.0]
    t["name"] = f"fleet-{M}uav-v-{len(t['nfz'])}nfz"
    t["description"] = (f"Fleet scale: {M} UAVs in V formation ({SPACING_M:.0f} m spacing), "
                        f"{len(t['nfz'])} no-fly zones, box sized to the formation")
    return Scenario.from_dict(t, f"<{t['name']}>")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--sizes", default="20,50,100")
    ap.add_argument("--seeds", type=int, default=20)
    args = ap.parse_args()
    sizes = [int(v) for v in args.sizes.split(",")]
    if args.write:
        for M in sizes:
            sc = fleet_scenario(M)
            (EMBEDDED / f"{sc.name}.toml").write_text(f"# {sc.name}: {sc.description}\n" + to_toml(sc.to_dict()), encoding="utf-8")
            print("wrote", sc.name)
        return
    from gcs_planner.model import build_problem
    from gcs_planner.planner import plan_mission

    print(f"# python benchmarks/fleet_scenarios.py --seeds {args.seeds} --sizes {args.sizes}; "
          f"load {os.getloadavg()[0]:.2f}", flush=True)
    for M in sizes:
        embedded = [n for n, _ in list_scenarios() if n.startswith(f"fleet-{M}uav-")]
        sc = load_scenario(embedded[0]) if embedded else fleet_scenario(M)  # the embedded one if any
        pb = build_problem(sc)
        plan_mission(sc, seed=99, n_agents=8, n_iter=2, problem=pb)  # compile outside the timing
        t0 = time.perf_counter()
        build_problem(sc)  # the model (terrain grid, pair-segment candidates), not in the plan times
        build_s = time.perf_counter() - t0
        feas, times, worst = 0, [], (0, 0)
        for seed in range(args.seeds):  # timed without tracemalloc (it slows allocations)
            t0 = time.perf_counter()
            p = plan_mission(sc, seed=seed, problem=pb)
            times.append(time.perf_counter() - t0)
            feas += p.metrics["feasible"]
            worst = max(worst, (p.metrics["nfz_crossings"], p.metrics["conflicts"]))
        tracemalloc.start()  # one more plan, traced: the peak of Python-visible allocations
        build_problem(sc)
        plan_mission(sc, seed=0, problem=pb)
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
        print(f"{sc.name:26s} feasible {feas}/{args.seeds}  median {statistics.median(times):.2f} s  "
              f"max {max(times):.2f} s  worst (crossings, conflicts) {worst}  build {build_s:.2f} s  "
              f"pair-segments {len(pb.model.pair_candidates)} of {M * (M - 1) // 2 * (pb.enc.n_nodes - 1)}  "
              f"peak traced {peak:.0f} MiB  max RSS {rss:.0f} MiB  load {os.getloadavg()[0]:.2f}",
              flush=True)

if __name__ == "__main__":
    main()
