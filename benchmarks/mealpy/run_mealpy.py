"""Worker for ``benchmarks/mealpy_compare.py``: runs mealpy's OriginalGWO inside the mealpy venv.

Usage (done by the compare script): ``.venv-mealpy/bin/python run_mealpy.py '<json spec>'``.
``spec["cases"]``: a list of ``{"name", "epoch", "init"}``; ``init`` is None (mealpy's own
uniform start) or a ``{seed: path.npy}`` map of ``(pop_size, dim)`` starting populations.
Prints one JSON object on stdout: per case and seed the wall time of ``model.solve`` [s], the
best fitness, and the objective calls counted by a wrapper (one row per call in mealpy).
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np


def main() -> None:
    spec = json.loads(sys.argv[1])
    sys.path.insert(0, spec["bench_dir"])
    from fitness import make_fitness  # noqa: E402  (shared with the compare script)

    fun, bounds = make_fitness(spec)
    fun(np.tile(bounds.mean(axis=1), (2, 1)))  # warm-up (numba JIT) outside the timing

    import mealpy
    from mealpy import FloatVar, GWO

    counter = [0]

    def obj(x):
        counter[0] += 1
        return float(fun(np.asarray(x, dtype=np.float64)[None, :])[0])

    problem = {"obj_func": obj, "bounds": FloatVar(lb=bounds[:, 0].tolist(),
                                                   ub=bounds[:, 1].tolist()),
               "minmax": "min", "log_to": None}
    cases = {}
    for case in spec["cases"]:
        runs = []
        for seed in spec["seeds"]:
            start = None
            if case.get("init"):
                start = np.load(case["init"][str(seed)])
            counter[0] = 0
            model = GWO.OriginalGWO(epoch=case["epoch"], pop_size=spec["pop_size"])
            t0 = time.perf_counter()
            best = model.solve(problem, seed=seed, starting_solutions=start)
            wall = time.perf_counter() - t0
            runs.append({"seed": seed, "wall_s": wall, "fun": float(best.target.fitness),
                         "nfev": counter[0]})
        cases[case["name"]] = runs
    print(json.dumps({"mealpy": mealpy.__version__, "numpy": np.__version__, "cases": cases}))


if __name__ == "__main__":
    main()
