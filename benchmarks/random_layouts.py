"""Seeded random layouts at paper scale, only solvable ones, and the default planner's feasibility
over them.

    python benchmarks/random_layouts.py [--layouts 100] [--first 0] [--zones 7-15]
                                        [--radius 250-800] [--show-failures]

Layout ``k`` is a pure function of ``k``: the default scenario (``paper-5uav-v-11nfz``: 10 km box,
5 UAVs in a V, its terrain, limits and weights) with its no-fly zones replaced by ``n`` random
cylinders, ``n`` and each radius uniform in the given ranges, centres uniform in the middle of
the box ([1000, 9000] m), heights the ceiling (2000 m, so every UAV must go around them).  Zones
may touch and overlap.  A drawn zone is kept only if it stays ``SLOT_CLEAR_M`` clear of every
start and goal slot (plus its radius); a drawn layout is kept only if it is **solvable**:

* for each UAV, in its local frame (x along its start -> goal line, y lateral), a grid of columns
  every ``GRID_DX_M`` along track and lateral cells every ``GRID_DY_M`` within the lateral reach
  of the planner's encoding; a cell is free if it is outside every zone by ``CLEAR_MARGIN_M`` and
  inside the box; a path advances one column per step (the encoding's along-track speed is
  constant, so paths are monotone along track) and may shift laterally by at most
  ``GRID_DX_M * tan(yaw_max)`` per column (the yaw limit);
* the layout is solvable if every UAV has such a path from its start slot (y = 0) to its goal
  slot (y = 0): a reachability sweep over the columns, exact on the grid.

Separation between the UAVs is not part of the check (zones far apart from each other leave room
for a 350 m-spaced V; touching zones might not).  The layouts are not tuned to the planner:
rejected layouts are counted and printed.

Measures and prints; never passes or fails.
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import statistics
import time

import numpy as np

from gcs_planner.model import build_problem
from gcs_planner.planner import plan_mission
from gcs_planner.scenario import DEFAULT_SCENARIO, Scenario, load_scenario

SLOT_CLEAR_M = 150.0  # a zone's wall stays this far from every start / goal slot [m]
CLEAR_MARGIN_M = 20.0  # the solvability check keeps this far from every wall [m]
GRID_DX_M = 50.0  # along-track column spacing of the check [m]
GRID_DY_M = 20.0  # lateral cell size of the check [m]
CENTRE_RANGE_M = (1000.0, 9000.0)
ZONE_HEIGHT_M = 2000.0


def solvable(sc: Scenario) -> bool:
    """True if every UAV has a monotone, yaw-limited path clear of the zones (module docstring)."""
    starts, goals = sc.starts_m()[:, :2], sc.goals_m()[:, :2]
    nfz = np.array([[z.x_m, z.y_m, z.radius_m + CLEAR_MARGIN_M] for z in sc.nfz]).reshape(-1, 3)
    b = sc.bounds
    slope = math.tan(math.radians(sc.limits.yaw_max_deg))
    shift = int(GRID_DX_M * slope // GRID_DY_M)
    for s, g in zip(starts, goals):
        d = g - s
        L = float(np.hypot(*d))
        au = d / L
        lu = np.array([-au[1], au[0]])
        reach = min(0.5 * L * slope, 0.5 * L)  # the encoding's lateral reach (capped, like the DP)
        xs = np.linspace(0.0, L, max(2, int(L // GRID_DX_M) + 1))
        ys = np.arange(-reach, reach + GRID_DY_M, GRID_DY_M)
        P = s + xs[:, None, None] * au + ys[None, :, None] * lu  # (C, Y, 2)
        free = ((P[..., 0] >= b.x_min_m) & (P[..., 0] <= b.x_max_m)
                & (P[..., 1] >= b.y_min_m) & (P[..., 1] <= b.y_max_m))
        for x, y, r in nfz:
            free &= np.hypot(P[..., 0] - x, P[..., 1] - y) > r
        j0 = int(np.argmin(np.abs(ys)))
        cur = np.zeros(ys.size, dtype=bool)
        cur[j0] = free[0, j0]
        for c in range(1, xs.size):
            grown = cur.copy()
            for k in range(1, shift + 1):
                grown[k:] |= cur[:-k]
                grown[:-k] |= cur[k:]
            cur = grown & free[c]
            if not cur.any():
                return False
        if not cur[j0]:
            return False
    return True


def random_layout(k: int, base: Scenario, zones: tuple[int, int] = (7, 15),
                  radius: tuple[float, float] = (250.0, 800.0)) -> tuple[Scenario, int]:
    """Layout ``k`` (a pure function of k and the ranges) and how many draws were rejected as
    unsolvable before it."""
    rng = np.random.default_rng([20241, k])
    tree = copy.deepcopy(base.to_dict())
    probe = Scenario.from_dict({**tree, "nfz": []}, "<random>")
    slots = np.vstack([probe.starts_m(), probe.goals_m()])[:, :2]
    rejected = 0
    while True:
        n = int(rng.integers(zones[0], zones[1] + 1))
        out = []
        while len(out) < n:
            x, y = rng.uniform(*CENTRE_RANGE_M, 2)
            r = float(rng.uniform(*radius))
            if np.min(np.hypot(slots[:, 0] - x, slots[:, 1] - y)) > r + SLOT_CLEAR_M:
                out.append({"x_m": float(x), "y_m": float(y), "radius_m": r, "height_m": ZONE_HEIGHT_M})
        tree["nfz"] = out
        tree["name"] = f"random-{k}"
        tree["description"] = f"random layout {k}: {n} zones"
        sc = Scenario.from_dict(tree, f"<random {k}>")
        if solvable(sc):
            return sc, rejected
        rejected += 1


def _failure(plan) -> str:
    """Where the plan fails: (uav, segment, zone) of each crossing and the constructions' counts."""
    from gcs_planner.model.metrics import segment_cylinder_hits

    m = plan.metrics
    W = plan.waypoints_m
    nfz = np.array([[z.x_m, z.y_m, z.radius_m, z.height_m] for z in plan.nfz])
    hits = np.argwhere(segment_cylinder_hits(W[:, :-1], W[:, 1:], nfz))
    where = " ".join(f"(uav {u} seg {s}/{W.shape[1] - 2} zone {z})" for u, s, z in hits[:6])
    return (f"crossings {m['nfz_crossings']} conflicts {m['conflicts']} "
            f"constructions {plan.algorithm_params.get('stages', {}).get('constructions')} {where}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layouts", type=int, default=100)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--zones", default="7-15")
    ap.add_argument("--radius", default="250-800")
    ap.add_argument("--seed", type=int, default=0, help="planner seed")
    ap.add_argument("--show-failures", action="store_true")
    args = ap.parse_args()
    zr = tuple(int(v) for v in args.zones.split("-"))
    rr = tuple(float(v) for v in args.radius.split("-"))
    base = load_scenario(DEFAULT_SCENARIO)
    print(f"# random layouts {args.first}..{args.first + args.layouts - 1}: zones {zr}, radius {rr} m; "
          f"default planner (NI-GWO 245 x 60, staged), seed {args.seed}; load {os.getloadavg()[0]:.2f}")
    feas = ok = rejected = 0
    times, failures = [], []
    for k in range(args.first, args.first + args.layouts):
        sc, rej = random_layout(k, base, zr, rr)
        rejected += rej
        problem = build_problem(sc)
        t0 = time.perf_counter()
        plan = plan_mission(sc, seed=args.seed, problem=problem)
        times.append(time.perf_counter() - t0)
        feas += plan.metrics["feasible"]
        ok += plan.metrics["constraints_ok"]
        if not plan.metrics["feasible"]:
            failures.append((k, len(sc.nfz), _failure(plan)))
    print(f"feasible {feas}/{args.layouts}  all limits {ok}/{args.layouts}  "
          f"unsolvable draws rejected {rejected}  median plan {statistics.median(times):.3f} s  "
          f"load {os.getloadavg()[0]:.2f}")
    for k, n, why in failures:
        print(f"  layout {k} ({n} zones): {why}")


if __name__ == "__main__":
    main()
