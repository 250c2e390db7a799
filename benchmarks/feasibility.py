"""Feasibility bar: NI-GWO at 245 x 60 on every embedded paper scenario, plain vs staged.

Prints, per scenario and mode, the seeds (out of N) whose plan has 0 no-fly-zone crossings and
0 conflicts (exact metrics), the median fitness, the median planner time and the seeds whose plan
also keeps every other limit (terrain clearance, altitude, yaw, pitch).

    python benchmarks/feasibility.py [--seeds 20] [--algorithm ni-gwo] [--scenarios a,b,...]

Measures and prints; never passes or fails.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from gcs_planner.model import build_problem
from gcs_planner.planner import construct_detour, plan_mission
from gcs_planner.scenario import list_scenarios, load_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--algorithm", default="ni-gwo")
    ap.add_argument("--scenarios", default="")
    args = ap.parse_args()
    names = [s for s in args.scenarios.split(",") if s] or [n for n, _ in list_scenarios() if n.startswith("paper-")]
    print(f"# {args.algorithm}, default budget, seeds 0..{args.seeds - 1}; load {os.getloadavg()[0]:.2f}")
    print(f"{'scenario':28s} {'mode':7s} {'feasible':>9s} {'all limits':>10s} {'median fit':>11s} {'median s':>9s}")
    for name in names:
        sc = load_scenario(name)
        problem = build_problem(sc)
        problem.fun(np.zeros((1, problem.dim)))  # compile / load the kernels outside the timing
        construct_detour(problem)
        for mode, polish in (("plain", False), ("staged", True)):
            feas = ok = 0
            fits, times = [], []
            for seed in range(args.seeds):
                t0 = time.perf_counter()
                plan = plan_mission(sc, algorithm=args.algorithm, seed=seed, polish=polish, problem=problem)
                times.append(time.perf_counter() - t0)
                fits.append(plan.fitness)
                feas += plan.metrics["feasible"]
                ok += plan.metrics["constraints_ok"]
            print(f"{name:28s} {mode:7s} {feas:>5d}/{args.seeds:<3d} {ok:>6d}/{args.seeds:<3d} "
                  f"{statistics.median(fits):11.1f} {statistics.median(times):9.3f}", flush=True)


if __name__ == "__main__":
    main()
