"""Shifted benchmark functions (population-vectorised) and a random-search baseline.

Always test population optimizers on *shifted* functions: GWO's update is biased towards the
origin, so an unshifted sphere flatters it.  Each function object takes ``X`` ``(n, dim)`` and
returns ``(n,)``, and carries its ``bounds`` ``(dim, 2)``, ``shift`` ``(dim,)`` (the minimiser)
and ``optimum`` (the minimum value, 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs_planner.optimize.result import OptimizeResult, make_result


@dataclass(frozen=True, slots=True, kw_only=True)
class ShiftedFunction:
    """A classic test function evaluated at ``X - shift``."""

    name: str  # "sphere", "rastrigin", "ackley", "rosenbrock"
    bounds: np.ndarray  # (dim, 2) search box
    shift: np.ndarray  # (dim,) location of the minimum
    optimum: float = 0.0  # minimum value

    def __post_init__(self) -> None:
        if self.name not in _KERNELS:
            raise ValueError(f"unknown test function {self.name!r}; known: {sorted(_KERNELS)}")
        if self.bounds.shape != (self.shift.shape[0], 2):
            raise ValueError("bounds must be (dim, 2) matching shift (dim,)")

    @property
    def dim(self) -> int:
        return int(self.shift.shape[0])

    def __call__(self, X: np.ndarray) -> np.ndarray:
        Z = np.asarray(X, dtype=np.float64) - self.shift
        return _KERNELS[self.name](Z)


def _sphere(Z: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", Z, Z)


def _rastrigin(Z: np.ndarray) -> np.ndarray:
    return 10.0 * Z.shape[1] + np.sum(Z * Z - 10.0 * np.cos(2.0 * np.pi * Z), axis=1)


def _ackley(Z: np.ndarray) -> np.ndarray:
    d = Z.shape[1]
    return (-20.0 * np.exp(-0.2 * np.sqrt(np.sum(Z * Z, axis=1) / d))
            - np.exp(np.sum(np.cos(2.0 * np.pi * Z), axis=1) / d) + 20.0 + np.e)


def _rosenbrock(Z: np.ndarray) -> np.ndarray:
    Y = Z + 1.0  # minimum of the classic form is at 1; shift it to Z = 0
    return np.sum(100.0 * (Y[:, 1:] - Y[:, :-1] ** 2) ** 2 + (1.0 - Y[:, :-1]) ** 2, axis=1)


_KERNELS = {"sphere": _sphere, "rastrigin": _rastrigin, "ackley": _ackley,
            "rosenbrock": _rosenbrock}
_HALF_WIDTH = {"sphere": 100.0, "rastrigin": 5.12, "ackley": 32.768, "rosenbrock": 10.0}


def shifted(name: str, dim: int, *, seed: int = 0, shift_fraction: float = 0.8) -> ShiftedFunction:
    """The ``name`` function in ``dim`` dimensions on its usual symmetric box, minimum moved to a
    point drawn uniformly in ``shift_fraction`` of the box (reproducible from ``seed``)."""
    h = _HALF_WIDTH[name]
    rng = np.random.default_rng(seed)
    shift = rng.uniform(-shift_fraction * h, shift_fraction * h, size=dim)
    bounds = np.tile([-h, h], (dim, 1)).astype(np.float64)
    return ShiftedFunction(name=name, bounds=bounds, shift=shift)


def shifted_sphere(dim: int, *, seed: int = 0) -> ShiftedFunction:
    """Shifted sphere on [-100, 100]^dim."""
    return shifted("sphere", dim, seed=seed)


def shifted_rastrigin(dim: int, *, seed: int = 0) -> ShiftedFunction:
    """Shifted Rastrigin on [-5.12, 5.12]^dim."""
    return shifted("rastrigin", dim, seed=seed)


def random_search(fun: Any, bounds: Any, *, nfev: int, rng: Any = None,
                  batch: int = 4096) -> OptimizeResult:
    """Baseline: ``nfev`` uniform points in the box, best one returned (``method="random"``)."""
    import time

    t0 = time.perf_counter()
    b = np.asarray(bounds, dtype=np.float64)
    g = np.random.default_rng(rng)
    best_x, best_f, done = b[:, 0].copy(), np.inf, 0
    hist: list[float] = []
    while done < nfev:
        m = min(batch, nfev - done)
        X = g.uniform(b[:, 0], b[:, 1], size=(m, b.shape[0]))
        f = np.asarray(fun(X), dtype=np.float64)
        f = np.where(np.isnan(f), np.inf, f)
        j = int(np.argmin(f))
        if f[j] < best_f:
            best_f, best_x = float(f[j]), X[j].copy()
        done += m
        hist.append(best_f)
    h = np.array(hist)
    return make_result(x=best_x, fun=best_f, nit=h.size, nfev=done,
                       success=bool(np.isfinite(best_f)), status=1, message="budget used",
                       population=best_x[None, :], population_fun=np.array([best_f]),
                       best_history=h, mean_history=h.copy(),
                       wall_time_s=time.perf_counter() - t0, method="random",
                       params={"nfev": nfev, "batch": batch})
