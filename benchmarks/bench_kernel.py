"""The fused cost kernel on the populations of one real run.

    python benchmarks/bench_kernel.py [--scenario paper-5uav-v-11nfz] [--seed 0] [--repeats 3]

Records the 60 populations one NI-GWO run (245 x 60, plain) evaluates, then times
``raw_terms_numba`` over all of them (best of ``--repeats``), per row on a uniformly random
population and on the converged last ones, and the numpy reference on one population.  Measures
and prints; never passes or fails.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from gcs_planner.model.costs import raw_terms_numpy
from gcs_planner.model.kernels import raw_terms_numba
from gcs_planner.model.problem import build_problem
from gcs_planner.optimize import minimize
from gcs_planner.scenario import load_scenario


def best_of(fn, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper-5uav-v-11nfz")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    p = build_problem(load_scenario(args.scenario))
    pops: list[np.ndarray] = []

    def rec(X):
        pops.append(X.copy())
        return p.fun(X)

    minimize(rec, p.bounds, method="ni-gwo", n_agents=245, maxiter=60, rng=args.seed)
    model = p.model
    raw_terms_numba(model, pops[0][:2])  # JIT / cache load
    rows = sum(len(X) for X in pops)
    t_all = best_of(lambda: [raw_terms_numba(model, X) for X in pops], args.repeats)
    b = p.bounds
    Xr = b[:, 0] + np.random.default_rng(1).random((2450, p.dim)) * (b[:, 1] - b[:, 0])
    Xc = np.vstack(pops[-20:])
    t_r = best_of(lambda: raw_terms_numba(model, Xr), args.repeats) / len(Xr)
    t_c = best_of(lambda: raw_terms_numba(model, Xc), args.repeats) / len(Xc)
    t_np = best_of(lambda: raw_terms_numpy(model, pops[0]), args.repeats) / len(pops[0])
    print(f"{args.scenario}, NI-GWO 245 x 60 seed {args.seed}: {len(pops)} calls, {rows} rows; "
          f"load {os.getloadavg()[0]:.2f}")
    print(f"  kernel over the run's populations  {t_all * 1e3:8.1f} ms  ({t_all / rows * 1e6:.2f} us/row)")
    print(f"  kernel, uniformly random rows      {t_r * 1e6:8.2f} us/row")
    print(f"  kernel, converged rows (last 20)   {t_c * 1e6:8.2f} us/row")
    print(f"  numpy reference, first population  {t_np * 1e6:8.2f} us/row  ({t_np / t_r:.0f}x the kernel)")


if __name__ == "__main__":
    main()
