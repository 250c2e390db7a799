"""Contract suite shared by all five optimizers (the pyswarms idea: one suite, every method)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from gcs_planner.errors import ConfigError
from gcs_planner.optimize import ALGORITHMS, DEFAULT_BUDGETS, OptimizeResult, minimize
from gcs_planner.optimize.testfunctions import random_search, shifted_rastrigin, shifted_sphere

from optimize_helpers import Recorder

N, IT, DIM = 20, 12, 6
# Asymmetric box; the sphere's minimum (3, -7, ...) lies partly outside it, so clipping matters.
BOUNDS = np.array([[-1.0, 2.0], [-5.0, 5.0], [0.0, 10.0], [-3.0, -1.0], [1.0, 1.5], [-2.0, 8.0]])
CENTRE = np.array([3.0, -7.0, 4.0, 0.0, 1.2, 5.0])


def sphere_out(X):
    return np.sum((X - CENTRE) ** 2, axis=1)


def run(method, fn=sphere_out, **kw):
    kw.setdefault("n_agents", N)
    kw.setdefault("maxiter", IT)
    return minimize(fn, BOUNDS, method=method, **kw)


def rows_per_iteration(method, n):
    return n  # ABC: 2 * food_number = n for even n


def as_tuple(r: OptimizeResult):
    return (r.x.tobytes(), r.fun, r.nit, r.nfev, r.success, r.message, r.population.tobytes(),
            r.population_fun.tobytes(), r.best_history.tobytes(), r.mean_history.tobytes(),
            r.method, repr(r.params))


def test_public_names():
    assert ALGORITHMS == ("ni-gwo", "gwo", "mp-gwo", "pso", "abc")
    assert DEFAULT_BUDGETS == {"ni-gwo": (245, 60), "gwo": (245, 60), "mp-gwo": (245, 60),
                               "pso": (300, 100), "abc": (300, 100)}


@pytest.mark.parametrize("method", ALGORITHMS)
def test_bounds_respected_and_nfev_counts_rows(method):
    rec = Recorder(sphere_out)
    r = run(method, rec, rng=3)
    rows = rec.rows
    assert rows.shape[1] == DIM
    assert np.all(rows >= BOUNDS[:, 0]) and np.all(rows <= BOUNDS[:, 1])
    assert r.nfev == rows.shape[0] == rows_per_iteration(method, N) * IT
    assert np.all(r.population >= BOUNDS[:, 0]) and np.all(r.population <= BOUNDS[:, 1])
    # The clipped optimum is on the boundary in dims 0, 1: the methods must get close to it
    # (in the median over seeds: a single run of 20 x 12 misses it now and then).
    xs = np.array([run(method, rng=s).x for s in range(9)])
    assert np.median(xs[:, 0]) > 1.0 and np.median(xs[:, 1]) < -3.0


@pytest.mark.parametrize("method", ALGORITHMS)
def test_result_shapes_and_consistency(method):
    r = run(method, rng=1)
    assert isinstance(r, OptimizeResult) and r.method == method
    P = N // 2 if method == "abc" else N
    assert r.x.shape == (DIM,) and r.population.shape == (P, DIM)
    assert r.population_fun.shape == (P,)
    assert r.best_history.shape == r.mean_history.shape == (IT,)
    assert r.nit == IT and r.success and "maximum number of iterations" in r.message
    assert r.fun == pytest.approx(sphere_out(r.x[None])[0], rel=0, abs=0)
    assert r.best_history[-1] == r.fun
    assert np.all(np.diff(r.best_history) <= 0)  # best-so-far never increases
    assert r.fun <= r.population_fun.min()
    np.testing.assert_allclose(r.population_fun, sphere_out(r.population))
    assert r.params["n_agents"] == N and r.params["maxiter"] == IT
    assert r.wall_time_s > 0
    assert r.status == 2 and isinstance(r, dict)


@pytest.mark.parametrize("method", ALGORITHMS)
def test_defaults_are_table_a2(method):
    calls = []
    r = minimize(lambda X: calls.append(len(X)) or np.sum(X**2, axis=1), [[-1, 1]] * 2,
                 method=method, rng=0, callback=lambda res: res.nit >= 2)
    n, it = DEFAULT_BUDGETS[method]
    assert (r.params["n_agents"], r.params["maxiter"]) == (n, it)
    assert r.nfev == 2 * n  # stopped after two iterations of the Table A2 budget
    if method == "abc":
        assert r.params["food_number"] == 150


@pytest.mark.parametrize("method", ALGORITHMS)
def test_same_seed_identical_different_seed_differs(method):
    a, b = run(method, rng=7), run(method, rng=np.random.default_rng(7))
    assert as_tuple(a) == as_tuple(b)
    c = run(method, rng=8)
    assert not np.array_equal(a.population, c.population)


@pytest.mark.parametrize("method", ALGORITHMS)
@pytest.mark.parametrize("how", ["return", "raise"])
def test_callback_stops_run(method, how):
    rec = Recorder(sphere_out)
    seen = []

    def cb(res):
        assert isinstance(res, OptimizeResult)
        seen.append((res.nit, res.nfev, res.best_history.shape[0]))
        if res.nit == 4:
            if how == "raise":
                raise StopIteration
            return True
        return None

    r = run(method, rec, rng=2, callback=cb)
    assert [s[0] for s in seen] == [1, 2, 3, 4]
    assert [s[2] for s in seen] == [1, 2, 3, 4]
    assert r.nit == 4 and r.nfev == rec.rows.shape[0] == 4 * rows_per_iteration(method, N)
    assert r.success and "stopped by callback" in r.message
    assert r.best_history.shape == (4,)


@pytest.mark.parametrize("method", ALGORITHMS)
def test_vectorised_evaluation(method):
    """Calls of `fun` per iteration do not depend on the population size (no per-agent calls)."""
    counts = []
    for n in (10, 40):
        rec = Recorder(sphere_out)
        run(method, rec, n_agents=n, maxiter=5, rng=0)
        counts.append(len(rec.calls))
    assert counts[0] == counts[1] <= 2 * 5


@pytest.mark.parametrize("method", ALGORITHMS)
def test_init_rows_are_used(method):
    init = np.clip(CENTRE, BOUNDS[:, 0], BOUNDS[:, 1])[None, :]  # the constrained optimum
    rec = Recorder(sphere_out)
    r = run(method, rec, rng=0, init=init)
    np.testing.assert_array_equal(rec.calls[0][0], init[0])
    assert r.fun == sphere_out(init)[0]
    np.testing.assert_array_equal(r.x, init[0])


@pytest.mark.parametrize("method", ALGORITHMS)
def test_inf_and_nan_fitness_do_not_break(method):
    def nasty(X):
        f = sphere_out(X)
        f = np.where(X[:, 2] > 6.0, np.inf, f)
        return np.where(X[:, 5] < 0.0, np.nan, f)

    r = run(method, nasty, rng=4)
    assert np.isfinite(r.fun) and r.success
    assert not np.isnan(r.population_fun).any()
    assert not np.isnan(r.population).any()
    assert not np.isnan(r.mean_history).any() and not np.isnan(r.best_history).any()
    assert r.x[2] <= 6.0 and r.x[5] >= 0.0


@pytest.mark.parametrize("method", ALGORITHMS)
def test_all_infinite_is_unsuccessful_not_an_error(method):
    rec = Recorder(lambda X: np.full(X.shape[0], np.inf))
    r = run(method, rec, rng=0)
    assert not r.success and r.fun == np.inf and "no finite" in r.message
    assert np.all(np.isfinite(r.x)) and np.all(r.x >= BOUNDS[:, 0])
    assert np.all(rec.rows >= BOUNDS[:, 0]) and np.all(rec.rows <= BOUNDS[:, 1])


@pytest.mark.parametrize("method", ALGORITHMS)
@pytest.mark.parametrize("make", [shifted_sphere, shifted_rastrigin], ids=["sphere", "rastrigin"])
def test_beats_random_search_at_equal_evaluations(method, make):
    fn = make(12, seed=3)
    ours = [minimize(fn, fn.bounds, method=method, n_agents=40, maxiter=40, rng=s)
            for s in range(3)]
    nfev = ours[0].nfev
    assert all(r.nfev == nfev == 1600 for r in ours)
    rand = [random_search(fn, fn.bounds, nfev=nfev, rng=s).fun for s in range(3)]
    assert np.median([r.fun for r in ours]) < 0.5 * np.median(rand)


def test_bad_arguments_raise_config_error():
    with pytest.raises(ConfigError, match="unknown method"):
        minimize(sphere_out, BOUNDS, method="de")
    with pytest.raises(ConfigError, match="unknown option"):
        minimize(sphere_out, BOUNDS, method="pso", options={"omega": 0.5})
    with pytest.raises(ConfigError, match="bounds"):
        minimize(sphere_out, [[1.0, 0.0]], method="gwo")
    with pytest.raises(ConfigError, match="bounds"):
        minimize(sphere_out, [1.0, 2.0], method="gwo")
    with pytest.raises(ConfigError, match="n_agents"):
        minimize(sphere_out, BOUNDS, method="gwo", n_agents=0)
    with pytest.raises(ConfigError, match="init"):
        minimize(sphere_out, BOUNDS, method="gwo", init=np.zeros((2, 3)))
    with pytest.raises(ConfigError, match="shape"):
        minimize(lambda X: np.zeros(3), BOUNDS, method="gwo", n_agents=5, maxiter=2)


def test_package_is_pure():
    code = ("import sys, gcs_planner.optimize, gcs_planner.optimize.testfunctions; "
            "bad = [m for m in ('pymavlink', 'mavsdk', 'typer', 'matplotlib', 'scipy', 'numba') "
            "if m in sys.modules]; print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True)
    assert out.stdout.strip() == ""


@pytest.mark.parametrize("method", ALGORITHMS)
def test_steppable_solver_matches_front_door(method):
    from gcs_planner.optimize import solver_class

    solver = solver_class(method)(sphere_out, BOUNDS, n_agents=N, maxiter=IT, rng=11)
    while solver.nit < solver.maxiter:
        solver.step()
    with pytest.raises(RuntimeError):
        solver.step()
    a, b = solver.result(), run(method, rng=11)
    assert as_tuple(a) == as_tuple(b)
