"""What the scipy spelling of ``minimize`` costs and does (issue 22): a scalar objective called
row by row (``vectorized=False``) against the same objective vectorized, and the ``tol`` stop
per method.

    python benchmarks/bench_scipy_api.py [--runs 5] [--part scalar|tol|all]

* **scalar**: NI-GWO 245 x 60 (14,700 rows) on three objectives, each vectorized and row by row,
  interleaved per run (same load), median wall time: a free objective (``x[0]``, 30-d), scipy's
  ``rosen`` (30-d: ``rosen(X.T)`` vectorized, ``rosen(x)`` per row) and the default scenario's
  planning fitness (100-d, the fused numba kernel: one call per batch, or one per row).
* **tol**: every method at 245 x 1000 on the shifted 12-d sphere plus 1 (a relative tolerance
  needs a mean away from 0), ``tol`` 1e-2 and 1e-4, ``atol`` 1e-6: the iteration the run stopped
  at (status 0: converged, 2: maxiter) and the best value, seeds 0-2.

Measures and prints; never passes or fails.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from gcs_planner.optimize import ALGORITHMS, minimize
from gcs_planner.optimize.testfunctions import shifted_sphere


def _scalar_part(runs: int) -> None:
    from scipy.optimize import rosen

    from gcs_planner.model import build_problem
    from gcs_planner.scenario import DEFAULT_SCENARIO, load_scenario

    pb = build_problem(load_scenario(DEFAULT_SCENARIO))
    pb.fun(np.zeros((2, pb.dim)))  # compile / load the kernel
    cases = {
        "free x[0], 30-d": (np.tile([-1.0, 1.0], (30, 1)), lambda X: X[:, 0], lambda x: x[0]),
        "scipy rosen, 30-d": (np.tile([-2.0, 2.0], (30, 1)), lambda X: rosen(X.T), rosen),
        "planning fitness, 100-d": (pb.bounds, pb.fun, lambda x: pb.fun(x[None])[0]),
    }
    print(f"# vectorized vs vectorized=False, NI-GWO 245 x 60, median of {runs}; load {os.getloadavg()[0]:.2f}")
    print(f"{'objective':26s} {'vectorized ms':>14s} {'row by row ms':>14s} {'ratio':>7s} {'us/row extra':>13s} "
          f"{'same result':>11s}")
    for name, (bounds, vec, row) in cases.items():
        tv, tr, same = [], [], True
        for r in range(runs):
            for which in (("v", "r") if r % 2 == 0 else ("r", "v")):
                t0 = time.perf_counter()
                res = minimize(vec if which == "v" else row, bounds, method="ni-gwo", rng=r,
                               vectorized=which == "v")
                (tv if which == "v" else tr).append(time.perf_counter() - t0)
                if which == "v":
                    fv = res.fun
                else:
                    fr = res.fun
            same &= bool(np.isclose(fv, fr, rtol=1e-9, atol=0))
        v, rr = statistics.median(tv), statistics.median(tr)
        print(f"{name:26s} {v * 1e3:14.1f} {rr * 1e3:14.1f} {rr / v:7.1f} {(rr - v) / 14700 * 1e6:13.1f} "
              f"{'yes' if same else 'no':>11s}")


def _tol_part() -> None:
    sphere = shifted_sphere(12, seed=3)
    bounds = sphere.bounds

    def fn(X):  # minimum 1, not 0: a relative tolerance needs |mean| away from 0 (as in scipy's DE)
        return sphere(X) + 1.0

    print(f"# tol / atol stop, 245 x 1000 (245,000 rows at most), shifted 12-d sphere + 1, seeds 0-2; "
          f"load {os.getloadavg()[0]:.2f}")
    print(f"{'method':8s} {'rule':>18s} {'stopped at nit':>16s} {'status':>8s} {'median best f - 1':>18s}")
    for method in ALGORITHMS:
        for label, kw in (("tol 1e-2", {"tol": 1e-2}), ("tol 1e-4", {"tol": 1e-4}),
                          ("atol 1e-6", {"atol": 1e-6})):
            res = [minimize(fn, bounds, method=method, n_agents=245, maxiter=1000, rng=s, **kw)
                   for s in range(3)]
            print(f"{method:8s} {label:>18s} {'/'.join(str(r.nit) for r in res):>16s} "
                  f"{'/'.join(str(r.status) for r in res):>8s} "
                  f"{statistics.median(r.fun for r in res) - 1.0:18.3g}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--part", choices=("scalar", "tol", "all"), default="all")
    args = ap.parse_args()
    if args.part in ("scalar", "all"):
        _scalar_part(args.runs)
    if args.part in ("tol", "all"):
        _tol_part()


if __name__ == "__main__":
    main()
