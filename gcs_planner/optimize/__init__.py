"""Population optimizers of gcs-planner behind one scipy-like front door.

>>> from gcs_planner.optimize import minimize, ALGORITHMS, OptimizeResult, DEFAULT_BUDGETS
>>> res = minimize(fun, bounds, method="ni-gwo", rng=1)   # doctest: +SKIP

``fun(X) -> f`` sees the whole population (``(n, dim) -> (n,)``); all five methods (NI-GWO, GWO,
MP-GWO, PSO, ABC) are vectorised over it and loop over iterations only.  Rules, readings of the
paper's ambiguous equations and the budget accounting: ``docs/algorithms.md``.
Pure package: numpy only, no I/O, no global RNG.
"""

from gcs_planner.optimize.driver import (
    ALGORITHMS,
    DEFAULT_BUDGETS,
    Evaluator,
    Solver,
    minimize,
    solver_class,
)
from gcs_planner.optimize.result import OptimizeResult

__all__ = [
    "ALGORITHMS",
    "DEFAULT_BUDGETS",
    "Evaluator",
    "OptimizeResult",
    "Solver",
    "minimize",
    "solver_class",
]
