"""Population optimizers of gcs-planner behind one scipy-like front door.

>>> from gcs_planner.optimize import minimize, ALGORITHMS, OptimizeResult, DEFAULT_BUDGETS
>>> res = minimize(fun, bounds, method="ni-gwo", rng=1)   # doctest: +SKIP

``fun(X) -> f`` sees the whole population (``(n, dim) -> (n,)``; ``vectorized=False`` for a
scalar ``f(x) -> float``); all five methods (NI-GWO, GWO, MP-GWO, PSO, ABC) are vectorised over
it and loop over iterations only.  ``x0``, ``scipy.optimize.Bounds``, ``tol`` / ``atol`` and
scipy's callback styles are accepted; the result is a dict with attribute access (a
``scipy.optimize.OptimizeResult`` when scipy.optimize is loaded).  Rules, readings of the paper's
ambiguous equations and the budget accounting: ``docs/algorithms.md``.
Pure package: numpy, plus numba for the fused hunting step and the clipping (``hunt.py``,
``fastclip.py``); no I/O, no global RNG; scipy is never imported.
"""

from gcs_planner.optimize.driver import (
    ALGORITHMS,
    DEFAULT_BUDGETS,
    Evaluator,
    OptimizeWarning,
    Solver,
    minimize,
    solver_class,
)
from gcs_planner.optimize.result import STATUS, OptimizeResult

__all__ = [
    "ALGORITHMS",
    "DEFAULT_BUDGETS",
    "Evaluator",
    "OptimizeResult",
    "OptimizeWarning",
    "STATUS",
    "Solver",
    "minimize",
    "solver_class",
]
