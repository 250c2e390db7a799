"""Wall time and fitness of the five optimizers on shifted 40-d sphere and Rastrigin.

Run on demand (never pass/fail; the machine is shared, timings are indicative):

    python benchmarks/bench_optimizers.py                 # every method at 245 x 60
    python benchmarks/bench_optimizers.py --budget table  # Table A2 budgets (PSO, ABC 300 x 100)
    python benchmarks/bench_optimizers.py --dim 20 --runs 7
    python benchmarks/bench_optimizers.py --functions planning --runs 15 --variants

Prints per method and function: rows evaluated, median wall time of ``--runs`` seeds, and the
median / lower quartile / upper quartile fitness reached, plus random search at the same
evaluations.  ``planning`` is the paper model of the default scenario (``gcs_planner.model``);
there MP-GWO gets the problem's ``components`` and ``repair`` (as the planner passes them) and
an extra row "mp-gwo[plain]" without them.  ``--variants`` adds NI-GWO with the literal
"scalar" reading of eq. 28's rand.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from gcs_planner.optimize import ALGORITHMS, DEFAULT_BUDGETS, minimize
from gcs_planner.optimize.testfunctions import random_search, shifted

SCENARIO = "paper-5uav-v-11nfz"


def problem_for(name: str, dim: int):
    """(fun, bounds, extra keyword arguments per method label)."""
    if name != "planning":
        fn = shifted(name, dim, seed=0)
        return fn, fn.bounds, {}
    from gcs_planner.model.problem import build_problem
    from gcs_planner.scenario import load_scenario

    prob = build_problem(load_scenario(SCENARIO))
    prob.fun(np.tile(prob.bounds.mean(axis=1), (2, 1)))  # numba JIT outside the timing
    return prob.fun, prob.bounds, {"mp-gwo": {"components": prob.components,
                                              "repair": prob.repair},
                                   "mp-gwo[plain]": {}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=40)
    ap.add_argument("--runs", type=int, default=5, help="seeds per method and function")
    ap.add_argument("--budget", choices=["equal", "table"], default="equal",
                    help="equal: 245 x 60 for all; table: Table A2 per method")
    ap.add_argument("--functions", default="sphere,rastrigin",
                    help="comma list of sphere, rastrigin, ackley, rosenbrock, planning")
    ap.add_argument("--variants", action="store_true", help="add ni-gwo[scalar]")
    args = ap.parse_args()

    print(f"dim {args.dim}, {args.runs} seeds, budget {args.budget}")
    print(f"{'function':<10} {'method':<14} {'agents x iter':>13} {'nfev':>6} {'wall ms':>8} "
          f"{'median f':>11} {'q25 f':>11} {'q75 f':>11}")

    def row(name, label, res):
        f = np.array([r.fun for r in res])
        q25, q50, q75 = np.percentile(f, [25, 50, 75])
        wall = statistics.median(r.wall_time_s for r in res) * 1e3
        budget = f"{res[0].params.get('n_agents', '-')} x {res[0].params.get('maxiter', '-')}"
        print(f"{name:<10} {label:<14} {budget:>13} {res[0].nfev:>6} {wall:>8.1f} "
              f"{q50:>11.4g} {q25:>11.4g} {q75:>11.4g}", flush=True)

    for name in args.functions.split(","):
        fun, bounds, extra = problem_for(name, args.dim)
        labels = list(ALGORITHMS) + (["ni-gwo[scalar]"] if args.variants else [])
        labels += [k for k in extra if k not in labels]
        for label in labels:
            method = label.split("[")[0]
            kw = dict(extra.get(label, {}))
            if label == "ni-gwo[scalar]":
                kw["options"] = {"leader_rand": "scalar"}
            n, it = DEFAULT_BUDGETS[method] if args.budget == "table" else (245, 60)
            row(name, label, [minimize(fun, bounds, method=method, n_agents=n, maxiter=it,
                                       rng=s, **kw) for s in range(args.runs)])
        row(name, "random", [random_search(fun, bounds, nfev=245 * 60, rng=s)
                             for s in range(args.runs)])


if __name__ == "__main__":
    main()
