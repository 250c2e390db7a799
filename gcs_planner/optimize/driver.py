"""The front door :func:`minimize` and the method table (scipy's layout).

:func:`solver_class` maps a method name to its :class:`~gcs_planner.optimize.solver.Solver`
subclass; :func:`minimize` builds one and loops over iterations only, calling the callback.  This
module sits above the algorithm modules (which import only :mod:`gcs_planner.optimize.solver`);
each algorithm is imported when it is asked for.  The budget rules are in
:mod:`gcs_planner.optimize.solver`.

Pure module: numpy only, no I/O, no global RNG.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from gcs_planner.errors import ConfigError
from gcs_planner.optimize.result import OptimizeResult
from gcs_planner.optimize.solver import (ALGORITHMS, DEFAULT_BUDGETS, Evaluator, Objective, Options,  # noqa: F401
                                         Solver)

__all__ = ["ALGORITHMS", "DEFAULT_BUDGETS", "Evaluator", "Objective", "Options", "Solver", "minimize",
           "solver_class"]


def solver_class(method: str) -> type[Solver]:
    """The :class:`Solver` subclass implementing ``method`` (one of :data:`ALGORITHMS`)."""
    from gcs_planner.optimize.abc import ABCSolver
    from gcs_planner.optimize.gwo import GWOSolver
    from gcs_planner.optimize.mp_gwo import MPGWOSolver
    from gcs_planner.optimize.ni_gwo import NIGWOSolver
    from gcs_planner.optimize.pso import PSOSolver

    table: dict[str, type[Solver]] = {
        "ni-gwo": NIGWOSolver, "gwo": GWOSolver, "mp-gwo": MPGWOSolver,
        "pso": PSOSolver, "abc": ABCSolver,
    }
    key = str(method).lower().replace("_", "-")
    if key not in table:
        raise ConfigError(f"unknown method {method!r}; choose one of {', '.join(ALGORITHMS)}",
                          field="method")
    return table[key]


def minimize(fun: Objective, bounds: Any, args: Any = (), *, method: str = "ni-gwo",
             n_agents: int | None = None, maxiter: int | None = None,
             maxfev: int | None = None, rng: Any = None,
             callback: Callable[[OptimizeResult], bool | None] | None = None,
             init: Any = None, components: Objective | None = None,
             repair: Callable[[np.ndarray], np.ndarray] | None = None,
             options: dict[str, Any] | None = None,
             fitness_of: Callable[[np.ndarray], np.ndarray] | None = None) -> OptimizeResult:
    """Minimise a population-vectorised objective inside a box.

    Parameters
    ----------
    fun : ``fun(X, *args) -> f``, X float64 ``(n, dim)`` (n varies by call), f ``(n,)``. May
        return inf; NaN is treated as inf.  Receives a copy of the (clipped) rows.
    bounds : ``(dim, 2)`` array of [low, high]; every evaluated row lies inside (rows are clipped).
    args : extra arguments of ``fun`` (and of ``components``), a tuple (a single non-tuple value
        is wrapped), as in scipy.
    method : one of :data:`ALGORITHMS` (``"ni-gwo"``, ``"gwo"``, ``"mp-gwo"``, ``"pso"``, ``"abc"``).
    n_agents : population size; default :data:`DEFAULT_BUDGETS` (Table A2).
    maxiter : iterations, COUNTING THE INITIAL POPULATION as iteration 0 (``maxiter - 1`` moves);
        default :data:`DEFAULT_BUDGETS`, or with only ``maxfev`` given, ``ceil(maxfev / rows per
        iteration)`` so the schedules span the budget.  ``n_agents * maxiter`` rows are evaluated
        (ABC: ``2 * food_number * maxiter``) unless ``maxfev`` binds first.
    maxfev : exact budget of rows evaluated (all methods); the iteration that reaches it is
        evaluated partially (the rows past the budget are not evaluated and get fitness inf) and
        the run ends with ``nfev == maxfev`` and message "maximum number of function evaluations
        reached".
    rng : None, int seed or ``np.random.Generator`` (``np.random.default_rng(rng)`` once); the
        same seed gives a bit-identical result.
    callback : ``callback(intermediate: OptimizeResult) -> bool | None`` after each iteration;
        returning True or raising StopIteration ends the run with ``success`` unchanged (True iff
        a finite value was found) and ``message`` "stopped by callback at iteration k".
    init : optional ``(m, dim)`` initial rows, clipped into the box; they fill the first
        ``min(m, P)`` rows of the initial population (ABC: of the food sources), extra rows are
        ignored, the rest are uniform.
    components : ``components(X, *args) -> (n, k)`` per-term costs, used by MP-GWO only.
    repair : ``repair(X) -> X`` problem-specific repair, used by MP-GWO only (before evaluation).
    options : method-specific parameters; unknown keys raise :class:`ConfigError`.
    fitness_of : optional ``fitness_of(C (n, k)) -> (n,)`` with ``fun(X) == fitness_of(components(X))``
        (e.g. the weighted sum of eq. 18); with it MP-GWO evaluates ``components`` only, once
        per row, instead of ``fun`` and ``components`` (half the objective work, same result).

    Returns
    -------
    OptimizeResult
    """
    solver = solver_class(method)(fun, bounds, n_agents=n_agents, maxiter=maxiter, rng=rng,
                                  init=init, components=components, repair=repair,
                                  options=options, fitness_of=fitness_of, args=args,
                                  maxfev=maxfev)
    message = ""
    while not solver.done:
        solver.step()
        if callback is not None:
            try:
                stop = callback(solver.result())
            except StopIteration:
                stop = True
            if stop:
                message = f"stopped by callback at iteration {solver.nit}"
                break
    return solver.result(message)
