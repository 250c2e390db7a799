"""GWO: Mirjalili, Mirjalili, Lewis 2014, "Grey Wolf Optimizer", Adv. Eng. Softw. 69 (paper eq. 19-26).

Iteration ``i`` (0-based): ``i = 0`` evaluates the initial pack; iteration ``i >= 1`` moves every
wolf with the convergence factor ``a = 2 - 2 (i - 1) / I`` (``I = maxiter``; the move after the
evaluation of iteration ``i - 1``, as in Mirjalili's loop) and evaluates it::

    A_l = 2 a r1_l - a,  C_l = 2 r2_l          r1, r2 ~ U(0, 1) fresh per leader l, wolf, dimension
    D_l = |C_l X_l - X|,  X_l' = X_l - A_l D_l  for the leaders l = alpha, beta, delta
    X <- (X_alpha' + X_beta' + X_delta') / 3

Leaders are the best three points seen so far (an archive, as in the reference code); every wolf
moves, with no greedy selection (mealpy's "OriginalGWO" adds one; this does not).
"""

from __future__ import annotations

import numpy as np

from gcs_planner.optimize.solver import Solver
from gcs_planner.optimize.hunt import hunt

_MEAN = np.full(3, 1.0 / 3.0)  # eq. 26: the plain mean of X_1, X_2, X_3


def linear_convergence_factor(i: np.ndarray | int, n_iter: int, a_init: float = 2.0) -> np.ndarray:
    """Original GWO schedule (paper eq. 23): ``a = a_init - a_init i / I``, i from 0."""
    return a_init - a_init * np.asarray(i, dtype=np.float64) / n_iter


def leader_candidates(X: np.ndarray, leaders: np.ndarray, a: float,
                      rng: np.random.Generator) -> np.ndarray:
    """GWO hunting step (eq. 24-25) for every wolf and every leader at once.

    X ``(n, dim)``; leaders ``(3, dim)`` (one triple for the pack) or ``(3, n, dim)`` (a triple
    per wolf, MP-GWO).  Returns ``(3, n, dim)``: X_1, X_2, X_3 of every wolf.  The randomness is
    one draw of shape ``(2, 3, n, dim)``.
    """
    n, dim = X.shape
    L = leaders if leaders.ndim == 3 else leaders[:, None, :]
    r = rng.random((2, 3, n, dim))
    A, D = r[0], r[1]  # in place: A = 2 a r1 - a, D = |2 r2 L - X|
    A *= 2.0 * a
    A -= a
    D *= 2.0
    D *= L
    D -= X[None, :, :]
    np.abs(D, out=D)
    D *= A
    return L - D


def best_three(f: np.ndarray) -> np.ndarray:
    """Indices of the three smallest entries of f (stable: ties keep the earlier index).

    With fewer than three entries the last index is repeated.
    """
    order = np.argsort(f, kind="stable")[:3]
    if order.size < 3:
        order = np.concatenate([order, np.repeat(order[-1:], 3 - order.size)])
    return order


class GWOSolver(Solver):
    """Original grey wolf optimizer, vectorised over the pack."""

    method = "gwo"
    DEFAULT_OPTIONS = {"a_init": 2.0}

    def _setup(self) -> None:
        self.leaders = np.zeros((3, self.dim))  # alpha, beta, delta positions
        self.leaders_f = np.full(3, np.inf)  # their fitness

    def _iterate(self) -> None:
        if self.nit == 0:
            X = self.initial_population(self.n_agents)
        else:
            a = float(linear_convergence_factor(self.nit - 1, self.maxiter,
                                                float(self.options["a_init"])))
            X = hunt(self.population, self.leaders, _MEAN, a, self.rng)
        X, f = self.evaluate(X)
        self.population, self.population_fun = X, f
        if self.nit == 0:
            idx = best_three(f)
            self.leaders, self.leaders_f = X[idx].copy(), f[idx].copy()
            return
        # Archive update: best three of (old leaders, new pack); old leaders win ties.
        pool_x = np.concatenate([self.leaders, X])
        pool_f = np.concatenate([self.leaders_f, f])
        idx = best_three(pool_f)
        self.leaders, self.leaders_f = pool_x[idx].copy(), pool_f[idx].copy()
