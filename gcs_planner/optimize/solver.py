"""The steppable :class:`Solver` base every algorithm subclasses, its :class:`Evaluator` and options.

Template method: a solver's :meth:`Solver.step` does exactly one iteration (propose rows, evaluate
them, update the state); the driver (:mod:`gcs_planner.optimize.driver`, above the algorithm
modules) loops over iterations only, records the histories, calls the callback and builds the one
result type.  This module knows no algorithm: the method table is the driver's.

Budget rule shared by all five methods: ``maxiter`` COUNTS THE INITIAL POPULATION.  Iteration
``i = 0`` evaluates the initial population, each later iteration evaluates one population's worth
of moved rows, so a run of ``maxiter`` iterations makes ``maxiter - 1`` moves and evaluates exactly
``n_agents * maxiter`` rows (GWO family 245 x 60 = 14,700; PSO and ABC 300 x 100 = 30,000).  This
is the loop of Mirjalili's reference GWO code (evaluate, update the leaders, move): the move after
the last evaluation would never be evaluated and is not made.

``maxfev`` is a second, exact budget in rows: the :class:`Evaluator` evaluates at most ``maxfev``
rows in all; rows asked for beyond it are not passed to ``fun`` and get fitness inf (so they never
become the best), and the run ends after that iteration.  ``nfev == maxfev`` whenever it binds.

Pure module: numpy only, no I/O, no global RNG.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Mapping
from typing import Any, Callable, ClassVar

import numpy as np

from gcs_planner.errors import ConfigError
from gcs_planner.optimize.result import OptimizeResult

ALGORITHMS: tuple[str, ...] = ("ni-gwo", "gwo", "mp-gwo", "pso", "abc")

#: (n_agents, maxiter) per method, Table A2 of the paper.
DEFAULT_BUDGETS: dict[str, tuple[int, int]] = {
    "ni-gwo": (245, 60),
    "gwo": (245, 60),
    "mp-gwo": (245, 60),
    "pso": (300, 100),
    "abc": (300, 100),
}

Objective = Callable[[np.ndarray], np.ndarray]


class Evaluator:
    """Wraps the user objective: clips rows into the bounds, maps NaN to inf, counts rows, and
    stops at the row budget ``maxfev``.

    ``__call__(X)`` with X ``(n, dim)`` returns ``(Xc, f)``: the clipped rows ``(n, dim)`` and
    their fitness ``(n,)`` float64.  ``components(X)`` (MP-GWO only) is called on the same clipped
    rows and returns ``(n, k)``.  ``fun`` and ``components`` are called as ``fun(X, *args)``.
    With ``maxfev`` set, only the first ``maxfev - nfev`` rows of a call are evaluated; the rest
    get fitness inf (components inf) and are never passed to ``fun``; ``exhausted`` turns True.
    """

    def __init__(self, fun: Objective, low: np.ndarray, high: np.ndarray,
                 components: Objective | None = None,
                 fitness_of: Callable[[np.ndarray], np.ndarray] | None = None,
                 args: tuple = (), maxfev: int | None = None) -> None:
        self.fun = fun
        self.args = tuple(args)
        self.low = low  # (dim,)
        self.high = high  # (dim,)
        self.components_fun = components
        self.fitness_of = fitness_of if components is not None else None
        self.maxfev = maxfev  # row budget; None: no limit
        self.nfev = 0  # rows evaluated (by `fun`, or by `components` when `fitness_of` is given)
        self.ncalls = 0  # calls of `fun`

    @property
    def exhausted(self) -> bool:
        """True once ``maxfev`` rows have been evaluated."""
        return self.maxfev is not None and self.nfev >= self.maxfev

    def _allowed(self, n: int) -> int:
        """How many of ``n`` requested rows the budget still allows."""
        return n if self.maxfev is None else max(0, min(n, self.maxfev - self.nfev))

    def clip(self, X: np.ndarray) -> np.ndarray:
        """(n, dim) -> (n, dim) clipped into [low, high] (NaN coordinates go to the low bound)."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim == 2 and X.shape[1] == self.low.shape[0]:
            from gcs_planner.optimize.fastclip import clip_rows

            return clip_rows(X, self.low, self.high)
        X = np.clip(X, self.low, self.high)
        bad = np.isnan(X)
        if bad.any():
            X = np.where(bad, self.low, X)
        return X

    def __call__(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Xc = self.clip(X)
        n_all = Xc.shape[0]
        n = self._allowed(n_all)
        out = np.full(n_all, np.inf)
        if n == 0:
            return Xc, out
        Xe = Xc if n == n_all else Xc[:n]
        f = np.asarray(self.fun(Xe.copy(), *self.args), dtype=np.float64)
        if f.shape != (n,):
            f = f.reshape(-1) if f.size == n else f
            if f.shape != (n,):
                raise ConfigError(
                    f"objective returned shape {np.shape(f)} for a population of shape "
                    f"{Xe.shape}; it must return ({n},)", field="fun")
        self.nfev += n
        self.ncalls += 1
        out[:n] = np.where(np.isnan(f), np.inf, f)
        return Xc, out

    def with_components(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Clip and evaluate rows with their per-term costs: ``(Xc, f (n,), C (n, k))``.

        With ``fitness_of`` the objective runs once per row (``f = fitness_of(C)``, counted in
        ``nfev``); without it ``fun`` and then ``components`` run on the same rows."""
        if self.fitness_of is None:
            n = self._allowed(np.shape(X)[0])
            Xc, f = self(X)
            return Xc, f, self._components_padded(Xc, n)
        Xc = self.clip(X)
        n_all = Xc.shape[0]
        n = self._allowed(n_all)
        C = self._components_padded(Xc, n)
        out = np.full(n_all, np.inf)
        if n == 0:
            return Xc, out, C
        f = np.asarray(self.fitness_of(C[:n]), dtype=np.float64).reshape(-1)
        if f.shape != (n,):
            raise ConfigError(f"fitness_of returned shape {f.shape}; it must be ({n},)",
                              field="fitness_of")
        self.nfev += n
        self.ncalls += 1
        out[:n] = np.where(np.isnan(f), np.inf, f)
        return Xc, out, C

    def _components_padded(self, Xc: np.ndarray, n: int) -> np.ndarray:
        """Components ``(len(Xc), k)`` of the first n rows; rows past the budget are inf."""
        if n == Xc.shape[0]:
            return self.components(Xc)
        if n == 0:
            return np.full((Xc.shape[0], 1), np.inf)
        C = self.components(Xc[:n])
        return np.vstack([C, np.full((Xc.shape[0] - n, C.shape[1]), np.inf)])

    def components(self, Xc: np.ndarray) -> np.ndarray:
        """Per-term costs ``(n, k)`` of already clipped rows; NaN -> inf."""
        assert self.components_fun is not None
        c = np.asarray(self.components_fun(Xc.copy(), *self.args), dtype=np.float64)
        if c.ndim == 1:
            c = c[:, None]
        if c.ndim != 2 or c.shape[0] != Xc.shape[0]:
            raise ConfigError(
                f"components returned shape {np.shape(c)}; it must be ({Xc.shape[0]}, k)",
                field="components")
        return np.where(np.isnan(c), np.inf, c)


class Options(Mapping):
    """Read-only view of a solver's options.

    Every derived constant (PSO's ``v_max``, ...) is computed from the options when they are set,
    so writing into the dict between steps would change the reported ``params`` but not the run.
    Item assignment is therefore refused with a :class:`ConfigError`; change options with
    :meth:`Solver.set_options`, which validates them and re-derives everything.
    """

    __slots__ = ("_d",)

    def __init__(self, d: dict[str, Any]) -> None:
        self._d = d

    def __getitem__(self, key: str) -> Any:
        return self._d[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._d)

    def __len__(self) -> int:
        return len(self._d)

    def __setitem__(self, key: str, value: Any) -> None:
        raise ConfigError(f"options are read-only; use solver.set_options({key}=...) so the "
                          "change is validated and takes effect", field=f"options.{key}")

    def __repr__(self) -> str:
        return repr(self._d)


class Solver:
    """Steppable base class: state, budget and result building shared by all methods.

    Subclasses set ``method`` and ``DEFAULT_OPTIONS`` and implement :meth:`_iterate`, which
    performs iteration ``self.nit`` (0-based) and must leave ``population``/``population_fun``
    set.  :meth:`_configure` validates the options and derives constants from them; it runs at
    start and again on every :meth:`set_options`.  Options in ``FIXED_OPTIONS`` shape the state
    (ABC's ``food_number``) and are refused after construction.  The base keeps the best-so-far
    point, the histories, the budgets and the timing.
    """

    method: ClassVar[str] = ""
    DEFAULT_OPTIONS: ClassVar[dict[str, Any]] = {}
    FIXED_OPTIONS: ClassVar[frozenset[str]] = frozenset()

    def __init__(self, fun: Objective, bounds: Any, *, n_agents: int | None = None,
                 maxiter: int | None = None, rng: Any = None, init: Any = None,
                 components: Objective | None = None,
                 repair: Callable[[np.ndarray], np.ndarray] | None = None,
                 options: dict[str, Any] | None = None,
                 fitness_of: Callable[[np.ndarray], np.ndarray] | None = None,
                 args: Any = (), maxfev: int | None = None) -> None:
        self._t0 = time.perf_counter()
        self.low, self.high = _check_bounds(bounds)
        self.dim = self.low.shape[0]
        default_n, default_it = DEFAULT_BUDGETS[self.method]
        self.n_agents = _positive_int(default_n if n_agents is None else n_agents, "n_agents",
                                      minimum=self._min_agents())
        self.maxfev = None if maxfev is None else _positive_int(maxfev, "maxfev")
        self._maxiter_given = maxiter
        self.maxiter = _positive_int(default_it if maxiter is None else maxiter, "maxiter")
        self.rng = np.random.default_rng(rng)
        self._check_option_keys(options or {})
        self._options: dict[str, Any] = {**self.DEFAULT_OPTIONS, **(options or {})}
        self.options = Options(self._options)
        if not isinstance(args, tuple):
            args = (args,)
        self.evaluator = Evaluator(fun, self.low, self.high, components, fitness_of,
                                   args=args, maxfev=self.maxfev)
        self.repair = repair
        self._init = None if init is None else np.asarray(init, dtype=np.float64)
        if self._init is not None and (self._init.ndim != 2 or self._init.shape[1] != self.dim):
            raise ConfigError(f"init must have shape (m, {self.dim}), got {self._init.shape}",
                              field="init")
        self.nit = 0
        self.best_x = np.full(self.dim, np.nan)
        self.best_f = np.inf
        self.population = np.empty((0, self.dim))
        self.population_fun = np.empty(0)
        self._best_hist: list[float] = []
        self._mean_hist: list[float] = []
        self._setup()
        self._configure()
        if self.maxfev is not None and maxiter is None:
            # the schedules (GWO's a, PSO's inertia) span the run the row budget allows
            self.maxiter = -(-self.maxfev // self.rows_per_iteration())

    # -- hooks ------------------------------------------------------------------------------
    @classmethod
    def _min_agents(cls) -> int:
        return 1

    def _setup(self) -> None:
        """Build the state the fixed options shape (called once, before :meth:`_configure`)."""

    def _configure(self) -> None:
        """Validate the options and derive constants from them (at start and on set_options)."""

    def _iterate(self) -> None:
        raise NotImplementedError

    def rows_per_iteration(self) -> int:
        """Rows one iteration evaluates (``n_agents``; ABC ``2 * food_number``)."""
        return self.n_agents

    def params(self) -> dict[str, Any]:
        """Every parameter used, including the budgets."""
        return {"n_agents": self.n_agents, "maxiter": self.maxiter, "maxfev": self.maxfev,
                **self._options}

    def _check_option_keys(self, options: Mapping[str, Any]) -> None:
        unknown = set(options) - set(self.DEFAULT_OPTIONS)
        if unknown:
            raise ConfigError(
                f"unknown option(s) {sorted(unknown)} for method {self.method!r}; "
                f"known: {sorted(self.DEFAULT_OPTIONS)}", field="options")

    def set_options(self, **changes: Any) -> None:
        """Change options between steps: validated, and every derived constant re-derived, so
        the next step uses them and ``result().params`` reports what is used.  Unknown keys and
        ``FIXED_OPTIONS`` raise :class:`ConfigError`; on error nothing changes."""
        self._check_option_keys(changes)
        fixed = sorted(k for k in changes
                       if k in self.FIXED_OPTIONS and changes[k] != self._options[k])
        if fixed:
            raise ConfigError(f"option(s) {fixed} of {self.method!r} shape the population and "
                              "cannot change during a run", field=f"options.{fixed[0]}")
        old = dict(self._options)
        self._options.update(changes)
        try:
            self._configure()
        except Exception:
            self._options.clear()
            self._options.update(old)
            self._configure()
            raise

    # -- shared machinery -------------------------------------------------------------------
    def initial_population(self, n: int) -> np.ndarray:
        """(n, dim): the user's ``init`` rows first (clipped), the rest uniform in the bounds."""
        X = self.rng.uniform(self.low, self.high, size=(n, self.dim))
        if self._init is not None:
            m = min(n, self._init.shape[0])
            X[:m] = self.evaluator.clip(self._init[:m])
        return X

    def evaluate(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clip and evaluate rows; keeps the best-so-far point.  Returns (Xc, f)."""
        Xc, f = self.evaluator(X)
        self._track_best(Xc, f)
        return Xc, f

    def evaluate_with_components(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`evaluate` plus the per-term costs ``(n, k)`` (see ``Evaluator.with_components``)."""
        Xc, f, C = self.evaluator.with_components(X)
        self._track_best(Xc, f)
        return Xc, f, C

    def _track_best(self, Xc: np.ndarray, f: np.ndarray) -> None:
        if f.size:
            j = int(np.argmin(f))
            if f[j] < self.best_f or np.isnan(self.best_x[0]):
                self.best_f = float(f[j])
                self.best_x = Xc[j].copy()

    @property
    def nfev(self) -> int:
        return self.evaluator.nfev

    @property
    def done(self) -> bool:
        """True when ``maxiter`` iterations are done or the ``maxfev`` rows are spent."""
        return self.nit >= self.maxiter or self.evaluator.exhausted

    def step(self) -> None:
        """Do one iteration (``self.nit`` is its 0-based index) and record the histories.

        The last iteration may be cut short by ``maxfev`` (rows past it get fitness inf)."""
        if self.nit >= self.maxiter:
            raise RuntimeError(f"{self.method}: all {self.maxiter} iterations are done")
        if self.evaluator.exhausted:
            raise RuntimeError(f"{self.method}: all {self.maxfev} evaluations are spent")
        self._iterate()
        self.nit += 1
        self._best_hist.append(self.best_f)
        finite = self.population_fun[np.isfinite(self.population_fun)]
        self._mean_hist.append(float(finite.mean()) if finite.size else np.inf)

    def result(self, message: str = "") -> OptimizeResult:
        """Snapshot of the current state as an :class:`OptimizeResult` (arrays are copies)."""
        success = bool(np.isfinite(self.best_f))
        if not message:
            if self.evaluator.exhausted:
                message = "maximum number of function evaluations reached"
            elif self.nit >= self.maxiter:
                message = "maximum number of iterations reached"
            else:
                message = f"in progress: iteration {self.nit} of {self.maxiter}"
        if not success:
            message += "; no finite fitness value was found"
        x = self.best_x if not np.isnan(self.best_x[0]) else self.low.copy()
        return OptimizeResult(
            x=np.array(x, dtype=np.float64), fun=float(self.best_f), nit=self.nit,
            nfev=self.nfev, success=success, message=message,
            population=self.population.copy(), population_fun=self.population_fun.copy(),
            best_history=np.array(self._best_hist, dtype=np.float64),
            mean_history=np.array(self._mean_hist, dtype=np.float64),
            wall_time_s=time.perf_counter() - self._t0, method=self.method,
            params=self.params())


def _check_bounds(bounds: Any) -> tuple[np.ndarray, np.ndarray]:
    try:
        b = np.asarray(bounds, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"bounds must be a (dim, 2) array of [low, high]: {exc}",
                          field="bounds") from None
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
        raise ConfigError(f"bounds must have shape (dim, 2), got {b.shape}", field="bounds")
    if not np.all(np.isfinite(b)):
        raise ConfigError("bounds must be finite", field="bounds")
    if np.any(b[:, 0] > b[:, 1]):
        rows = np.flatnonzero(b[:, 0] > b[:, 1])[:5].tolist()
        raise ConfigError(f"bounds have low > high in row(s) {rows}", field="bounds")
    return b[:, 0].copy(), b[:, 1].copy()


def _positive_int(value: Any, name: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or int(value) != value or int(value) < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}, got {value!r}", field=name)
    return int(value)
