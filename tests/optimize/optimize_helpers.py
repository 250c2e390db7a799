"""Shared helpers for the optimizer tests."""

from __future__ import annotations

import numpy as np


class Recorder:
    """Wraps an objective and records every row it is given (copies) and every call."""

    def __init__(self, fn):
        self.fn = fn
        self.calls: list[np.ndarray] = []

    def __call__(self, X):
        X = np.asarray(X)
        assert X.dtype == np.float64 and X.ndim == 2
        self.calls.append(X.copy())
        return self.fn(X)

    @property
    def rows(self) -> np.ndarray:
        return np.concatenate(self.calls) if self.calls else np.empty((0, 0))


