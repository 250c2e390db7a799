"""The fitness functions of the mealpy comparison, importable from both environments.

``make_fitness(spec) -> (fun, bounds)`` with ``fun(X (n, dim)) -> (n,)`` and bounds ``(dim, 2)``:
``spec["function"]`` is ``"planning"`` (the paper model of ``spec["scenario"]`` through
``gcs_planner.model``), ``"sphere"`` or ``"rastrigin"`` (shifted, ``spec["dim"]`` dims).
"""

from __future__ import annotations

import numpy as np


def make_fitness(spec: dict):
    kind = spec["function"]
    if kind == "planning":
        from gcs_planner.model.problem import build_problem
        from gcs_planner.scenario import load_scenario

        prob = build_problem(load_scenario(spec["scenario"]))
        return prob.fun, np.asarray(prob.bounds, dtype=np.float64)
    from gcs_planner.optimize.testfunctions import shifted

    fn = shifted(kind, int(spec["dim"]), seed=int(spec.get("function_seed", 0)))
    return fn, fn.bounds
