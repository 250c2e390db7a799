"""PSO: global-best particle swarm (Kennedy & Eberhart 1995; inertia weight of Shi & Eberhart
1998), the paper's comparison method with Table A2's w = 0.8, c1 = 1.45, c2 = 1.5.

Iteration 0 evaluates the initial swarm (velocities start at 0); iteration i >= 1 (move
k = i - 1 = 0 .. maxiter - 2)::

    v <- w_k v + c1 r1 (pbest - x) + c2 r2 (gbest - x)   r1, r2 ~ U(0, 1) per particle, dimension
    v <- clip(v, -v_max, v_max),  v_max = v_clamp (high - low)    (v_clamp = 0.5: half the range)
    x <- x + v, then the boundary rule on every coordinate outside [low, high]

then evaluates the swarm and updates pbest (strictly better only) and gbest.

Inertia schedule ``inertia`` (``w_k``):

* ``"constant"`` (default, Table A2): ``w_k = w``;
* ``"linear"`` (Shi & Eberhart 1999): ``w`` at the first move to ``w_end`` at the last,
  ``w_k = w + (w_end - w) k / max(K - 1, 1)``, K = maxiter - 1 moves;
* ``"damped"``: ``w_k = w * w_damp ** k``.

Boundary rule ``boundary``:

* ``"absorb"`` (default): clip to the wall, velocity 0 in that coordinate;
* ``"reflect"``: mirror the position in the wall (repeatedly, for steps longer than the box) and
  reverse the velocity in that coordinate for every odd number of reflections;
* ``"random"``: redraw the coordinate uniformly in its bounds, velocity kept.
"""

from __future__ import annotations

import numpy as np

from gcs_planner.errors import ConfigError
from gcs_planner.optimize.solver import Solver

INERTIA = ("constant", "linear", "damped")
BOUNDARY = ("absorb", "reflect", "random")


def inertia_weight(k: int, n_moves: int, schedule: str, w: float, w_end: float,
                   w_damp: float) -> float:
    """Inertia ``w_k`` of move ``k`` (0-based) out of ``n_moves`` (see the module docstring)."""
    if schedule == "constant":
        return w
    if schedule == "linear":
        return w + (w_end - w) * k / max(n_moves - 1, 1)
    return w * w_damp ** k


def reflect(x: np.ndarray, v: np.ndarray, low: np.ndarray,
            high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mirror ``x`` ``(n, dim)`` into ``[low, high]`` ``(dim,)``; ``v`` reversed per odd fold."""
    width = high - low
    safe = np.where(width > 0, width, 1.0)
    u = (x - low) / safe  # in units of the width
    k = np.floor(u)
    frac = u - k
    odd = (k.astype(np.int64) % 2) != 0
    y = low + np.where(odd, 1.0 - frac, frac) * safe
    y = np.where(width > 0, y, low)
    return np.clip(y, low, high), np.where(odd, -v, v)


class PSOSolver(Solver):
    """Inertia-weight global-best PSO, vectorised over the swarm."""

    method = "pso"
    DEFAULT_OPTIONS = {"w": 0.8, "c1": 1.45, "c2": 1.5, "v_clamp": 0.5,
                       "inertia": "constant", "w_end": 0.4, "w_damp": 0.99,
                       "boundary": "absorb"}

    def _setup(self) -> None:
        self.velocity = np.zeros((self.n_agents, self.dim))
        self.pbest = np.empty((0, self.dim))
        self.pbest_f = np.empty(0)

    def _configure(self) -> None:
        o = self.options
        if not float(o["v_clamp"]) > 0.0:
            raise ConfigError("v_clamp must be > 0 (a fraction of each bound's range)",
                              field="options.v_clamp")
        if o["inertia"] not in INERTIA:
            raise ConfigError(f"inertia must be one of {', '.join(INERTIA)}, got {o['inertia']!r}",
                              field="options.inertia")
        if o["boundary"] not in BOUNDARY:
            raise ConfigError(
                f"boundary must be one of {', '.join(BOUNDARY)}, got {o['boundary']!r}",
                field="options.boundary")
        if not 0.0 < float(o["w_damp"]) <= 1.0:
            raise ConfigError("w_damp must be in (0, 1]", field="options.w_damp")
        self.v_max = float(o["v_clamp"]) * (self.high - self.low)  # (dim,)

    def _iterate(self) -> None:
        if self.nit == 0:
            X, f = self.evaluate(self.initial_population(self.n_agents))
            self.pbest, self.pbest_f = X.copy(), f.copy()
        else:
            o = self.options
            X = self.population
            w = inertia_weight(self.nit - 1, self.maxiter - 1, o["inertia"], float(o["w"]),
                               float(o["w_end"]), float(o["w_damp"]))
            gbest = self.pbest[np.argmin(self.pbest_f)]  # (dim,) best so far (in bounds)
            r = self.rng.random((2, self.n_agents, self.dim))
            v = (w * self.velocity + o["c1"] * r[0] * (self.pbest - X)
                 + o["c2"] * r[1] * (gbest - X))
            v = np.clip(v, -self.v_max, self.v_max)
            raw = X + v
            if o["boundary"] == "reflect":
                raw, v = reflect(raw, v, self.low, self.high)
            elif o["boundary"] == "random":
                out = (raw < self.low) | (raw > self.high)
                if out.any():
                    fresh = self.rng.uniform(self.low, self.high, size=raw.shape)
                    raw = np.where(out, fresh, raw)
            X, f = self.evaluate(raw)
            # absorbing walls (and a NaN coordinate sent to `low`): velocity 0 where clipped
            self.velocity = np.where(X != raw, 0.0, v)
            better = f < self.pbest_f
            self.pbest[better], self.pbest_f[better] = X[better], f[better]
        self.population, self.population_fun = X, f
