"""Benchmark: in-flight global replanning when a no-fly zone appears at 30 % of the flight.

    python benchmarks/bench_replan.py [--scenario copter-3uav-v] [--scenario paper-5uav-v-11nfz] [--seeds 20]

Per seed s: the scenario is planned (staged NI-GWO, seed s); a zone is dropped across at least two
vehicles' remaining paths (centre between two neighbouring vehicles' planned positions at a random
55-75 % of the flight, radius half their distance + max(3 m, 0.3 x safety distance), redrawn
while it contains a vehicle's position at 30 % or a goal, or crosses fewer than two remaining
paths); the closed-loop simulation (:func:`gcs_planner.dwa.simulate.simulate` with a zone event at
30 % of the planned arrival) keeps flying with the DWA, replans exactly as the live loop does and
switches after the replan's measured wall time.  Printed per scenario: replan wall time
(median / max), zone entries after the switch, conflicts (separation violations + vehicle
collisions), arrival spread (max over seeds), vehicles not arrived.

``paper-5uav-v-11nfz`` is a 10 km fixed-wing scenario; for the multirotor it is scaled by 1/20 in
every length (bounds, start / goal, formation spacing, zones, terrain hills, altitudes, clearance,
safety distance, cell size) and every speed (102-238 m/s -> 5.1-11.9 m/s), times kept: the same
problem 500 m across.  No assertion on timings (the bar is a 1 s median).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from gcs_planner.plan import NoFlyZoneM
from gcs_planner.scenario import Scenario, load_scenario

SCALE = {"paper-5uav-v-11nfz": 1.0 / 20.0}


def scaled(name: str) -> Scenario:
    """The embedded scenario, scaled to multirotor size where it is not (see the module docstring)."""
    sc = load_scenario(name)
    k = SCALE.get(name)
    if k is None:
        return sc
    t = sc.to_dict()
    t["name"] = f"{name}-x{k:g}"
    t["cell_size_m"] *= k
    t["start_m"] = [v * k for v in t["start_m"]]
    t["goal_m"] = [v * k for v in t["goal_m"]]
    t["bounds"] = {key: v * k for key, v in t["bounds"].items()}
    t["formation"]["spacing_m"] *= k
    for key in ("speed_min_mps", "speed_max_mps", "alt_max_m", "clearance_m", "safety_distance_m"):
        t["limits"][key] *= k
    t["nfz"] = [{key: v * k for key, v in z.items()} for z in t["nfz"]]
    ter = t["terrain"]
    if ter.get("kind") != "analytic":
        raise SystemExit(f"{name}: only analytic terrain can be scaled here")
    ter["base_m"] = ter.get("base_m", 0.0) * k
    ter["hills"] = [[v * k for v in h] for h in ter.get("hills", [])]
    return Scenario.from_dict(t, f"<scaled:{name}>")


def drop_zone(plan, rng: np.random.Generator, t_drop: float) -> NoFlyZoneM:
    """A zone across at least two vehicles' remaining paths (see the module docstring)."""
    from gcs_planner.replan import vehicles_in_zones

    M = plan.n_vehicles
    safety = plan.safety_distance_m
    ts = np.linspace(t_drop, plan.arrival_time_s, 300)
    rest = plan.position_at(ts)  # (M, T, 3)
    for _ in range(200):
        u = rng.uniform(0.55, 0.75)
        p = plan.position_at(u * plan.arrival_time_s)
        i = int(rng.integers(M))
        d = np.linalg.norm(p[:, :2] - p[i, :2], axis=1)
        d[i] = np.inf
        j = int(np.argmin(d))
        c = 0.5 * (p[i, :2] + p[j, :2])
        r = 0.5 * float(d[j]) + max(3.0, 0.3 * safety)
        z = NoFlyZoneM(x_m=float(c[0]), y_m=float(c[1]), radius_m=r, height_m=float(rest[..., 2].max()) + 50.0)
        arr = np.array([[z.x_m, z.y_m, z.radius_m, z.height_m]])
        if np.any(vehicles_in_zones(plan.position_at(t_drop), arr, 2.0) >= 0):
            continue
        if np.any(vehicles_in_zones(plan.waypoints_m[:, -1], arr, 2.0) >= 0):
            continue
        crossing = (np.hypot(rest[..., 0] - c[0], rest[..., 1] - c[1]) < r).any(axis=1)
        if crossing.sum() >= 2:
            return z
    raise RuntimeError("no zone found across two paths")


def run(name: str, seeds: int, frac: float) -> dict:
    from gcs_planner.dwa.simulate import simulate
    from gcs_planner.planner import plan_mission
    from gcs_planner.scenario.zones import ZoneEvent

    sc = scaled(name)
    rows = []
    for s in range(seeds):
        plan = plan_mission(sc, seed=s)
        t_drop = frac * plan.arrival_time_s
        zone = drop_zone(plan, np.random.default_rng(1000 + s), t_drop)
        t0 = time.perf_counter()
        res = simulate(plan, zone_events=[ZoneEvent(t_s=t_drop, zones=(zone,))])
        m = res.metrics
        rp = m["replans"][0]
        rows.append({"seed": s, "plan_feasible": plan.success, "replan_s": rp.get("runtime_s"),
                     "replan_feasible": rp.get("feasible"), "error": rp.get("error"),
                     "entries_after_switch": m.get("nfz_entries_after_switch"), "nfz_entries": m["nfz_entries"],
                     "conflicts": m["separation_violations"] + m["collisions_vehicle"],
                     "arrival_spread_s": m["arrival_spread_s"], "not_arrived": m["n_vehicles"] - m["n_arrived"],
                     "sim_s": time.perf_counter() - t0})
        r = rows[-1]
        print(f"  {name} seed {s}: replan {r['replan_s']:.3f} s, entries {r['entries_after_switch']}, "
              f"conflicts {r['conflicts']}, spread {r['arrival_spread_s']}, not arrived {r['not_arrived']}",
              flush=True)
    rt = np.array([r["replan_s"] for r in rows if r["replan_s"] is not None])
    spread = [r["arrival_spread_s"] for r in rows]
    return {"scenario": sc.name, "seeds": seeds, "replan_median_s": float(np.median(rt)),
            "replan_max_s": float(rt.max()),
            "replans_feasible": sum(1 for r in rows if r["replan_feasible"]),
            "entries_after_switch": sum(r["entries_after_switch"] or 0 for r in rows),
            "conflicts": sum(r["conflicts"] for r in rows),
            "arrival_spread_max_s": max((x for x in spread if x is not None), default=None),
            "not_arrived": sum(r["not_arrived"] for r in rows), "rows": rows}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", action="append", help="embedded scenario (repeatable)")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--at", type=float, default=0.3, help="fraction of the flight when the zone appears")
    ap.add_argument("--json", help="write every row here")
    args = ap.parse_args()
    out = [run(n, args.seeds, args.at) for n in (args.scenario or ["copter-3uav-v", "paper-5uav-v-11nfz"])]
    print(f"{'scenario':28s} {'seeds':>5s} {'replan median / max [s]':>24s} {'feasible':>8s} {'entries':>7s} "
          f"{'conflicts':>9s} {'spread max [s]':>14s} {'not arrived':>11s}")
    for r in out:
        print(f"{r['scenario']:28s} {r['seeds']:5d} {r['replan_median_s']:11.3f} / {r['replan_max_s']:.3f}     "
              f"{r['replans_feasible']:8d} {r['entries_after_switch']:7d} {r['conflicts']:9d} "
              f"{r['arrival_spread_max_s'] if r['arrival_spread_max_s'] is not None else float('nan'):14.2f} "
              f"{r['not_arrived']:11d}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
