"""`OptimizeResult`: the one result type of every optimizer in :mod:`gcs_planner.optimize`.

It is scipy's ``OptimizeResult`` protocol: a ``dict`` whose keys are also attributes, mutable
(``res.fun``, ``res["fun"]``, ``res.note = ...``, ``del res.note``, ``dict(res)``, pickling), with
the canonical names ``x, fun, nit, nfev, success, status, message`` plus the population, the
convergence histories, the wall time, the method and every parameter used (:data:`RESULT_KEYS`).
Unlike scipy's its repr is short: arrays are summarised (a (245, 100) population is one line).

**Is it a ``scipy.optimize.OptimizeResult``?**  When ``scipy.optimize`` is already imported in the
process at the time the result is built (any program that uses scipy's optimizers, its
``Bounds`` or its test functions), every result is an instance of :class:`ScipyOptimizeResult`,
a subclass of both this class and ``scipy.optimize.OptimizeResult``, so
``isinstance(res, scipy.optimize.OptimizeResult)`` holds.  This package never imports
``scipy.optimize`` itself: it costs 1-1.5 s of start-up (measured in ``docs/algorithms.md``) that
``gcs-planner plan`` does not pay.  Without it loaded a result is a plain :class:`OptimizeResult`
with the same keys and behaviour; :meth:`OptimizeResult.to_scipy` converts one (importing scipy).

Pure module: no I/O; ``numpy`` only.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

#: the keys every result of :meth:`gcs_planner.optimize.solver.Solver.result` has, in this order
RESULT_KEYS: tuple[str, ...] = (
    "x",  # (dim,) best point found so far [problem units]
    "fun",  # fitness of x [problem units]; inf when no finite value was found
    "nit",  # iterations done (each evaluates one population's worth of rows; 0 = initial population)
    "nfev",  # ROWS passed to `fun` (points, not calls), all of them counted
    "success",  # True iff a finite fitness value was found
    "status",  # STATUS code (below) of why the run stopped
    "message",  # why the run stopped, in words
    "population",  # (P, dim) current population (ABC: the food sources)
    "population_fun",  # (P,) fitness of `population` (NaN already mapped to inf)
    "best_history",  # (nit,) best-so-far fitness after each iteration, non-increasing
    "mean_history",  # (nit,) mean of the finite population fitness values per iteration
    "wall_time_s",  # wall-clock time from the start of the run to this result [s]
    "method",  # one of ALGORITHMS
    "params",  # every parameter used, including the budgets and the tolerances
)

#: ``status`` codes (scipy's numbering where scipy has one: 1 maxfev, 2 maxiter, 99 callback)
STATUS: dict[int, str] = {
    -1: "in progress (an intermediate result, given to the callback)",
    0: "converged: the population's fitness spread is within atol + tol * |mean|",
    1: "maximum number of function evaluations reached",
    2: "maximum number of iterations reached",
    99: "stopped by the callback (StopIteration or a return value of True)",
}

_ARRAY_EDGE = 3  # a 1-D array longer than 2 * _ARRAY_EDGE prints its ends only
_VALUE_CHARS = 160  # longer value reprs are cut


class OptimizeResult(dict):
    """Outcome (or intermediate state, in a callback) of one optimizer run: a dict with attribute
    access, like ``scipy.optimize.OptimizeResult``.

    Shapes: ``dim`` decision variables, ``P`` population rows (``n_agents`` for the wolf packs
    and PSO, the ``food_number`` food sources for ABC), ``nit`` iterations done.  Keys:
    :data:`RESULT_KEYS` (a callback may add its own; unknown attributes raise AttributeError).
    """

    __slots__ = ()

    def __getattr__(self, name: str) -> Any:
        try:
            return self[name]
        except KeyError as exc:
            raise AttributeError(name) from exc

    __setattr__ = dict.__setitem__  # type: ignore[assignment]
    __delattr__ = dict.__delitem__  # type: ignore[assignment]

    def __dir__(self) -> list[str]:
        return list(self.keys())

    def __repr__(self) -> str:
        if not self:
            return f"{type(self).__name__}()"
        width = max(len(str(k)) for k in self)
        return "\n".join(f"{str(k):>{width}}: {_short(v)}" for k, v in self.items())

    __str__ = __repr__

    def __reduce__(self):  # one class name in pickles, whichever subclass was built
        return (_rebuild, (dict(self),))

    def to_scipy(self) -> Any:
        """The same keys as a ``scipy.optimize.OptimizeResult`` (imports scipy.optimize)."""
        return _scipy_class()(self)


def _short(v: Any) -> str:
    """A one-line repr of a result value: arrays summarised, long reprs cut."""
    if isinstance(v, np.ndarray):
        if v.ndim == 0:
            return repr(v.item())
        if v.ndim == 1:
            body = np.array2string(v, precision=6, threshold=2 * _ARRAY_EDGE, edgeitems=_ARRAY_EDGE,
                                   max_line_width=10_000, separator=" ")
            return body if v.size <= 2 * _ARRAY_EDGE else f"{body} {v.shape}"
        return f"<array {v.shape} {v.dtype}>"
    if isinstance(v, dict):
        text = "{" + ", ".join(f"{k!r}: {_short(x)}" for k, x in v.items()) + "}"
    else:
        text = repr(v)
    return text if len(text) <= _VALUE_CHARS else text[:_VALUE_CHARS - 4] + " ..."


_SCIPY: list[type] = []  # the ScipyOptimizeResult class, made once scipy.optimize is loaded


def _scipy_class() -> type:
    if not _SCIPY:
        from scipy.optimize import OptimizeResult as _Scipy

        cls = type("ScipyOptimizeResult", (OptimizeResult, _Scipy), {
            "__module__": __name__,
            "__doc__": "An :class:`OptimizeResult` that is also a ``scipy.optimize.OptimizeResult``.",
        })
        _SCIPY.append(cls)
    return _SCIPY[0]


def make_result(**fields: Any) -> OptimizeResult:
    """A result with these keys: a :class:`ScipyOptimizeResult` if ``scipy.optimize`` is already
    imported, else a plain :class:`OptimizeResult` (this never imports scipy)."""
    cls = _scipy_class() if "scipy.optimize" in sys.modules else OptimizeResult
    return cls(fields)


def _rebuild(d: dict) -> OptimizeResult:
    return make_result(**d)


def __getattr__(name: str) -> Any:  # ``ScipyOptimizeResult`` is made on first use
    if name == "ScipyOptimizeResult":
        return _scipy_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
