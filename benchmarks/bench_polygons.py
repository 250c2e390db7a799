"""Planning time with polygon zones against the same layout with its zones as circles, side by side.

    python benchmarks/bench_polygons.py [--runs 7] [--scenario paper-5uav-v-11nfz] [--quick]

The layout: every cylinder of the scenario is replaced by a concave polygonal prism centred on it
(in turn a 10-point star, a U and an L, each turned by a seeded angle, sized to the cylinder's
radius, its top kept).  The circle layouts are made from those polygons: each polygon's
**equal-area** cylinder (centred on the polygon's area centroid, radius sqrt(area / pi)) and its
**circumscribed** cylinder (the smallest circle about the centroid holding every vertex).  Each seed
plans the three layouts one after the other (NI-GWO, the scenario's default budget, staged),
``--reps`` times, keeping each plan's least CPU time (the least contended run: on the shared
machine the load moves the CPU time of a plan by +-50 %); the table prints the median over seeds
of those times for each layout, the ratio to the equal-area circles (of the medians, and the
median of the per-seed ratios), the feasible plans (exact tests) and the construction time.  Also the
fused cost kernel alone (us per row, a 245-row population) per layout.

Measures and prints; never passes or fails.  Note the machine load printed beside the figures.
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
from gcs_planner.model.kernels import raw_terms_numba
from gcs_planner.plan import ring_area_m2
from gcs_planner.planner import plan_mission
from gcs_planner.scenario import DEFAULT_SCENARIO, Scenario, load_scenario


def _load() -> str:
    return "load %.2f %.2f %.2f" % os.getloadavg()


def _shape(kind: int, r: float) -> np.ndarray:
    """A concave ring about (0, 0) whose vertices reach about ``r``: 0 star, 1 U, 2 L."""
    if kind == 0:
        a = np.arange(10) * 2 * np.pi / 10
        rr = np.where(np.arange(10) % 2 == 0, 1.15 * r, 0.6 * r)
        return np.stack([rr * np.cos(a), rr * np.sin(a)], axis=1)
    s = r / 1.2
    if kind == 1:  # a U open to +y
        pts = [(-1, -1), (1, -1), (1, 1), (0.45, 1), (0.45, -0.35), (-0.45, -0.35), (-0.45, 1), (-1, 1)]
    else:  # an L
        pts = [(-1, -1), (1, -1), (1, -0.2), (-0.2, -0.2), (-0.2, 1), (-1, 1)]
    return s * np.asarray(pts, dtype=float)


def _centroid(ring: np.ndarray) -> np.ndarray:
    q = np.roll(ring, -1, axis=0)
    cross = ring[:, 0] * q[:, 1] - q[:, 0] * ring[:, 1]
    a = cross.sum() / 2
    return np.array([((ring[:, 0] + q[:, 0]) * cross).sum(), ((ring[:, 1] + q[:, 1]) * cross).sum()]) / (6 * a)


def layouts(base: Scenario, seed: int = 3) -> dict[str, Scenario]:
    """{"polygons", "circles (equal area)", "circles (circumscribed)"}: the base scenario's zones
    as concave prisms, and those prisms as cylinders."""
    rng = np.random.default_rng(seed)
    tree = copy.deepcopy(base.to_dict())
    polys, eq, circ = [], [], []
    for k, z in enumerate(tree["nfz"]):
        ang = rng.uniform(0, 2 * np.pi)
        rot = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
        ring = _shape(k % 3, z["radius_m"]) @ rot.T + [z["x_m"], z["y_m"]]
        polys.append({"name": f"P{k}", "points_m": ring.tolist(), "ceiling_m": z["height_m"]})
        c = _centroid(ring)
        eq.append({"x_m": float(c[0]), "y_m": float(c[1]), "radius_m": math.sqrt(abs(ring_area_m2(ring)) / math.pi),
                   "height_m": z["height_m"]})
        circ.append({"x_m": float(c[0]), "y_m": float(c[1]),
                     "radius_m": float(np.linalg.norm(ring - c, axis=1).max()), "height_m": z["height_m"]})
    out = {}
    for name, nfz, nfz_polygon in (("polygons", [], polys), ("circles (equal area)", eq, []),
                                   ("circles (circumscribed)", circ, [])):
        t = dict(copy.deepcopy(tree), nfz=nfz, name=f"{base.name}-{name.split()[0]}")
        if nfz_polygon:
            t["nfz_polygon"] = nfz_polygon
        try:
            out[name] = Scenario.from_dict(t, f"<bench:{name}>")
        except Exception as exc:  # a layout whose circle covers a slot: reported, not run
            print(f"# {name}: {exc}")
    return out


def kernel_us_per_row(sc: Scenario, rows: int = 245, repeats: int = 15) -> float:
    """CPU time [us] per row of the fused cost kernel (best of ``repeats``), a population near the
    detour construction (what the search evaluates most) and a uniform one, half each."""
    from gcs_planner.planner import construct_detour

    p = build_problem(sc)
    rng = np.random.default_rng(0)
    b = p.bounds
    x0 = construct_detour(p)
    near = np.clip(x0 + rng.standard_normal((rows // 2, p.dim)) * 0.03 * (b[:, 1] - b[:, 0]), b[:, 0], b[:, 1])
    X = np.vstack([near, rng.uniform(b[:, 0], b[:, 1], (rows - rows // 2, p.dim))])
    raw_terms_numba(p.model, X[:2])  # compiled / loaded
    best = math.inf
    for _ in range(repeats):
        t0 = time.process_time()
        raw_terms_numba(p.model, X)
        best = min(best, time.process_time() - t0)
    return 1e6 * best / rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="seeds (each plans every layout once)")
    ap.add_argument("--scenario", default=DEFAULT_SCENARIO)
    ap.add_argument("--reps", type=int, default=3, help="repetitions of each (seed, layout); the least CPU kept")
    ap.add_argument("--quick", action="store_true", help="3 seeds at a quarter of the budget")
    args = ap.parse_args()
    base = load_scenario(args.scenario)
    lay = layouts(base)
    kw = {"n_agents": 60, "n_iter": 15} if args.quick else {}
    runs = 3 if args.quick else args.runs
    print(f"# {args.scenario}: {len(base.nfz)} zones as concave prisms vs circles; {runs} seeds, "
          f"{'60 x 15' if args.quick else 'default budget'}, staged; {_load()}")
    for name, sc in lay.items():
        print(f"{name:26s} kernel {kernel_us_per_row(sc):7.1f} us/row  {_load()}")
    problems = {name: build_problem(sc) for name, sc in lay.items()}
    for name, sc in lay.items():  # warm: kernels loaded, the construction compiled
        plan_mission(sc, n_agents=10, n_iter=2, seed=0, problem=problems[name])
    wall: dict[str, list[float]] = {n: [] for n in lay}
    cpu: dict[str, list[float]] = {n: [] for n in lay}
    cons: dict[str, list[float]] = {n: [] for n in lay}
    feas: dict[str, int] = {n: 0 for n in lay}
    for seed in range(runs):
        best_c = {n: math.inf for n in lay}
        best_w = {n: math.inf for n in lay}
        best_k = {n: math.inf for n in lay}
        ok = {n: False for n in lay}
        for _ in range(args.reps):  # the same plan again: the least contended run of each is kept
            for name, sc in lay.items():
                t0, c0 = time.perf_counter(), time.process_time()
                plan = plan_mission(sc, seed=seed, problem=problems[name], **kw)
                best_c[name] = min(best_c[name], time.process_time() - c0)
                best_w[name] = min(best_w[name], time.perf_counter() - t0)
                best_k[name] = min(best_k[name], plan.algorithm_params["stages"]["construction_s"])
                ok[name] = bool(plan.success)  # the same seed gives the same plan
        for name in lay:
            cpu[name].append(best_c[name])
            wall[name].append(best_w[name])
            cons[name].append(best_k[name])
            feas[name] += ok[name]
        print(f"  seed {seed} done; {_load()}", flush=True)
    eq, cc = "circles (equal area)", "circles (circumscribed)"
    print(f"# per layout: median over seeds of the least CPU time of {args.reps} runs of each plan; ratios: of the "
          f"medians, and (in brackets) the median of the per-seed ratios")
    print(f"{'layout':26s} {'wall s':>8s} {'CPU s':>8s} {'/ equal-area':>18s} {'/ circumscribed':>18s} "
          f"{'construction s':>15s} feasible")

    def ratio(name: str, ref: str) -> str:
        if ref not in cpu:
            return "-"
        per_seed = statistics.median([a / b for a, b in zip(cpu[name], cpu[ref])])
        return f"{statistics.median(cpu[name]) / statistics.median(cpu[ref]):.2f} ({per_seed:.2f})"

    for name in lay:
        print(f"{name:26s} {statistics.median(wall[name]):8.3f} {statistics.median(cpu[name]):8.3f} "
              f"{ratio(name, eq):>18s} {ratio(name, cc):>18s} {statistics.median(cons[name]):15.3f} {feas[name]}/{runs}")
    print(f"# done; {_load()}")


if __name__ == "__main__":
    main()
