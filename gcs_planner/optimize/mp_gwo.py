"""MP-GWO: multi-population GWO (Zhou, Huang, Wei, Zhao 2017, "MP-GWO algorithm in multi-UCAV
cooperative track planning", J. Air Force Eng. Univ. 18(5)), the paper's comparison method.

Iteration i >= 1 (i = 0 evaluates the initial pack):

1. **Sub-populations per cost component** (reading "best-rank partition"): with per-term costs
   ``C = components(X)`` ``(n, k)``, rank the wolves in each component (0 = best) and put each
   wolf in the component where its rank is smallest (ties: the lower component index).  This is
   a partition of the pack (every wolf moves exactly once, so the budget stays n rows per
   iteration); with balanced ranks each group holds about the n / k wolves best in its
   component, which is the paper's "n / k best wolves per component".
2. **Leaders per group** by *total* fitness among the group's current members; a group with
   fewer than three members borrows the missing ranks from the pack's best three.
3. **Move** every wolf with standard GWO (linear a = 2 - 2 (i - 1) / I, eq. 24-26) towards its
   group's leaders; no greedy selection.
4. **Repair** (if ``repair`` is given): ``X <- repair(X)`` before evaluation; the planner passes
   the paper's rule (a waypoint that violates a constraint is replaced by the midpoint of its
   neighbours).  Then rows are clipped into the bounds and evaluated.
5. The result is the best point over all groups and iterations (the driver's best-so-far).

Fallback without ``components``: the total fitness is the only component (k = 1), i.e. one group:
GWO whose leaders are the best three of the *current* pack (not an archive).
"""

from __future__ import annotations

import numpy as np

from gcs_planner.errors import ConfigError
from gcs_planner.optimize.solver import Solver
from gcs_planner.optimize.gwo import _MEAN, best_three, linear_convergence_factor
from gcs_planner.optimize.hunt import hunt


def component_groups(C: np.ndarray) -> np.ndarray:
    """Group index ``(n,)`` in ``0..k-1`` of each wolf from its per-term costs ``C`` ``(n, k)``."""
    ranks = np.argsort(np.argsort(C, axis=0, kind="stable"), axis=0, kind="stable")
    return np.argmin(ranks, axis=1)


def group_leaders(f: np.ndarray, groups: np.ndarray, k: int) -> np.ndarray:
    """Leader indices ``(3, k)`` (alpha, beta, delta of each group) by total fitness ``f`` ``(n,)``.

    Groups with fewer than three members take the missing ranks from the pack's best three.
    """
    order = np.lexsort((f, groups))  # by group, then by fitness
    counts = np.bincount(groups, minlength=k)  # (k,)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])  # (k,)
    rank = np.arange(3)[:, None]  # (3, 1)
    pos = np.minimum(starts[None, :] + rank, order.size - 1)  # (3, k)
    pack_best = best_three(f)[:, None]  # (3, 1)
    return np.where(rank < counts[None, :], order[pos], pack_best)


class MPGWOSolver(Solver):
    """Multi-population GWO over per-component sub-populations, vectorised over the pack."""

    method = "mp-gwo"
    DEFAULT_OPTIONS = {"a_init": 2.0}

    def _setup(self) -> None:
        self.population_components = np.empty((0, 1))  # (n, k) per-term costs of the pack

    def _evaluate_pack(self, X: np.ndarray) -> None:
        if self.evaluator.components_fun is None:
            X, f = self.evaluate(X)
            C = f[:, None]
        else:
            X, f, C = self.evaluate_with_components(X)
        self.population, self.population_fun, self.population_components = X, f, C

    def _iterate(self) -> None:
        if self.nit == 0:
            self._evaluate_pack(self.initial_population(self.n_agents))
            return
        a = float(linear_convergence_factor(self.nit - 1, self.maxiter,
                                            float(self.options["a_init"])))
        X, f, C = self.population, self.population_fun, self.population_components
        k = C.shape[1]
        groups = component_groups(C)
        lead = group_leaders(f, groups, k)  # (3, k)
        leaders = X[lead[:, groups]]  # (3, n, dim): each wolf's own group's leaders
        moved = hunt(X, leaders, _MEAN, a, self.rng)
        if self.repair is not None:
            moved = np.asarray(self.repair(moved), dtype=np.float64)
            if moved.shape != X.shape:
                raise ConfigError(f"repair returned shape {moved.shape}, expected {X.shape}",
                                  field="repair")
        self._evaluate_pack(moved)
