"""`OptimizeResult`: the one result type of every optimizer in :mod:`gcs_planner.optimize`.

Canonical scipy names (``x, fun, nit, nfev, success, message, population``) as a frozen dataclass
(not a dict with attribute access), plus the convergence histories and the parameters used.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True, slots=True, kw_only=True)
class OptimizeResult:
    """Outcome (or intermediate state, in a callback) of one optimizer run.

    Shapes: ``dim`` decision variables, ``P`` population rows (``n_agents`` for the wolf packs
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
