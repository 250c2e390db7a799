"""Benchmark: seeded random crossing encounters in closed-loop simulation (the DWA safety bar).

    python benchmarks/encounters.py [--scenario copter-3uav-v | --result out/result.json]
                                    [--n 100] [--seed 0] [--plan-seed 1] [--no-static] [--json FILE]

Plans the scenario (NI-GWO, default budget, ``--plan-seed``) unless ``--result`` is given, draws
``--n`` encounters with :func:`gcs_planner.dwa.simulate.crossing_encounters` (one obstacle each whose
straight track meets a vehicle's planned position at the time the vehicle is there: random angle
0-360 deg, speed 2-10 m/s, radius 1-3 m, offset within +-2 m, climb within +-10 deg, at
multirotor scale) and flies every one with DWA twice: with the obstacles predicted at constant
velocity (the planner as built) and with the same obstacles given to DWA as static (velocity 0),
to show what prediction buys.  Also one run without traffic, so the arrival delay can be split
into the approach tail (also there with no traffic) and the avoidance.

Prints one table row per mode: runs with a collision, collisions with obstacles / between
vehicles, separation violations, no-fly-zone entries, vehicles not arrived, minimum clearance,
arrival delay vs the plan (mean / median / max) and the extra delay vs the no-traffic run.
The bar: 0 collisions with obstacles or between vehicles with prediction.  No timing asserts.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from gcs_planner.dwa import DwaConfig
from gcs_planner.dwa.simulate import crossing_encounters, simulate, summarize


def _load_plan(args: argparse.Namespace):
    if args.result:
        from gcs_planner.plan_file import read_plan

        return read_plan(args.result)
    from gcs_planner.planner import plan_mission
    from gcs_planner.scenario import load_scenario

    return plan_mission(load_scenario(args.scenario), seed=args.plan_seed)


def _row(name: str, s: dict, base_delay: float | None) -> str:
    d = s["arrival_delay_s"]
    extra = "-" if base_delay is None or d["mean"] is None else f"{d['mean'] - base_delay:+.2f}"
    clr = "-" if s["min_obstacle_clearance_m"] is None else f"{s['min_obstacle_clearance_m']:.2f}"
    sep = "-" if s["min_vehicle_separation_m"] is None else f"{s['min_vehicle_separation_m']:.2f}"
    dl = " / ".join("-" if d[k] is None else f"{d[k]:.2f}" for k in ("mean", "median", "max"))
    return (f"| {name} | {s['n_runs']} | {s['runs_with_collision']} | {s['collisions_obstacle']} | "
            f"{s['collisions_vehicle']} | {s['separation_violations']} | {s['nfz_entries']} | {s['not_arrived']} | "
            f"{clr} | {sep} | {dl} | {extra} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="copter-3uav-v")
    ap.add_argument("--result", default=None, help="use this result.json instead of planning")
    ap.add_argument("--plan-seed", type=int, default=1)
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-static", action="store_true", help="skip the static-obstacle comparison")
    ap.add_argument("--json", default=None, help="also write all per-run metrics here")
    args = ap.parse_args()

    t0 = time.perf_counter()
    plan = _load_plan(args)
    cfg = DwaConfig.from_plan(plan)
    print(f"plan {plan.scenario_name}: {plan.n_vehicles} vehicles, planned arrival {plan.arrival_time_s:.1f} s, "
          f"legs {plan.leg_speeds_mps().min():.1f}-{plan.leg_speeds_mps().max():.1f} m/s, "
          f"safety distance {plan.safety_distance_m:g} m, {len(plan.nfz)} zones ({time.perf_counter() - t0:.1f} s)")
    free = simulate(plan, cfg=cfg).metrics
    base = free["mean_arrival_delay_s"]
    print(f"no traffic: arrived {free['n_arrived']}/{free['n_vehicles']}, delay mean {base:.2f} s "
          f"(approach tail: goal tolerance {2 * cfg.radius_m:g} m)")
    encs = crossing_encounters(plan, args.n, seed=args.seed)
    modes = [("constant-velocity prediction", False)] + ([] if args.no_static else [("static (velocity 0)", True)])
    out: dict = {"plan": plan.scenario_name, "n": args.n, "seed": args.seed, "free": free}
    rows = []
    for name, static in modes:
        t1 = time.perf_counter()
        runs = []
        for j, tr in enumerate(encs):
            m = simulate(plan, tr, cfg=cfg, static_obstacles=static).metrics
            runs.append(m)
            if m["collisions_obstacle"] or m["collisions_vehicle"]:
                v = tr.velocities_mps(0.0)[0]
                print(f"  [{name}] encounter {j}: collisions obstacle {m['collisions_obstacle']} vehicle "
                      f"{m['collisions_vehicle']}, min clearance {m['min_obstacle_clearance_m']:.2f} m, "
                      f"obstacle speed {np.linalg.norm(v):.1f} m/s r {tr.radii_m[0]:.1f} m", file=sys.stderr)
        s = summarize(runs)
        out[name] = {"summary": s, "runs": runs}
        rows.append(_row(name, s, base))
        print(f"{name}: {len(encs)} encounters in {time.perf_counter() - t1:.0f} s", file=sys.stderr)
    print()
    print("| DWA obstacles | runs | runs with collision | obstacle collisions | vehicle collisions | "
          "separation violations | NFZ entries | not arrived | min clearance [m] | min separation [m] | "
          "arrival delay mean / median / max [s] | extra delay vs no traffic [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(r)
    if args.json:
        from gcs_planner.plan_file import atomic_write_text, json_ready

        atomic_write_text(args.json, json.dumps(json_ready(out), indent=1) + "\n")


if __name__ == "__main__":
    main()
