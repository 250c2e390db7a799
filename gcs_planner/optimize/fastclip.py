"""Clip a population into the box in one numba pass (``solver.Evaluator.clip``).

``clip_rows(X, low, high)`` equals ``np.clip(X, low, high)`` with NaN coordinates set to the low
bound, value for value; ``np.clip`` with broadcast bounds took ~54 us per 245 x 100 population
here, about 6 % of a plan, this ~5 us.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from gcs_planner.optimize.numba_cache import configure as _configure_numba_cache

_configure_numba_cache()  # before the first @njit: cache in the user's folder, not the package


@njit(cache=True)
def _clip_kernel(X, low, high):  # pragma: no cover - compiled
    n, dim = X.shape
    out = np.empty((n, dim))
    for i in range(n):
        for j in range(dim):
            x = X[i, j]
            if x != x:  # NaN -> the low bound
                out[i, j] = low[j]
            elif x < low[j]:
                out[i, j] = low[j]
            elif x > high[j]:
                out[i, j] = high[j]
            else:
                out[i, j] = x
    return out


def clip_rows(X: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """X ``(n, dim)`` -> a new ``(n, dim)`` float64 array inside ``[low, high]`` ``(dim,)``; NaN -> low."""
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != low.shape[0]:
        raise ValueError(f"rows must be (n, {low.shape[0]}), got {X.shape}")
    return _clip_kernel(X, low, high)
