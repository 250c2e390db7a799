"""NI-GWO's own rules (paper eq. 27-30), tested on the exposed step functions and in a run."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_planner.errors import ConfigError
from gcs_planner.optimize import minimize
from gcs_planner.optimize.ni_gwo import (
    convergence_factor,
    greedy_keep,
    leader_weights,
    move_leaders,
)
from gcs_planner.optimize.testfunctions import shifted_rastrigin
from optimize_helpers import Recorder


def test_eq27_convergence_factor_values():
    I = 60
    a = convergence_factor(np.arange(I), I)
    assert a[0] == pytest.approx(2.0 / (1.0 + np.exp(-5.0)))  # 1.98661
    assert a[0] == pytest.approx(1.987, abs=5e-4)
    # literal eq. 27 with i counted from 0: a(I-1) = 2 / (1 + exp(5 - 10 / I)) = 0.0158
    assert a[-1] == pytest.approx(2.0 / (1.0 + np.exp(5.0 - 10.0 / I)))
    assert 0.013 < a[-1] < 0.016
    assert float(convergence_factor(I, I)) == pytest.approx(0.0134, abs=1e-4)  # the end value
    assert float(convergence_factor(I / 2, I)) == pytest.approx(1.0)  # sigmoid midpoint
    assert np.all(np.diff(a) < 0)  # strictly decreasing
    # slow start (stays high longer than linear), fast end (lower than linear)
    lin = 2.0 - 2.0 * np.arange(I) / I
    assert np.all(a[1:20] > lin[1:20]) and np.all(a[41:] < lin[41:])
    np.testing.assert_allclose(convergence_factor(np.arange(I), I, a_init=1.0), a / 2)


def test_eq29_30_weights_favour_the_better_leader():
    w = leader_weights(np.array([1.0, 2.0, 4.0]))
    np.testing.assert_allclose(w, np.array([4.0, 2.0, 1.0]) / 7.0)  # proportional to 1/f
    assert w.sum() == pytest.approx(1.0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        f = np.sort(rng.uniform(0.01, 100.0, 3))
        w = leader_weights(f)
        assert w.sum() == pytest.approx(1.0) and w[0] >= w[1] >= w[2] > 0
        np.testing.assert_allclose(w * f, (w * f)[0])  # w_i f_i constant
    np.testing.assert_allclose(leader_weights(np.array([3.0, 3.0, 3.0])), [1 / 3] * 3)


def test_eq29_30_weight_guards():
    # f <= 0: shifted, still positive, ordered, normalised
    for f in ([-5.0, -1.0, 3.0], [0.0, 1.0, 2.0], [-2.0, -2.0, -2.0], [0.0, 0.0, 7.0]):
        w = leader_weights(np.array(f))
        assert np.all(np.isfinite(w)) and np.all(w > 0) and w.sum() == pytest.approx(1.0)
        assert w[0] >= w[1] >= w[2]
        assert w[0] <= 2.0 * w[2] + 1e-12  # the shift keeps the ratio at most 2:1
    # inf: weight 0; all inf: equal weights
    w = leader_weights(np.array([1.0, 3.0, np.inf]))
    np.testing.assert_allclose(w, [0.75, 0.25, 0.0])
    np.testing.assert_allclose(leader_weights(np.full(3, np.inf)), [1 / 3] * 3)
    w = leader_weights(np.array([-1.0, np.inf, np.inf]))
    np.testing.assert_allclose(w, [1.0, 0.0, 0.0])
    w = leader_weights(np.array([1e-320, 1.0, 2.0]))  # 1/f overflows
    assert np.all(np.isfinite(w)) and w[0] == pytest.approx(1.0)


def test_eq28_leader_moves_geometry():
    rng = np.random.default_rng(1)
    pack = rng.uniform(-1, 1, (30, 4))
    leaders = pack[:3].copy()
    a = 1.5
    for _ in range(10):
        cand = move_leaders(leaders, pack, a, rng)
        assert cand.shape == (3, 4)
        for j in (1, 2):  # beta, delta step towards/past alpha along the line, 0 <= t <= 2a
            d = leaders[0] - leaders[j]
            t = (cand[j] - leaders[j]) @ d / (d @ d)
            np.testing.assert_allclose(cand[j], leaders[j] + t * d, atol=1e-12)
            assert 0.0 <= t <= 2.0 * a
        # alpha moves along the difference of two distinct pack wolves
        step = cand[0] - leaders[0]
        diffs = pack[:, None, :] - pack[None, :, :]
        cos = np.abs(np.einsum("ijk,k->ij", diffs, step)) / (
            np.linalg.norm(diffs, axis=2) * np.linalg.norm(step) + 1e-300)
        np.fill_diagonal(cos, 0.0)
        assert cos.max() == pytest.approx(1.0)
    vec = move_leaders(leaders, pack, a, rng, per_dimension=True)
    t = (vec[1] - leaders[1]) / (leaders[0] - leaders[1])
    assert np.ptp(t) > 1e-6  # one factor per dimension


def test_greedy_keep_only_where_better():
    old_x, new_x = np.zeros((4, 2)), np.ones((4, 2))
    old_f, new_f = np.array([1.0, 1.0, np.inf, 2.0]), np.array([0.5, 1.0, 3.0, np.inf])
    x, f = greedy_keep(old_x, old_f, new_x, new_f)
    np.testing.assert_array_equal(f, [0.5, 1.0, 3.0, 2.0])
    np.testing.assert_array_equal(x[:, 0], [1.0, 0.0, 1.0, 0.0])


def test_moved_leaders_are_kept_only_when_they_improve():
    """In a run: the three best wolves of iteration t are at least as good at t+1 (same slots),
    the pack's best never worsens, and leaders do move (some strictly improve)."""
    fn = shifted_rastrigin(8, seed=2)
    snaps = []
    r = minimize(fn, fn.bounds, method="ni-gwo", n_agents=25, maxiter=20, rng=5,
                 callback=lambda res: snaps.append((res.population, res.population_fun)))
    improved = 0
    for (X0, f0), (X1, f1) in zip(snaps, snaps[1:]):
        lead = np.argsort(f0, kind="stable")[:3]
        assert np.all(f1[lead] <= f0[lead])
        moved = np.any(X1[lead] != X0[lead], axis=1)
        assert np.all(f1[lead][moved] < f0[lead][moved])  # a moved leader is strictly better
        np.testing.assert_array_equal(X1[lead][~moved], X0[lead][~moved])
        improved += int(moved.sum())
        assert f1.min() <= f0.min()
    assert improved > 0
    assert r.fun == min(f.min() for _, f in snaps)


def test_budget_equals_gwo():
    rec = Recorder(shifted_rastrigin(5))
    r = minimize(rec, shifted_rastrigin(5).bounds, method="ni-gwo", n_agents=30, maxiter=10,
                 rng=0)
    assert r.nfev == 30 * 10 == rec.rows.shape[0]
    # iteration 0: the pack; then per iteration one call of 3 leaders and one of n - 3 others
    assert [len(c) for c in rec.calls] == [30] + [3, 27] * 9


def test_options():
    fn = shifted_rastrigin(5)
    a = minimize(fn, fn.bounds, method="ni-gwo", n_agents=20, maxiter=5, rng=0)
    assert a.params["leader_rand"] == "vector" and a.params["a_init"] == 2.0
    b = minimize(fn, fn.bounds, method="ni-gwo", n_agents=20, maxiter=5, rng=0,
                 options={"leader_rand": "scalar"})
    assert b.params["leader_rand"] == "scalar" and b.fun != a.fun
    with pytest.raises(ConfigError, match="leader_rand"):
        minimize(fn, fn.bounds, method="ni-gwo", options={"leader_rand": "x"})
    with pytest.raises(ConfigError, match="n_agents"):
        minimize(fn, fn.bounds, method="ni-gwo", n_agents=3)
