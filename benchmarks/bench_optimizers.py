"""Wall time and fitness of the five optimizers on shifted 40-d sphere and Rastrigin.

Run on demand (never pass/fail; the machine is shared, timings are indicative):

    python benchmarks/bench_optimizers.py                 # every method at 245 x 60
    python benchmarks/bench_optimizers.py --budget table  # Table A2 budgets (PSO, ABC 300 x 100)
    python benchmarks/bench_optimizers.py --dim 20 --runs 7

Prints per method and function: rows evaluated, median wall time of ``--runs`` seeds, and the
median / best / worst fitness reached, plus random search at the same evaluations.
"""

from __future__ import annotations

import argparse
import statistics

from gcs_planner.optimize import ALGORITHMS, DEFAULT_BUDGETS, minimize
from gcs_planner.optimize.testfunctions import random_search, shifted


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=40)
    ap.add_argument("--runs", type=int, default=5, help="seeds per method and function")
    ap.add_argument("--budget", choices=["equal", "table"], default="equal",
                    help="equal: 245 x 60 for all; table: Table A2 per method")
    ap.add_argument("--functions", default="sphere,rastrigin")
    args = ap.parse_args()

    print(f"dim {args.dim}, {args.runs} seeds, budget {args.budget}")
    print(f"{'function':<10} {'method':<7} {'agents x iter':>13} {'nfev':>6} {'wall ms':>8} "
          f"{'median f':>12} {'best f':>12} {'worst f':>12}")
    for name in args.functions.split(","):
        fn = shifted(name, args.dim, seed=0)
        for method in ALGORITHMS:
            n, it = DEFAULT_BUDGETS[method] if args.budget == "table" else (245, 60)
            res = [minimize(fn, fn.bounds, method=method, n_agents=n, maxiter=it, rng=s)
                   for s in range(args.runs)]
            f = [r.fun for r in res]
            wall = statistics.median(r.wall_time_s for r in res) * 1e3
            print(f"{name:<10} {method:<7} {f'{n} x {it}':>13} {res[0].nfev:>6} {wall:>8.1f} "
                  f"{statistics.median(f):>12.4g} {min(f):>12.4g} {max(f):>12.4g}")
        rs = [random_search(fn, fn.bounds, nfev=245 * 60, rng=s) for s in range(args.runs)]
        f = [r.fun for r in rs]
        wall = statistics.median(r.wall_time_s for r in rs) * 1e3
        print(f"{name:<10} {'random':<7} {'-':>13} {rs[0].nfev:>6} {wall:>8.1f} "
              f"{statistics.median(f):>12.4g} {min(f):>12.4g} {max(f):>12.4g}")


if __name__ == "__main__":
    main()
