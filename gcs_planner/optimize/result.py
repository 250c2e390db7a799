"""`OptimizeResult`: the one result type of every optimizer in :mod:`gcs_planner.optimize`.

Canonical scipy names (``x, fun, nit, nfev, success, message, population``) as a frozen dataclass,
plus the convergence histories and the parameters used.  It also reads like scipy's
``OptimizeResult`` (a dict): ``res["x"]``, ``res.keys()``, ``"nfev" in res``, ``dict(res)``,
``res.get("fun")`` (a read-only :class:`collections.abc.Mapping` over the field names).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np


@dataclass(frozen=True, slots=True, kw_only=True)
class OptimizeResult(Mapping):
    """Outcome (or intermediate state, in a callback) of one optimizer run.

    Attributes and keys are the same: ``res.fun == res["fun"]``; ``res.keys()`` lists the fields
    in the order below.  Shapes: ``dim`` decision variables, ``P`` population rows (``n_agents`` for the wolf packs
    and PSO; the ``food_number`` food sources for ABC), ``nit`` iterations done.
    """

    x: np.ndarray  # (dim,) best point found so far [problem units]
    fun: float  # fitness of x [problem units]; inf when no finite value was found
    nit: int  # iterations done (each iteration evaluates one population's worth of rows)
    nfev: int  # ROWS passed to `fun` (points, not calls), all of them counted
    success: bool  # True iff a finite fitness value was found
    message: str  # why the run stopped
    population: np.ndarray  # (P, dim) current population (ABC: the food sources)
    population_fun: np.ndarray  # (P,) fitness of `population` (NaN already mapped to inf)
    best_history: np.ndarray  # (nit,) best-so-far fitness after each iteration, non-increasing
    mean_history: np.ndarray  # (nit,) mean of the finite population fitness values per iteration
    wall_time_s: float  # wall-clock time from start of the run to this result [s]
    method: str  # one of ALGORITHMS
    params: dict[str, Any] = field(default_factory=dict)  # every parameter used, incl. budget

    def __post_init__(self) -> None:
        if self.x.ndim != 1:
            raise ValueError(f"OptimizeResult.x must be 1-D, got shape {self.x.shape}")
        if self.population.ndim != 2 or self.population.shape[1] != self.x.shape[0]:
            raise ValueError(
                f"OptimizeResult.population must be (P, {self.x.shape[0]}), "
                f"got {self.population.shape}"
            )
        if self.population_fun.shape != (self.population.shape[0],):
            raise ValueError("OptimizeResult.population_fun must be (P,)")
        if self.best_history.shape != (self.nit,) or self.mean_history.shape != (self.nit,):
            raise ValueError("OptimizeResult histories must have shape (nit,)")
        if self.nit < 0 or self.nfev < 0:
            raise ValueError("OptimizeResult.nit and nfev must be >= 0")

    # -- scipy's dict interface (read-only) ---------------------------------------------------
    def __getitem__(self, key: str) -> Any:
        if key not in _FIELD_NAMES:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self) -> Iterator[str]:
        return iter(_FIELD_NAMES)

    def __len__(self) -> int:
        return len(_FIELD_NAMES)


_FIELD_NAMES: tuple[str, ...] = tuple(f.name for f in fields(OptimizeResult))
