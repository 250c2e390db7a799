"""Fused GWO hunting step (eq. 24-25 and the weighted mean of eq. 26 / 29-30) in one numba pass.

``hunt(X, leaders, weights, a, rng)`` returns, for every wolf i and dimension j,
``sum_l w_l (L_lj - A_l |C_l L_lj - X_ij|)`` with ``A_l = 2 a r1 - a`` and ``C_l = 2 r2``, r1, r2
fresh uniforms per leader, wolf and dimension: the weighted mean of the three candidates of
:func:`gcs_planner.optimize.gwo.leader_candidates` (the numpy reference).  The numpy version
draws a ``(2, 3, n, dim)`` block from the Generator and makes six passes over ``(3, n, dim)``
temporaries plus a tensordot; at the paper's 245 x 100 the draw alone (0.5 ms per iteration in a
run, with the kernel evicting the caches in between) was a quarter of a plan's time.

Randomness: uniform number ``idx`` of a call is the SplitMix64 output (Steele, Lea and Flood
2014; the generator that seeds numpy's and xoshiro's states) of ``key + (idx + 1) * golden``,
with one 64-bit ``key`` per call drawn from the caller's Generator.  A counter-based stream has
no state carried through the loop, so the loop vectorises: 0.11 ms per 245 x 100 step against
0.54 ms for the numpy reference (``benchmarks/bench_hunt.py``); a run stays a pure function
of its seed and the Generator stays the one source of randomness.  Doubles take the top 53
bits; ``uniforms(key, size)`` returns the stream in the kernel's order (wolf, dimension, leader,
r1 then r2) for the tests.

Pure: numpy and numba only.
"""

from __future__ import annotations

import numpy as np
from numpy import uint64

from gcs_planner.optimize.aot import njit  # numba.njit made lazy; ``aot=``: in the ahead-of-time module

_TO_UNIT = 1.0 / 9007199254740992.0  # 2**-53


_GOLDEN = 0x9E3779B97F4A7C15


@njit(cache=True, inline="always")
def _unit(key, idx):  # pragma: no cover - compiled
    """Uniform in [0, 1) number ``idx`` of the SplitMix64 stream of ``key``: a pure function of
    (key, idx), so the kernel's loops carry no generator state and vectorise."""
    z = key + (idx + uint64(1)) * uint64(_GOLDEN)
    z = (z ^ (z >> uint64(30))) * uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> uint64(27))) * uint64(0x94D049BB133111EB)
    z = z ^ (z >> uint64(31))
    return float(z >> uint64(11)) * _TO_UNIT


@njit(cache=True, aot="f8[::1](u8, i8)")
def _uniforms_kernel(key, size):  # pragma: no cover - compiled
    out = np.empty(size)
    for i in range(size):
        out[i] = _unit(key, uint64(i))
    return out


@njit(cache=True, aot="f8[:,::1](f8[:,::1], f8[:,:,::1], f8[::1], f8, u8)")
def _hunt_kernel(X, L, w, a, key):  # pragma: no cover - compiled
    n, dim = X.shape
    shared = L.shape[1] == 1
    out = np.empty((n, dim))
    two_a = 2.0 * a
    for i in range(n):
        li = 0 if shared else i
        for j in range(dim):
            x = X[i, j]
            base = uint64((i * dim + j) * 6)
            acc = 0.0
            for k in range(3):
                r1 = _unit(key, base + uint64(2 * k))
                r2 = _unit(key, base + uint64(2 * k + 1))
                lead = L[k, li, j]
                acc += w[k] * (lead - (two_a * r1 - a) * abs(2.0 * r2 * lead - x))
            out[i, j] = acc
    return out


def _key(rng: np.random.Generator) -> np.uint64:
    return rng.integers(0, np.iinfo(np.uint64).max, dtype=np.uint64, endpoint=True)


def uniforms(key: int, size: int) -> np.ndarray:
    """The first ``size`` uniforms of the stream keyed by ``key`` (uint64): ``(size,)``."""
    return _uniforms_kernel(np.uint64(key), int(size))


def hunt(X: np.ndarray, leaders: np.ndarray, weights: np.ndarray, a: float,
         rng: np.random.Generator, *, key: int | None = None) -> np.ndarray:
    """Weighted GWO move of every wolf: ``(n, dim)``.

    X ``(n, dim)``; leaders ``(3, dim)`` (one triple for the pack) or ``(3, n, dim)`` (a triple
    per wolf, MP-GWO); weights ``(3,)`` (``1/3`` each for GWO, eq. 29-30 for NI-GWO); ``a`` the
    convergence factor.  Draws one key (four words) from ``rng`` unless ``key`` is given; the
    uniforms are used in the order wolf, dimension, leader, (r1, r2).
    """
    X = np.ascontiguousarray(X, dtype=np.float64)
    n, dim = X.shape
    L = np.asarray(leaders, dtype=np.float64)
    L = np.ascontiguousarray(L[:, None, :] if L.ndim == 2 else L)
    if L.shape[0] != 3 or L.shape[2] != dim or L.shape[1] not in (1, n):
        raise ValueError(f"leaders must be (3, {dim}) or (3, {n}, {dim}), got {np.shape(leaders)}")
    k = _key(rng) if key is None else np.uint64(key)
    return _hunt_kernel(X, L, np.ascontiguousarray(weights, dtype=np.float64), float(a), k)
