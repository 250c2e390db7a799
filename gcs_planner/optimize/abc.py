"""ABC: artificial bee colony (Karaboga 2005; Karaboga & Basturk 2007), the paper's comparison
method with Table A2's N_pop = 300 bees, FoodNumber = SN = 150 food sources, 100 cycles.

One iteration is one cycle and evaluates exactly ``2 SN`` rows (= N_pop), in two calls:

* **Employed bees** (SN rows): every source i changes one random dimension j towards or away
  from a random other source k != i: ``v_ij = x_ij + phi (x_ij - x_kj)``, phi ~ U(-1, 1); greedy
  accept (strictly better), else ``trial_i += 1``.  In cycle 0 the "employed" rows are the
  initial sources themselves (accepted unconditionally), so the initial evaluation is part of
  the budget.  A source abandoned by the scout in the previous cycle is re-seeded here: its row
  is a uniform random source, accepted unconditionally, ``trial = 0``.
* **Onlooker bees** (SN rows): each onlooker picks a source by roulette on the fitness
  ``fit = 1 / (1 + f)`` (f >= 0), ``1 + |f|`` (f < 0), 0 for inf (all zero: uniform), all picks
  in one draw, and makes the employed move on it.  Reading "vectorised onlookers": all onlooker
  candidates are built from the sources as they were after the employed phase; for a source
  picked several times, the best improving candidate is kept (trial = 0), otherwise
  ``trial += number of its onlookers``.
* **Scout** (at most one per cycle): the source with the most trials, if above ``limit``, is
  abandoned; it is re-seeded at the start of the next cycle (see above).  ``limit = 100`` as in
  Karaboga's reference C code (``options={"limit": ...}``).

``population`` of the result holds the SN food sources.
"""

from __future__ import annotations

import numpy as np

from gcs_planner.errors import ConfigError
from gcs_planner.optimize.solver import Solver


def abc_fitness(f: np.ndarray) -> np.ndarray:
    """Karaboga's fitness ``(n,)``: 1 / (1 + f) for f >= 0, 1 + |f| for f < 0, 0 for inf."""
    with np.errstate(divide="ignore", invalid="ignore"):
        fit = np.where(f >= 0.0, 1.0 / (1.0 + np.abs(f)), 1.0 + np.abs(f))
    return np.where(np.isfinite(f), fit, 0.0)


def neighbour_moves(S: np.ndarray, which: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Employed/onlooker candidates ``(m, dim)`` for sources ``S[which]`` (which ``(m,)``).

    Per candidate: one random dimension j, one random partner k != which, phi ~ U(-1, 1); the
    randomness is one draw of shape ``(m, 3)``.
    """
    sn, dim = S.shape
    m = which.shape[0]
    u = rng.random((m, 3))
    j = np.minimum((u[:, 0] * dim).astype(np.intp), dim - 1)
    k = np.minimum((u[:, 1] * (sn - 1)).astype(np.intp), sn - 2)
    k = k + (k >= which)  # skip the source itself
    phi = 2.0 * u[:, 2] - 1.0
    V = S[which].copy()
    rows = np.arange(m)
    V[rows, j] += phi * (V[rows, j] - S[k, j])
    return V


class ABCSolver(Solver):
    """Karaboga's ABC with vectorised employed, onlooker and scout phases."""

    method = "abc"
    DEFAULT_OPTIONS = {"food_number": None, "limit": 100}
    FIXED_OPTIONS = frozenset({"food_number"})  # the number of sources is the state's shape

    @classmethod
    def _min_agents(cls) -> int:
        return 4

    def _setup(self) -> None:
        sn = self.options["food_number"]
        sn = self.n_agents // 2 if sn is None else sn
        if isinstance(sn, bool) or int(sn) != sn or not 2 <= int(sn):
            raise ConfigError(f"food_number must be an integer >= 2, got {sn!r}",
                              field="options.food_number")
        self._options["food_number"] = int(sn)
        self.sn = int(sn)
        self.trials = np.zeros(self.sn, dtype=np.int64)
        self.scout = -1  # source to re-seed at the start of the next cycle (-1: none)

    def _configure(self) -> None:
        if not float(self.options["limit"]) >= 0:
            raise ConfigError("limit must be >= 0", field="options.limit")

    def rows_per_iteration(self) -> int:
        return 2 * self.sn

    def params(self) -> dict:
        return {**super().params(), "rows_per_iteration": 2 * self.sn}

    def _iterate(self) -> None:
        sn = self.sn
        idx = np.arange(sn)
        if self.nit == 0:
            S, fS = self.evaluate(self.initial_population(sn))
        else:
            S, fS = self.population.copy(), self.population_fun.copy()
            V = neighbour_moves(S, idx, self.rng)
            if self.scout >= 0:
                V[self.scout] = self.rng.uniform(self.low, self.high)
            V, fV = self.evaluate(V)
            better = fV < fS
            if self.scout >= 0:
                better[self.scout] = True
            S[better], fS[better] = V[better], fV[better]
            self.trials = np.where(better, 0, self.trials + 1)
            if self.scout >= 0:
                self.trials[self.scout] = 0
                self.scout = -1
        # Onlookers: roulette on fitness, one draw for all.
        fit = abc_fitness(fS)
        total = fit.sum()
        p = fit / total if total > 0 and np.isfinite(total) else np.full(sn, 1.0 / sn)
        which = self.rng.choice(sn, size=sn, p=p)
        V, fV = self.evaluate(neighbour_moves(S, which, self.rng))
        order = np.lexsort((fV, which))  # by source, then candidate fitness
        src, first = np.unique(which[order], return_index=True)
        best_c = order[first]  # best candidate per picked source
        improved = fV[best_c] < fS[src]
        up = src[improved]
        S[up], fS[up] = V[best_c[improved]], fV[best_c[improved]]
        n_pick = np.bincount(which, minlength=sn)
        self.trials = self.trials + n_pick
        self.trials[up] = 0
        # Scout: at most one source per cycle.
        worst = int(np.argmax(self.trials))
        if self.trials[worst] > self.options["limit"]:
            self.scout = worst
        self.population, self.population_fun = S, fS
