"""Seeded random layouts at paper scale, only solvable ones, and the default planner's feasibility
and time over them; optionally an older source tree side by side in the same run.

    python benchmarks/random_layouts.py [--family classic|mixed] [--layouts 100] [--first 0]
                                        [--seed 0] [--zones 7-15] [--radius 250-800]
                                        [--gates 2-3] [--scatter 11-13]
                                        [--old TREE] [--new TREE] [--json out.json]

Two families of layouts; layout ``k`` of a family is a pure function of ``k``:

* ``classic`` (the default; the figures of docs/performance.md before issue 22): the default
  scenario (``paper-5uav-v-11nfz``: 10 km box, 5 UAVs in a V, its terrain, limits and weights)
  with its no-fly zones replaced by ``n`` random cylinders, ``n`` and each radius uniform in
  ``--zones`` / ``--radius``, centres uniform in the middle of the box ([1000, 9000] m), heights
  the ceiling (2000 m, so every UAV must go around them).  Zones may touch and overlap.
* ``mixed`` (issue 22): the same box, terrain, limits and weights, with a formation drawn per
  layout: kind V, echelon or diamond (in turn, k % 3), 3-9 UAVs (uniform), spacing 350 m (the
  paper's; rows 247.5 m apart along track, so two UAVs in one lane conflict unless they differ in
  height), and ``GATES_PER_LAYOUT`` "gates" where **the separation binds**: two zones across the
  mean track (at 30-70 % of it, offset laterally by up to half the formation's width) whose
  walls are closer together than the formation is wide (gap uniform in [``GATE_GAP_MIN_M``,
  the formation's lateral width]), so the formation must squeeze through, split around a zone or
  detour as a whole; plus ``SCATTER_ZONES`` random zones of radius ``--radius``.

A drawn zone is kept only if it stays ``SLOT_CLEAR_M`` clear of every start and goal slot (plus
its radius); a drawn layout is kept only if it is **solvable**:

* for each UAV, in its local frame (x along its start -> goal line, y lateral), a grid of columns
  every ``GRID_DX_M`` along track and lateral cells every ``GRID_DY_M`` within the lateral reach
  of the planner's encoding; a cell is free if it is outside every zone by ``CLEAR_MARGIN_M`` and
  inside the box; a path advances one column per step (the encoding's along-track speed is
  constant, so paths are monotone along track) and may shift laterally by at most
  ``GRID_DX_M * tan(yaw_max)`` per column (the yaw limit);
* the layout is solvable if every UAV has such a path from its start slot (y = 0) to its goal
  slot (y = 0): a reachability sweep over the columns, exact on the grid.

Separation between the UAVs is not part of the check (heights are free: two UAVs in one lane can
pass one above the other).  The layouts are not tuned to the planner: rejected draws are counted
and printed.

Each tree (this one, and ``--old``) plans in its own fresh interpreter (``PYTHONPATH`` = the tree,
as ``benchmarks/side_by_side.py`` does) after one warm-up plan; the layouts are sent to the two
children alternately (old first on even layouts, new first on odd), so both see the same load.
"same plans" counts the layouts whose plan fitness is bit-identical in the two trees.

Measures and prints; never passes or fails.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np

from gcs_planner.scenario import DEFAULT_SCENARIO, Scenario, load_scenario
from gcs_planner.scenario.formation import FormationKind, slots_enu

SLOT_CLEAR_M = 150.0  # a zone's wall stays this far from every start / goal slot [m]
CLEAR_MARGIN_M = 20.0  # the solvability check keeps this far from every wall [m]
GRID_DX_M = 50.0  # along-track column spacing of the check [m]
GRID_DY_M = 20.0  # lateral cell size of the check [m]
CENTRE_RANGE_M = (1000.0, 9000.0)
ZONE_HEIGHT_M = 2000.0
FORMATIONS = ("v", "echelon", "diamond")  # mixed family: kind = FORMATIONS[k % 3]
UAV_RANGE = (3, 9)  # mixed family: number of UAVs, uniform
SPACING_M = 350.0  # mixed family: slot spacing (the paper's)
GATES_PER_LAYOUT = (2, 3)  # mixed family: gates per layout, uniform
GATE_GAP_MIN_M = 100.0  # narrowest gate: a lane 2 x 20 m clear margin + 60 m
SCATTER_ZONES = (11, 13)  # mixed family: other zones, uniform (the 11-13)
BOX_MARGIN_M = 300.0  # mixed family: every slot this far inside the box (long echelons move the
# start and goal centroids in along the diagonal)

CHILD = r"""
import json, sys, time
import numpy as np
from gcs_planner.model import build_problem
from gcs_planner.planner import plan_mission
from gcs_planner.scenario import Scenario, load_scenario

seed = int(sys.argv[1])
warm = load_scenario("paper-3uav-v-7nfz")
plan_mission(warm, seed=99)  # compile / load the kernels outside the timing
print("ready", flush=True)
for line in sys.stdin:
    job = json.loads(line)
    sc = Scenario.from_dict(job["tree"], "<random %d>" % job["k"])
    problem = build_problem(sc)
    t0 = time.perf_counter()
    plan = plan_mission(sc, seed=seed, problem=problem)
    dt = time.perf_counter() - t0
    m = plan.metrics
    print(json.dumps({"k": job["k"], "time_s": dt, "feasible": bool(m["feasible"]),
                      "limits": bool(m["constraints_ok"]), "fitness": plan.fitness,
                      "nfev": plan.nfev, "crossings": m["nfz_crossings"],
                      "conflicts": m["conflicts"], "min_sep_m": m["min_separation_m"],
                      "message": plan.message,
                      "repair": m.get("repair")}),
          flush=True)
"""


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


def _clear_of_slots(slots: np.ndarray, x: float, y: float, r: float) -> bool:
    return bool(np.min(np.hypot(slots[:, 0] - x, slots[:, 1] - y)) > r + SLOT_CLEAR_M)


def _scatter(rng: np.random.Generator, n: int, radius: tuple[float, float],
             slots: np.ndarray) -> list[dict]:
    out: list[dict] = []
    while len(out) < n:
        x, y = rng.uniform(*CENTRE_RANGE_M, 2)
        r = float(rng.uniform(*radius))
        if _clear_of_slots(slots, x, y, r):
            out.append({"x_m": float(x), "y_m": float(y), "radius_m": r, "height_m": ZONE_HEIGHT_M})
    return out


def random_layout(k: int, base: Scenario, zones: tuple[int, int] = (7, 15),
                  radius: tuple[float, float] = (250.0, 800.0)) -> tuple[Scenario, int]:
    """Classic layout ``k`` (a pure function of k and the ranges) and how many draws were
    rejected as unsolvable before it."""
    rng = np.random.default_rng([20241, k])
    tree = copy.deepcopy(base.to_dict())
    probe = Scenario.from_dict({**tree, "nfz": []}, "<random>")
    slots = np.vstack([probe.starts_m(), probe.goals_m()])[:, :2]
    rejected = 0
    while True:
        n = int(rng.integers(zones[0], zones[1] + 1))
        tree["nfz"] = _scatter(rng, n, radius, slots)
        tree["name"] = f"random-{k}"
        tree["description"] = f"random layout {k}: {n} zones"
        sc = Scenario.from_dict(tree, f"<random {k}>")
        if solvable(sc):
            return sc, rejected
        rejected += 1


def mixed_layout(k: int, base: Scenario, radius: tuple[float, float] = (300.0, 800.0),
                 gates: tuple[int, int] = GATES_PER_LAYOUT,
                 scatter: tuple[int, int] = SCATTER_ZONES) -> tuple[Scenario, int]:
    """Mixed layout ``k``: formation ``FORMATIONS[k % 3]`` of 3-9 UAVs, gates narrower than the
    formation is wide, scattered zones (module docstring); and the draws rejected before it."""
    rng = np.random.default_rng([22, k])
    tree = copy.deepcopy(base.to_dict())
    tree["formation"] = {"kind": FORMATIONS[k % len(FORMATIONS)],
                         "n_uav": int(rng.integers(UAV_RANGE[0], UAV_RANGE[1] + 1)),
                         "spacing_m": SPACING_M}
    # slide the start and goal centroids along the diagonal until every slot is BOX_MARGIN_M inside
    f = tree["formation"]
    off = slots_enu(FormationKind(f["kind"]), f["n_uav"], SPACING_M, 45.0, (0.0, 0.0, 0.0))[:, :2]
    b = base.bounds
    t = max(0.0, float(np.max(b.x_min_m + BOX_MARGIN_M - off[:, 0] - tree["start_m"][0])),
            float(np.max(b.y_min_m + BOX_MARGIN_M - off[:, 1] - tree["start_m"][1])),
            float(np.max(off[:, 0] + tree["goal_m"][0] - b.x_max_m + BOX_MARGIN_M)),
            float(np.max(off[:, 1] + tree["goal_m"][1] - b.y_max_m + BOX_MARGIN_M)))
    clear = base.limits.clearance_m + 100.0  # and high enough above the hills there
    for key, sign in (("start_m", 1.0), ("goal_m", -1.0)):
        x, y, z = tree[key][0] + sign * t, tree[key][1] + sign * t, tree[key][2]
        ground = np.asarray(base.terrain.height_m(x + off[:, 0], y + off[:, 1]), dtype=float)
        tree[key] = [x, y, max(float(z), float(ground.max()) + clear)]
    probe = Scenario.from_dict({**tree, "nfz": []}, "<random>")
    starts, goals = probe.starts_m()[:, :2], probe.goals_m()[:, :2]
    slots = np.vstack([starts, goals])
    c0, c1 = starts.mean(axis=0), goals.mean(axis=0)
    au = (c1 - c0) / np.linalg.norm(c1 - c0)
    lu = np.array([-au[1], au[0]])
    lateral = (starts - c0) @ lu
    width = float(lateral.max() - lateral.min())  # the formation's lateral extent [m]
    rejected = 0
    while True:
        zones: list[dict] = []
        n_gates = int(rng.integers(gates[0], gates[1] + 1))
        while len(zones) < 2 * n_gates:
            u = rng.uniform(0.3, 0.7)
            centre = c0 + u * (c1 - c0) + rng.uniform(-0.5, 0.5) * width * lu
            gap = rng.uniform(GATE_GAP_MIN_M, max(width, GATE_GAP_MIN_M + 1.0))
            r1, r2 = rng.uniform(*radius, 2)
            pair = [(centre + (0.5 * gap + r1) * lu, r1), (centre - (0.5 * gap + r2) * lu, r2)]
            if all(_clear_of_slots(slots, p[0], p[1], r) for p, r in pair):
                zones += [{"x_m": float(p[0]), "y_m": float(p[1]), "radius_m": float(r),
                           "height_m": ZONE_HEIGHT_M} for p, r in pair]
        zones += _scatter(rng, int(rng.integers(scatter[0], scatter[1] + 1)), radius, slots)
        tree["nfz"] = zones
        tree["name"] = f"mixed-{k}"
        tree["description"] = (f"mixed layout {k}: {f['n_uav']} UAVs {f['kind']}, {n_gates} gate(s) "
                               f"narrower than {width:.0f} m, {len(zones)} zones")
        sc = Scenario.from_dict(tree, f"<mixed {k}>")
        if solvable(sc):
            return sc, rejected
        rejected += 1


class Child:
    """One fresh interpreter planning layouts from one source tree (the CHILD script)."""

    def __init__(self, tree: str, seed: int) -> None:
        env = dict(os.environ, PYTHONPATH=os.path.abspath(tree))
        self.proc = subprocess.Popen([sys.executable, "-c", CHILD, str(seed)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=env, cwd=os.path.abspath(tree))
        assert self.proc.stdout is not None and self.proc.stdout.readline().strip() == "ready"

    def plan(self, k: int, tree: dict) -> dict:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(json.dumps({"k": k, "tree": tree}) + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


def _line(name: str, rows: list[dict]) -> str:
    n = len(rows)
    return (f"{name:4s} feasible {sum(r['feasible'] for r in rows)}/{n}  all limits "
            f"{sum(r['limits'] for r in rows)}/{n}  median plan {statistics.median(r['time_s'] for r in rows):.3f} s"
            f"  repair needed {sum(1 for r in rows if (r.get('repair') or {}).get('needed'))}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", choices=("classic", "mixed"), default="classic")
    ap.add_argument("--layouts", type=int, default=100)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--zones", default="7-15", help="classic family: zones per layout")
    ap.add_argument("--radius", default=None, help="zone radius range [m] (classic 250-800, mixed 300-800)")
    ap.add_argument("--gates", default="%d-%d" % GATES_PER_LAYOUT, help="mixed family: gates per layout")
    ap.add_argument("--scatter", default="%d-%d" % SCATTER_ZONES, help="mixed family: other zones per layout")
    ap.add_argument("--seed", type=int, default=0, help="planner seed")
    ap.add_argument("--old", default=None, help="an older source tree to plan side by side")
    ap.add_argument("--new", default=None, help="the tree to measure (default: this one)")
    ap.add_argument("--json", default=None, help="write every row here")
    ap.add_argument("--show-failures", action="store_true", help="(always on; kept for old commands)")
    args = ap.parse_args()
    zr = tuple(int(v) for v in args.zones.split("-"))
    gr = tuple(int(v) for v in args.gates.split("-"))
    sr = tuple(int(v) for v in args.scatter.split("-"))
    rr = tuple(float(v) for v in (args.radius or ("250-800" if args.family == "classic" else "300-800")).split("-"))
    base = load_scenario(DEFAULT_SCENARIO)
    here = args.new or str(Path(__file__).resolve().parents[1])
    trees = {"new": here} if args.old is None else {"old": args.old, "new": here}
    print(f"# {args.family} layouts {args.first}..{args.first + args.layouts - 1}: radius {rr} m"
          f"{', zones %s' % (zr,) if args.family == 'classic' else ', gates %s, other zones %s' % (gr, sr)}; "
          f"default planner (NI-GWO 245 x 60, "
          f"staged), seed {args.seed}; trees {trees}; load {os.getloadavg()[0]:.2f}", flush=True)
    children = {name: Child(tree, args.seed) for name, tree in trees.items()}
    rows: dict[str, list[dict]] = {name: [] for name in trees}
    rejected = 0
    kinds: dict[str, int] = {}
    try:
        for i, k in enumerate(range(args.first, args.first + args.layouts)):
            sc, rej = (random_layout(k, base, zr, rr) if args.family == "classic"
                       else mixed_layout(k, base, rr, gr, sr))
            rejected += rej
            kind = f"{sc.formation.kind.value}-{sc.n_uav}"
            kinds[kind] = kinds.get(kind, 0) + 1
            order = list(trees) if i % 2 == 0 else list(trees)[::-1]
            for name in order:
                r = children[name].plan(k, sc.to_dict())
                r["formation"] = kind
                r["zones"] = len(sc.nfz)
                rows[name].append(r)
    finally:
        for c in children.values():
            c.close()
    n = args.layouts
    print(f"layouts {n}, unsolvable draws rejected {rejected}; formations "
          + " ".join(f"{k}:{v}" for k, v in sorted(kinds.items())))
    for name in trees:
        print(_line(name, rows[name]))
        fixed = [r["repair"] for r in rows[name] if (r.get("repair") or {}).get("needed")]
        if fixed:
            print(f"     repairs: {sum(f['feasible_after'] for f in fixed)}/{len(fixed)} made feasible, rows "
                  f"{min(f['rows'] for f in fixed)}-{max(f['rows'] for f in fixed)}, restarts "
                  f"{sum(f['restarts'] for f in fixed)}, wall {min(f['wall_s'] for f in fixed):.2f}-"
                  f"{max(f['wall_s'] for f in fixed):.2f} s; " + "; ".join(
                      f"layout {r['k']}: {r['repair']['before']}" for r in rows[name]
                      if (r.get("repair") or {}).get("needed")))
    if "old" in rows:
        to = statistics.median(r["time_s"] for r in rows["old"])
        tn = statistics.median(r["time_s"] for r in rows["new"])
        same = sum(a["fitness"] == b["fitness"] for a, b in zip(rows["old"], rows["new"]))
        kept = sum(a["fitness"] == b["fitness"] for a, b in zip(rows["old"], rows["new"]) if a["feasible"])
        print(f"median plan time new/old {tn / to:.3f}; same plans {same}/{n} "
              f"(of the {sum(a['feasible'] for a in rows['old'])} feasible in old: {kept} identical); "
              f"load {os.getloadavg()[0]:.2f}")
    for name in trees:
        for r in rows[name]:
            if not r["feasible"]:
                print(f"  {name} layout {r['k']} ({r['formation']}, {r['zones']} zones): {r['message']}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
