"""Planner speed: the default plan, first-run (compile) cost, and scaling with the problem size.

    python benchmarks/bench_planner.py [--runs 15] [--quick]

1. median wall time of ``plan_mission(default scenario)`` (NI-GWO 245 x 60, staged), one process,
   kernels warm;
2. what a user waits for in a fresh process: ``gcs-planner``'s first plan with a cold numba cache
   (compilation) and with a warm on-disk cache;
3. scaling: UAVs 3 -> 30, no-fly zones 11 -> 100, inner nodes 5 -> 40, population 50 -> 1000,
   scenarios generated from the default one; time per plan and per evaluated row.

Measures and prints; never passes or fails.  Note the machine load printed beside the figures.
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from gcs_planner.model import build_problem
from gcs_planner.planner import plan_mission
from gcs_planner.scenario import DEFAULT_SCENARIO, Scenario, load_scenario

FIRST_RUN = (
    "import time; t0 = time.perf_counter()\n"
    "from gcs_planner.scenario import load_scenario\n"
    "from gcs_planner.planner import plan_mission\n"
    "sc = load_scenario('paper-5uav-v-11nfz'); t1 = time.perf_counter()\n"
    "plan_mission(sc, seed=0); t2 = time.perf_counter()\n"
    "plan_mission(sc, seed=1); t3 = time.perf_counter()\n"
    "print(f'{t1 - t0:.3f} {t2 - t1:.3f} {t3 - t2:.3f}')\n"
)


def _load() -> str:
    return "load %.2f %.2f %.2f" % os.getloadavg()


def first_run(cold: bool) -> tuple[float, float, float]:
    """(import+load s, first plan s, second plan s) in a fresh interpreter."""
    env = dict(os.environ)
    tmp = None
    if cold:
        tmp = tempfile.TemporaryDirectory()
        env["NUMBA_CACHE_DIR"] = tmp.name
    try:
        out = subprocess.run([sys.executable, "-c", FIRST_RUN], capture_output=True, text=True, env=env,
                             timeout=600, check=True).stdout.split()
    finally:
        if tmp is not None:
            tmp.cleanup()
    return tuple(float(v) for v in out)  # type: ignore[return-value]


def scaled(base: Scenario, *, n_uav: int | None = None, n_nfz: int | None = None, n_wp: int | None = None) -> Scenario:
    """The default scenario with more UAVs (V formation, 260 m spacing, larger box, the zones that
    would cover a slot dropped), more no-fly zones (random small cylinders in the middle, seeded,
    clear of the slots) or more nodes."""
    tree = copy.deepcopy(base.to_dict())
    tree["name"] = f"scaled-{n_uav}-{n_nfz}-{n_wp}"
    if n_uav is not None:
        tree["formation"]["n_uav"] = n_uav
        tree["formation"]["spacing_m"] = 260.0
        tree["bounds"] = {"x_min_m": -8000.0, "x_max_m": 18000.0, "y_min_m": -8000.0, "y_max_m": 18000.0}
        probe = Scenario.from_dict({**tree, "nfz": []}, "<bench>")
        slots = np.vstack([probe.starts_m(), probe.goals_m()])[:, :2]
        tree["nfz"] = [z for z in tree["nfz"]  # drop the zones the wide formation's slots fall into
                       if np.min(np.hypot(slots[:, 0] - z["x_m"], slots[:, 1] - z["y_m"])) > z["radius_m"] + 100.0]
    if n_wp is not None:
        tree["n_waypoints"] = n_wp
    if n_nfz is not None:
        rng = np.random.default_rng(7)
        zones = list(tree["nfz"])
        probe = Scenario.from_dict(tree, "<bench>")
        slots = np.vstack([probe.starts_m(), probe.goals_m()])[:, :2]
        while len(zones) < n_nfz:
            x, y = rng.uniform(2500.0, 7500.0, 2)
            r = float(rng.uniform(120.0, 250.0))
            if np.min(np.hypot(slots[:, 0] - x, slots[:, 1] - y)) > r + 100.0:
                zones.append({"x_m": float(x), "y_m": float(y), "radius_m": r, "height_m": 2000.0})
        tree["nfz"] = zones[:n_nfz]
    return Scenario.from_dict(tree, "<bench>")


def timed_plans(sc: Scenario, runs: int, **kw) -> tuple[float, int, dict, float]:
    """(median planner wall time [s], nfev, metrics of the last plan, median CPU time [s] of this
    process: on a loaded machine the CPU time is what the wall time would be on an idle core);
    kernels warmed first."""
    problem = build_problem(sc)
    plan_mission(sc, n_agents=10, n_iter=2, seed=0, problem=problem)
    times, cpu = [], []
    plan = None
    for seed in range(runs):
        t0 = time.perf_counter()
        c0 = time.process_time()
        plan = plan_mission(sc, seed=seed, problem=problem, **kw)
        cpu.append(time.process_time() - c0)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), plan.nfev, plan.metrics, statistics.median(cpu)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=15, help="runs of the default plan")
    ap.add_argument("--scale-runs", type=int, default=3, help="runs per scaled case")
    ap.add_argument("--quick", action="store_true", help="skip the fresh-process and scaling parts")
    args = ap.parse_args()
    base = load_scenario(DEFAULT_SCENARIO)

    print(f"# default plan ({DEFAULT_SCENARIO}, NI-GWO 245 x 60, staged), {args.runs} runs; {_load()}")
    for label, kw in (("staged", {}), ("plain", {"polish": False})):
        med, nfev, met, cpu = timed_plans(base, args.runs, **kw)
        print(f"{label:7s} median {med:.3f} s wall, {cpu:.3f} s CPU  ({nfev} rows, {1e6 * med / nfev:.1f} us/row, "
              f"crossings {met['nfz_crossings']}, conflicts {met['conflicts']})  {_load()}")
    if args.quick:
        return

    print(f"\n# fresh process (import + scenario load, first plan, second plan) [s]; {_load()}")
    for cold in (True, False):
        imp, first, second = first_run(cold)
        print(f"{'cold numba cache' if cold else 'warm numba cache':17s} import {imp:.2f}  first plan {first:.2f}  "
              f"second plan {second:.2f}  {_load()}")

    print(f"\n# scaling (median of {args.scale_runs}, staged); {_load()}")
    print(f"{'case':24s} {'dim':>6s} {'rows':>7s} {'plan s':>8s} {'CPU s':>7s} {'us/row':>8s} {'ns/row/(M S Z)':>15s} feasible")
    cases = [("UAVs", dict(n_uav=m)) for m in (3, 5, 10, 20, 30)]
    cases += [("no-fly zones", dict(n_nfz=z)) for z in (11, 25, 50, 100)]
    cases += [("inner nodes", dict(n_wp=d)) for d in (5, 10, 20, 40)]
    for what, kw in cases:
        sc = scaled(base, **kw)
        med, nfev, met, cpu = timed_plans(sc, args.scale_runs)
        M, D, Z = sc.formation.n_uav, sc.n_waypoints, len(sc.nfz)
        work = M * (D + 1) * max(Z, 1)
        label = f"{what} {list(kw.values())[0]}"
        print(f"{label:24s} {M * D * 2:6d} {nfev:7d} {med:8.3f} {cpu:7.3f} {1e6 * cpu / nfev:8.1f} "
              f"{1e9 * cpu / nfev / work:15.2f} {met['feasible']}", flush=True)
    for pop in (50, 100, 245, 500, 1000):
        med, nfev, met, cpu = timed_plans(base, args.scale_runs, n_agents=pop)
        print(f"{'population ' + str(pop):24s} {100:6d} {nfev:7d} {med:8.3f} {cpu:7.3f} {1e6 * cpu / nfev:8.1f} "
              f"{'':15s} {met['feasible']}", flush=True)
    print(f"# done; {_load()}")


if __name__ == "__main__":
    main()
