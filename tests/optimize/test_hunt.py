"""The fused hunting step against the numpy formula of eq. 24-26 / 29-30 on its own uniforms."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from gcs_planner.optimize.gwo import leader_candidates
from gcs_planner.optimize.hunt import hunt, uniforms


def _reference(X, L, w, a, key):
    """numpy: candidates X_l = L - (2 a r1 - a) |2 r2 L - X|, weighted by w, with the kernel's
    uniforms laid out as (wolf, dim, leader, r1/r2)."""
    n, dim = X.shape
    u = uniforms(key, 6 * n * dim).reshape(n, dim, 3, 2)
    r1 = u[..., 0].transpose(2, 0, 1)
    r2 = u[..., 1].transpose(2, 0, 1)
    Lb = L[:, None, :] if L.ndim == 2 else L
    cand = Lb - (2 * a * r1 - a) * np.abs(2 * r2 * Lb - X[None])
    return np.tensordot(w, cand, axes=1)


@pytest.mark.parametrize("per_wolf", [False, True])
def test_hunt_equals_the_numpy_formula(per_wolf):
    rng = np.random.default_rng(3)
    X = rng.uniform(-5, 5, (37, 11))
    L = rng.uniform(-5, 5, (3, 37, 11) if per_wolf else (3, 11))
    w = np.array([0.5, 0.3, 0.2])
    key = 0x1234_5678_9ABC_DEF0
    np.testing.assert_allclose(hunt(X, L, w, 1.3, None, key=key), _reference(X, L, w, 1.3, key),
                               rtol=1e-13, atol=1e-13)


def test_hunt_has_the_gwo_candidate_bounds_and_collapses_at_a_zero():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (400, 3))
    L = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [-1.0, 0.5, 0.2]])
    w = np.full(3, 1 / 3)
    a = 0.7
    Y = hunt(X, L, w, a, rng)
    # same bound as the numpy candidates, averaged: |Y - mean L| <= a mean(2 |L| + |X|)
    bound = a * (2 * np.abs(L).mean(axis=0)[None] + np.abs(X))
    assert np.all(np.abs(Y - L.mean(axis=0)) <= bound + 1e-12)
    np.testing.assert_allclose(hunt(X, L, w, 0.0, rng), np.broadcast_to(L.mean(axis=0), X.shape))
    # and it moves like the numpy reference in distribution: same mean displacement to 2 %
    Yn = np.tensordot(w, leader_candidates(X, L, a, rng), axes=1)
    assert abs(np.abs(Y - X).mean() / np.abs(Yn - X).mean() - 1) < 0.02


def test_hunt_seeding_and_stream_quality():
    X = np.zeros((5, 4))
    L = np.ones((3, 4))
    w = np.full(3, 1 / 3)
    a = hunt(X, L, w, 1.0, np.random.default_rng(7))
    assert np.array_equal(a, hunt(X, L, w, 1.0, np.random.default_rng(7)))
    assert not np.array_equal(a, hunt(X, L, w, 1.0, np.random.default_rng(8)))
    u = uniforms(12345, 200_000)
    assert u.min() >= 0.0 and u.max() < 1.0
    assert stats.kstest(u, "uniform").pvalue > 1e-3
    assert abs(np.corrcoef(u[:-1], u[1:])[0, 1]) < 0.01  # consecutive draws uncorrelated
    assert not np.array_equal(uniforms(1, 100), uniforms(2, 100))


def test_hunt_rejects_bad_leader_shapes():
    with pytest.raises(ValueError, match="leaders"):
        hunt(np.zeros((4, 2)), np.zeros((3, 3)), np.full(3, 1 / 3), 1.0, np.random.default_rng(0))


def test_clip_rows_equals_numpy_clip_with_nan_to_low():
    from gcs_planner.optimize.fastclip import clip_rows

    rng = np.random.default_rng(2)
    X = rng.normal(0, 3, (50, 7))
    X[rng.random(X.shape) < 0.1] = np.nan
    X[0, 0], X[1, 1], X[2, 2] = np.inf, -np.inf, -0.0
    low = np.array([-1.0, -2.0, 0.0, -5.0, 1.0, -1.0, -0.5])
    high = np.array([1.0, 2.0, 3.0, 5.0, 1.0, 0.0, 0.5])
    ref = np.clip(X, low, high)
    ref = np.where(np.isnan(ref), low, ref)
    got = clip_rows(X, low, high)
    np.testing.assert_array_equal(got, ref)
    assert got is not X and np.all((got >= low) & (got <= high))
    with pytest.raises(ValueError, match="rows"):
        clip_rows(X[:, :3], low, high)
