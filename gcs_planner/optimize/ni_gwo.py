"""NI-GWO: the paper's nonlinear improved grey wolf optimizer (section 3.2, eq. 27-30).

GWO (:mod:`gcs_planner.optimize.gwo`) with three changes, each with a named reading:

* **eq. 27, sigmoid convergence factor** (``convergence_factor``)::

      a(i) = a_init / (1 + exp((10 i - 5 I) / I)),   a_init = 2, i = 0 .. I - 1, I = maxiter

  read literally with i counted from 0: a(0) = 1.9866, a(I-1) = 2 / (1 + exp(5 - 10 / I))
  (0.0158 for I = 60); the limit value 2 / (1 + e^5) = 0.0134 is reached at i = I.  The same
  a(i) is used in the leader moves of eq. 28 ("one a per iteration"); the move made after the
  evaluation of iteration i uses a(i) (Mirjalili's loop, see :mod:`~gcs_planner.optimize.solver`).
* **eq. 28, leaders explore themselves** (``move_leaders``)::

      X_alpha' = X_alpha + 2 a rand (X_r1 - X_r2)     r1 != r2 two random wolves of the pack
      X_beta'  = X_beta  + 2 a rand (X_alpha - X_beta)
      X_delta' = X_delta + 2 a rand (X_alpha - X_delta)

  Reading "rand per dimension" (default, ``options={"leader_rand": "vector"}``): rand is a
  U(0, 1) vector, one factor per dimension, like r1, r2 of eq. 21-22.  The paper calls it "a
  random number"; that literal reading, one factor per leader so each leader steps along one
  line, is ``leader_rand="scalar"``.  Measured at 245 x 60 over 15 seeds on the default
  scenario's planning fitness, "vector" reached median 4211 against 5796 for "scalar"
  (``docs/algorithms.md``), hence the default.
  Reading "greedy leaders": the three moved leaders are evaluated first and a moved leader
  replaces its old position only where it is strictly better (``greedy_keep``); the paper does
  not say.
* **eq. 29-30, fitness-weighted position update** (``leader_weights``): the other ``n - 3``
  wolves move to ``(w_a X_1 + w_b X_2 + w_d X_3) / (w_a + w_b + w_d)`` with ``w ∝ 1 / f`` of the
  (already updated) leaders.  Guards: a leader with f = inf gets weight 0 (all inf: 1/3 each);
  if a finite f <= 0, all finite f are shifted by ``-min f + max(spread, 1e-12)`` (spread = max
  minus min of the finite f) so the weights stay positive and ordered (ratio at most 2:1).

Budget: leaders are wolves of the pack (the paper: "the rest of the wolves follow the position
update equation"), so iteration i >= 1 evaluates 3 moved leaders and ``n - 3`` moved others:
exactly ``n`` rows (two calls of ``fun``), the same ``n * maxiter`` rows as GWO.  Because leaders
are kept greedily, the pack's best never gets worse.
"""

from __future__ import annotations

import numpy as np

from gcs_planner.errors import ConfigError
from gcs_planner.optimize.solver import Solver
from gcs_planner.optimize.gwo import best_three
from gcs_planner.optimize.hunt import hunt


def convergence_factor(i: np.ndarray | int, n_iter: int, a_init: float = 2.0) -> np.ndarray:
    """Eq. 27: ``a_init / (1 + exp((10 i - 5 I) / I))``, i from 0; works on arrays of i."""
    i = np.asarray(i, dtype=np.float64)
    return a_init / (1.0 + np.exp((10.0 * i - 5.0 * n_iter) / n_iter))


def leader_weights(f: np.ndarray) -> np.ndarray:
    """Eq. 29-30 weights ``(3,)`` of leaders with fitness ``f`` ``(3,)``, normalised to sum 1.

    ``w ∝ 1 / f``: a better (smaller) f gets a larger weight.  inf -> weight 0; all inf -> 1/3
    each; any finite f <= 0 -> shift the finite f by ``-min + max(spread, 1e-12)`` first.
    """
    f = np.asarray(f, dtype=np.float64)
    finite = np.isfinite(f)
    if not finite.any():
        return np.full(f.shape, 1.0 / f.size)
    ff = f[finite]
    lo = ff.min()
    if lo <= 0.0:
        f = np.where(finite, f - lo + max(float(ff.max() - lo), 1e-12), f)
    with np.errstate(divide="ignore", over="ignore"):
        inv = np.where(finite, 1.0 / np.where(finite, f, 1.0), 0.0)
    s = inv.sum()
    if not np.isfinite(s) or s <= 0.0:  # f so tiny that 1/f overflowed
        inv = np.where(finite & (f == f[finite].min()), 1.0, 0.0)
        s = inv.sum()
    return inv / s


def move_leaders(leaders: np.ndarray, pack: np.ndarray, a: float,
                 rng: np.random.Generator, *, per_dimension: bool = False) -> np.ndarray:
    """Eq. 28: candidate positions ``(3, dim)`` of alpha, beta, delta.

    leaders ``(3, dim)`` (alpha, beta, delta), pack ``(n, dim)`` with n >= 2 (r1 != r2 drawn
    from it).  Randomness: one draw of two distinct wolf indices, one of shape ``(3, 1)``
    ("rand" is one number per leader) or ``(3, dim)`` with ``per_dimension=True``.
    """
    r1, r2 = rng.choice(pack.shape[0], size=2, replace=False)
    step = 2.0 * a * rng.random((3, leaders.shape[1] if per_dimension else 1))
    direction = np.stack([pack[r1] - pack[r2], leaders[0] - leaders[1], leaders[0] - leaders[2]])
    return leaders + step * direction


def greedy_keep(old_x: np.ndarray, old_f: np.ndarray, new_x: np.ndarray,
                new_f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row-wise greedy selection: keep ``new`` only where ``new_f < old_f`` (strictly).

    old_x, new_x ``(m, dim)``; old_f, new_f ``(m,)``.  Returns fresh ``(x, f)``.
    """
    better = new_f < old_f
    return np.where(better[:, None], new_x, old_x), np.where(better, new_f, old_f)


class NIGWOSolver(Solver):
    """NI-GWO, vectorised over the pack; see the module docstring for every reading."""

    method = "ni-gwo"
    DEFAULT_OPTIONS = {"a_init": 2.0, "leader_rand": "vector"}

    @classmethod
    def _min_agents(cls) -> int:
        return 4  # three leaders and at least one other wolf

    def _configure(self) -> None:
        if self.options["leader_rand"] not in ("scalar", "vector"):
            raise ConfigError(
                f"leader_rand must be 'scalar' or 'vector', got {self.options['leader_rand']!r}",
                field="options.leader_rand")

    def _iterate(self) -> None:
        if self.nit == 0:
            X, f = self.evaluate(self.initial_population(self.n_agents))
            self.population, self.population_fun = X, f
            return
        a = float(convergence_factor(self.nit - 1, self.maxiter, float(self.options["a_init"])))
        X, f = self.population.copy(), self.population_fun.copy()
        lead = best_three(f)
        # eq. 28: leaders explore, evaluated first, kept only where they improve.
        per_dim = self.options["leader_rand"] == "vector"
        cand, cand_f = self.evaluate(move_leaders(X[lead], X, a, self.rng, per_dimension=per_dim))
        X[lead], f[lead] = greedy_keep(X[lead], f[lead], cand, cand_f)
        # eq. 29-30: the others follow the updated leaders with fitness weights.
        others = np.ones(self.n_agents, dtype=bool)
        others[lead] = False
        w = leader_weights(f[lead])
        moved = hunt(X[others], X[lead], w, a, self.rng)
        X[others], f[others] = self.evaluate(moved)
        self.population, self.population_fun = X, f
