"""The front door :func:`minimize` and the method table (scipy's layout).

:func:`solver_class` maps a method name to its :class:`~gcs_planner.optimize.solver.Solver`
subclass; :func:`minimize` builds one and loops over iterations only, calling the callback.  This
module sits above the algorithm modules (which import only :mod:`gcs_planner.optimize.solver`);
each algorithm is imported when it is asked for.  The budget rules are in
:mod:`gcs_planner.optimize.solver`.

Pure module: no I/O, no global RNG (the methods run numpy and numba kernels).
"""

from __future__ import annotations

import warnings
from typing import Any, Callable

import numpy as np

from gcs_planner.errors import ConfigError
from gcs_planner.optimize.result import OptimizeResult
from gcs_planner.optimize.solver import (ALGORITHMS, DEFAULT_BUDGETS, Evaluator, Objective, Options,  # noqa: F401
                                         Solver)

__all__ = ["ALGORITHMS", "DEFAULT_BUDGETS", "Evaluator", "Objective", "OptimizeWarning", "Options", "Solver",
           "minimize", "solver_class"]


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
             x0: Any = None, n_agents: int | None = None, maxiter: int | None = None,
             maxfev: int | None = None, tol: float | None = None, atol: float | None = None,
             rng: Any = None, callback: Callable[..., Any] | None = None,
             vectorized: bool = True, init: Any = None, components: Objective | None = None,
             repair: Callable[[np.ndarray], np.ndarray] | None = None,
             options: dict[str, Any] | None = None,
             fitness_of: Callable[[np.ndarray], np.ndarray] | None = None) -> OptimizeResult:
    """Minimise an objective inside a box with a population method (scipy's
    ``differential_evolution`` spelling where it has one).

    Parameters
    ----------
    fun : ``fun(X, *args) -> f``, X float64 ``(n, dim)``, f ``(n,)``: rows are solutions.  n
        varies by call: the population, NI-GWO's 3 leaders and ``n - 3`` others, ABC's food
        sources, and any smaller n (down to 1) where ``maxfev`` cuts the last call; X is always
        2-D (a 1-row call may return a scalar).  May return inf; NaN is treated as inf.
        Receives a copy of the (clipped) rows.  With ``vectorized=False``: ``fun(x, *args) ->
        float`` with x ``(dim,)``, called once per row.
    bounds : ``(dim, 2)`` array or sequence of (low, high) pairs, or a ``scipy.optimize.Bounds``
        (lb, ub broadcast to the length of ``x0`` if given); all finite.  Every evaluated
        row lies inside (rows are clipped).
    args : extra arguments of ``fun`` (and of ``components``), a tuple (a single non-tuple value
        is wrapped), as in scipy.
    method : one of :data:`ALGORITHMS` (``"ni-gwo"``, ``"gwo"``, ``"mp-gwo"``, ``"pso"``, ``"abc"``).
    x0 : optional start point ``(dim,)``, inside the bounds (else ConfigError, as scipy's DE);
        it is row 0 of the initial population (before the ``init`` rows).
    n_agents : population size; default :data:`DEFAULT_BUDGETS` (Table A2).
    maxiter : iterations, COUNTING THE INITIAL POPULATION as iteration 0 (``maxiter - 1`` moves);
        default :data:`DEFAULT_BUDGETS`, or with only ``maxfev`` given, ``ceil(maxfev / rows per
        iteration)`` so the schedules span the budget.  ``n_agents * maxiter`` rows are evaluated
        (ABC: ``2 * food_number * maxiter``) unless ``maxfev`` or ``tol`` / ``atol`` end it first.
    maxfev : exact budget of rows evaluated (all methods); the iteration that reaches it is
        evaluated partially (the rows past the budget are not evaluated and get fitness inf) and
        the run ends with ``nfev == maxfev``, status 1.
    tol, atol : convergence stop, off by default (None): after an iteration, the run ends (status
        0) if the fitness values the method's rule reads (its population; PSO: the personal
        bests) are all finite and ``std <= atol + tol * |mean|`` (scipy DE's rule; giving one
        sets the other to 0).
    rng : None, int seed or ``np.random.Generator`` (``np.random.default_rng(rng)`` once); the
        same seed gives a bit-identical result.
    callback : ``callback(intermediate_result)`` after each iteration, with an OptimizeResult
        snapshot (status -1 until the last iteration); or scipy DE's ``callback(xk,
        convergence)`` (detected by its signature: two positional parameters, or one named
        ``convergence``).  Raising ``StopIteration`` or returning exactly True (or
        ``numpy.True_``) ends the run: status 99, ``message`` "stopped by callback at iteration
        k", ``success`` unchanged.  None and False continue; any other return value is ignored
        with one :class:`OptimizeWarning` per run.
    vectorized : True (default): ``fun`` takes the rows ``(n, dim)``.  False: ``fun`` takes one
        row ``(dim,)`` and returns a float, called once per row (a Python call per row: see the
        cost in ``docs/algorithms.md``).  ``components`` is always vectorized.
    init : optional ``(m, dim)`` initial rows, clipped into the box; they fill the first
        ``min(m, P)`` rows of the initial population (after ``x0``; ABC: of the food sources),
        extra rows are ignored, the rest are uniform.
    components : ``components(X, *args) -> (n, k)`` per-term costs, used by MP-GWO only.
    repair : ``repair(X) -> X`` problem-specific repair, used by MP-GWO only (before evaluation).
    options : method-specific parameters; unknown keys raise :class:`ConfigError`.
    fitness_of : optional ``fitness_of(C (n, k)) -> (n,)`` with ``fun(X) == fitness_of(components(X))``
        (e.g. the weighted sum of eq. 18); with it MP-GWO evaluates ``components`` only, once
        per row, instead of ``fun`` and ``components`` (half the objective work, same result).

    Returns
    -------
    OptimizeResult
        a dict with attribute access (``x, fun, nit, nfev, success, status, message``, the
        population, the histories, ``params``); also a ``scipy.optimize.OptimizeResult`` when
        scipy.optimize is imported (see :mod:`gcs_planner.optimize.result`).
    """
    solver = solver_class(method)(fun, bounds, n_agents=n_agents, maxiter=maxiter, rng=rng,
                                  init=init, components=components, repair=repair,
                                  options=options, fitness_of=fitness_of, args=args,
                                  maxfev=maxfev, x0=x0, tol=tol, atol=atol,
                                  vectorized=vectorized)
    ask = None if callback is None else _callback_caller(callback)
    while not solver.done:
        solver.step()
        if ask is not None and ask(solver):
            return solver.result(f"stopped by callback at iteration {solver.nit}", status=99)
    return solver.result()


class OptimizeWarning(UserWarning):
    """A value the optimizer ignored (a callback's return value that is neither None nor a bool)."""


def _callback_caller(callback: Callable[..., Any]) -> Callable[[Solver], bool]:
    """``ask(solver) -> stop`` for a user callback, in one of scipy's two styles (see
    :func:`minimize`), with scipy's stop rules: StopIteration or a return value of exactly True."""
    style = _callback_style(callback)
    warned = False

    def ask(solver: Solver) -> bool:
        nonlocal warned
        try:
            if style == "de":
                ret = callback(solver.result().x, solver.convergence_value())
            elif style == "de-keyword":
                ret = callback(solver.result().x, convergence=solver.convergence_value())
            elif style == "keyword":
                ret = callback(intermediate_result=solver.result())
            else:
                ret = callback(solver.result())
        except StopIteration:
            return True
        if ret is None or isinstance(ret, (bool, np.bool_)):
            return bool(ret)
        if not warned:
            warned = True
            warnings.warn(f"callback returned {type(ret).__name__} {_brief(ret)}, ignored: only "
                          "True (or raising StopIteration) stops the run; None or False go on",
                          OptimizeWarning, stacklevel=3)
        return False

    return ask


def _callback_style(callback: Callable[..., Any]) -> str:
    """"result" (one positional argument), "keyword" (scipy's ``intermediate_result=``), "de" /
    "de-keyword" (scipy DE's ``callback(xk, convergence)``).  Refuses other signatures."""
    import inspect

    if not callable(callback):
        raise ConfigError(f"callback must be callable, got {type(callback).__name__}",
                          field="callback")
    try:
        sig = inspect.signature(callback)
    except (TypeError, ValueError):  # a builtin without a signature: the documented style
        return "result"
    names = set(sig.parameters)
    if names == {"intermediate_result"}:
        return "keyword"
    conv = sig.parameters.get("convergence")
    if conv is not None:
        return "de" if conv.kind is inspect.Parameter.POSITIONAL_ONLY else "de-keyword"

    def binds(*a: Any) -> bool:
        try:
            sig.bind(*a)
        except TypeError:
            return False
        return True

    if binds(None):
        return "result"
    if binds(None, None):
        return "de"
    raise ConfigError(f"callback{sig} takes neither callback(intermediate_result) nor "
                      "scipy DE's callback(xk, convergence)", field="callback")


def _brief(value: Any) -> str:
    text = repr(value).replace("\n", " ")
    return text if len(text) <= 60 else text[:56] + " ..."
