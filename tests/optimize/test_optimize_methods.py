"""Rules of GWO, MP-GWO, PSO and ABC beyond the shared contract."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_planner.errors import ConfigError
from gcs_planner.optimize import minimize
from gcs_planner.optimize.abc import abc_fitness, neighbour_moves
from gcs_planner.optimize.gwo import best_three, leader_candidates, linear_convergence_factor
from gcs_planner.optimize.mp_gwo import component_groups, group_leaders
from gcs_planner.optimize.testfunctions import shifted, shifted_sphere
from optimize_helpers import Recorder


# ---- GWO -------------------------------------------------------------------------------------
def test_gwo_linear_schedule_and_candidate_ranges():
    np.testing.assert_allclose(linear_convergence_factor(np.arange(4), 4), [2.0, 1.5, 1.0, 0.5])
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (500, 2))
    L = np.array([[0.0, 0.0], [1.0, 1.0], [-1.0, 0.5]])
    a = 0.7
    Y = leader_candidates(X, L, a, rng)
    assert Y.shape == (3, 500, 2)
    # |X_l' - X_l| = |A| |C X_l - X| <= a * (2 |X_l| + |X|)
    bound = a * (2 * np.abs(L)[:, None, :] + np.abs(X)[None])
    assert np.all(np.abs(Y - L[:, None, :]) <= bound + 1e-12)
    # a -> 0 collapses every candidate onto its leader
    np.testing.assert_allclose(leader_candidates(X, L, 0.0, rng), np.broadcast_to(
        L[:, None, :], (3, 500, 2)))
    np.testing.assert_array_equal(best_three(np.array([3.0, 1.0, 1.0, 0.0])), [3, 1, 2])
    np.testing.assert_array_equal(best_three(np.array([2.0, 1.0])), [1, 0, 0])


def test_gwo_moves_whole_pack_without_greedy_selection():
    fn = shifted_sphere(4, seed=1)
    snaps = []
    minimize(fn, fn.bounds, method="gwo", n_agents=30, maxiter=8, rng=0,
             callback=lambda r: snaps.append(r.population))
    for a, b in zip(snaps, snaps[1:]):
        assert np.all(np.any(a != b, axis=1))  # every wolf moved, good or bad


# ---- MP-GWO ----------------------------------------------------------------------------------
def test_mp_gwo_groups_and_leaders():
    C = np.array([[0.0, 9.0], [1.0, 8.0], [9.0, 0.0], [8.0, 1.0], [5.0, 5.0], [4.0, 6.0]])
    g = component_groups(C)
    np.testing.assert_array_equal(g, [0, 0, 1, 1, 1, 0])
    f = np.array([5.0, 1.0, 2.0, 0.5, 3.0, 4.0])
    lead = group_leaders(f, g, 2)
    np.testing.assert_array_equal(lead[:, 0], [1, 5, 0])  # group 0 = {0, 1, 5} by total f
    np.testing.assert_array_equal(lead[:, 1], [3, 2, 4])  # group 1 = {2, 3, 4}
    # a group with one member borrows beta, delta from the pack's best three
    g2 = np.array([0, 0, 0, 0, 0, 1])
    lead2 = group_leaders(f, g2, 2)
    np.testing.assert_array_equal(lead2[:, 1], [5, 1, 2])


def test_mp_gwo_uses_components_and_repair():
    fn = shifted_sphere(4, seed=2)
    comp_calls = []

    def components(X):
        comp_calls.append(len(X))
        return np.stack([np.sum((X - fn.shift)[:, :2] ** 2, 1),
                         np.sum((X - fn.shift)[:, 2:] ** 2, 1)], axis=1)

    def repair(X):
        Y = X.copy()
        Y[:, 3] = 7.0  # a visible repair: every moved row gets x3 = 7
        return Y

    rec = Recorder(fn)
    r = minimize(rec, fn.bounds, method="mp-gwo", n_agents=20, maxiter=6, rng=0,
                 components=components, repair=repair)
    assert comp_calls == [20] * 6
    assert np.all(rec.rows[20:, 3] == 7.0) and np.any(rec.rows[:20, 3] != 7.0)
    assert r.nfev == 120
    with pytest.raises(ConfigError, match="repair"):
        minimize(fn, fn.bounds, method="mp-gwo", n_agents=10, maxiter=3,
                 repair=lambda X: X[:-1])
    with pytest.raises(ConfigError, match="components"):
        minimize(fn, fn.bounds, method="mp-gwo", n_agents=10, maxiter=3,
                 components=lambda X: np.zeros((3, 2)))


def test_mp_gwo_with_fitness_of_evaluates_each_row_once_with_the_same_result():
    fn = shifted_sphere(4, seed=2)
    w = np.array([1.0, 1.0])

    def components(X):
        return np.stack([np.sum((X - fn.shift)[:, :2] ** 2, 1),
                         np.sum((X - fn.shift)[:, 2:] ** 2, 1)], axis=1)

    rec = Recorder(fn)
    comp = Recorder(components)
    a = minimize(rec, fn.bounds, method="mp-gwo", n_agents=20, maxiter=6, rng=0,
                 components=comp)
    assert rec.rows.shape[0] == 120 and comp.rows.shape[0] == 120  # two objective passes
    rec2, comp2 = Recorder(fn), Recorder(components)
    b = minimize(rec2, fn.bounds, method="mp-gwo", n_agents=20, maxiter=6, rng=0,
                 components=comp2, fitness_of=lambda C: C @ w)
    assert rec2.rows.shape[0] == 0 and comp2.rows.shape[0] == 120  # one
    assert b.nfev == a.nfev == 120
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.best_history, a.best_history, rtol=1e-12)
    with pytest.raises(ConfigError, match="fitness_of"):
        minimize(fn, fn.bounds, method="mp-gwo", n_agents=10, maxiter=2, components=components,
                 fitness_of=lambda C: C[:2, 0])


def test_mp_gwo_without_components_is_one_group_gwo():
    fn = shifted_sphere(5, seed=4)
    r = minimize(fn, fn.bounds, method="mp-gwo", n_agents=30, maxiter=30, rng=1)
    assert r.success and r.fun < 0.05 * fn(fn.bounds[:, 0][None])[0]


# ---- PSO -------------------------------------------------------------------------------------
def test_pso_velocity_clamp_and_parameters():
    fn = shifted_sphere(5, seed=1)
    snaps = []
    r = minimize(fn, fn.bounds, method="pso", n_agents=20, maxiter=10, rng=0,
                 options={"v_clamp": 0.01}, callback=lambda res: snaps.append(res.population))
    vmax = 0.01 * (fn.bounds[:, 1] - fn.bounds[:, 0])
    for a, b in zip(snaps, snaps[1:]):
        assert np.all(np.abs(b - a) <= vmax + 1e-12)
    assert r.params | {} == {"n_agents": 20, "maxiter": 10, "maxfev": None, "tol": None, "atol": None,
                             "w": 0.8, "c1": 1.45,
                             "c2": 1.5, "v_clamp": 0.01, "inertia": "constant", "w_end": 0.4,
                             "w_damp": 0.99, "boundary": "absorb"}
    with pytest.raises(ConfigError, match="v_clamp"):
        minimize(fn, fn.bounds, method="pso", options={"v_clamp": 0.0})


# ---- ABC -------------------------------------------------------------------------------------
def test_abc_fitness_and_neighbour_moves():
    np.testing.assert_allclose(abc_fitness(np.array([0.0, 1.0, -2.0, np.inf])),
                               [1.0, 0.5, 3.0, 0.0])
    rng = np.random.default_rng(3)
    S = rng.uniform(0, 1, (10, 6))
    which = rng.integers(0, 10, 500)
    V = neighbour_moves(S, which, rng)
    changed = V != S[which]
    assert np.all(changed.sum(axis=1) <= 1) and changed.sum() > 450  # one dimension per bee
    # the change is phi (x_ij - x_kj) with |phi| <= 1 and k != i
    rows, dims = np.nonzero(changed)
    delta = (V - S[which])[rows, dims]
    ok = np.zeros(rows.size, dtype=bool)
    for k in range(10):  # small fixed loop over candidate partners, test only
        d = S[which[rows], dims] - S[k, dims]
        ok |= (k != which[rows]) & (np.abs(delta) <= np.abs(d) + 1e-12) & (np.abs(d) > 0)
    assert ok.all()


def test_abc_one_scout_per_cycle_and_budget():
    flat = Recorder(lambda X: np.ones(X.shape[0]))  # greedy never accepts: only scouts move
    snaps = []
    r = minimize(flat, [[0.0, 1.0]] * 3, method="abc", n_agents=20, maxiter=8, rng=0,
                 options={"limit": 0}, callback=lambda res: snaps.append(res.population))
    assert r.params["food_number"] == 10 and r.nfev == 8 * 20 == flat.rows.shape[0]
    assert [len(c) for c in flat.calls] == [10] * 16
    changed = [int(np.any(a != b, axis=1).sum()) for a, b in zip(snaps, snaps[1:])]
    assert changed == [1] * 7  # exactly one abandoned source re-seeded per cycle
    # with the default limit (100) nothing is abandoned in 8 cycles
    snaps.clear()
    minimize(flat, [[0.0, 1.0]] * 3, method="abc", n_agents=20, maxiter=8, rng=0,
             callback=lambda res: snaps.append(res.population))
    assert all(np.array_equal(a, snaps[0]) for a in snaps)


def test_abc_food_number_option():
    fn = shifted("ackley", 4, seed=1)
    r = minimize(fn, fn.bounds, method="abc", n_agents=30, maxiter=5, rng=0,
                 options={"food_number": 6})
    assert r.population.shape == (6, 4) and r.nfev == 5 * 12
    with pytest.raises(ConfigError, match="food_number"):
        minimize(fn, fn.bounds, method="abc", options={"food_number": 1})
