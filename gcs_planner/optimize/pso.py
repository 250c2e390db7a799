"""PSO: global-best particle swarm (Kennedy & Eberhart 1995; inertia weight of Shi & Eberhart
1998), the paper's comparison method with Table A2's w = 0.8, c1 = 1.45, c2 = 1.5.

Iteration 0 evaluates the initial swarm (velocities start at 0); iteration i >= 1::

    v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x)     r1, r2 ~ U(0, 1) per particle, dimension
    v <- clip(v, -v_max, v_max),  v_max = v_clamp (high - low)    (v_clamp = 0.5: half the range)
    x <- clip(x + v, low, high);  v <- 0 in every clipped coordinate ("absorbing walls")

then evaluates the swarm and updates pbest (strictly better only) and gbest.
"""

from __future__ import annotations

import numpy as np

from gcs_planner.errors import ConfigError
from gcs_planner.optimize.driver import Solver


class PSOSolver(Solver):
    """Inertia-weight global-best PSO, vectorised over the swarm."""

    method = "pso"
    DEFAULT_OPTIONS = {"w": 0.8, "c1": 1.45, "c2": 1.5, "v_clamp": 0.5}

    def _setup(self) -> None:
        if not float(self.options["v_clamp"]) > 0.0:
            raise ConfigError("v_clamp must be > 0 (a fraction of each bound's range)",
                              field="options.v_clamp")
        self.v_max = float(self.options["v_clamp"]) * (self.high - self.low)  # (dim,)
        self.velocity = np.zeros((self.n_agents, self.dim))
        self.pbest = np.empty((0, self.dim))
        self.pbest_f = np.empty(0)

    def _iterate(self) -> None:
        if self.nit == 0:
            X, f = self.evaluate(self.initial_population(self.n_agents))
            self.pbest, self.pbest_f = X.copy(), f.copy()
        else:
            o = self.options
            X = self.population
            gbest = self.pbest[np.argmin(self.pbest_f)]  # (dim,) best so far (in bounds)
            r = self.rng.random((2, self.n_agents, self.dim))
            v = (o["w"] * self.velocity + o["c1"] * r[0] * (self.pbest - X)
                 + o["c2"] * r[1] * (gbest - X))
            v = np.clip(v, -self.v_max, self.v_max)
            raw = X + v
            X, f = self.evaluate(raw)
            self.velocity = np.where(X != raw, 0.0, v)
            better = f < self.pbest_f
            self.pbest[better], self.pbest_f[better] = X[better], f[better]
        self.population, self.population_fun = X, f
