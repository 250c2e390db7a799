"""What a scipy user passes, spelled as scipy spells it (issue 22): a scalar objective with
``vectorized=False``, the 1- and 3-row calls a vectorized one gets, ``scipy.optimize.Bounds`` and
(low, high) pairs, ``x0``, ``tol`` / ``atol``, both callback styles with scipy's stop rules, and a
result that is a mutable ``scipy.optimize.OptimizeResult`` with a short repr."""

from __future__ import annotations

import pickle
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize
from scipy.optimize import Bounds, rosen

import gcs_planner.optimize
from gcs_planner.errors import ConfigError
from gcs_planner.optimize import ALGORITHMS, OptimizeResult, OptimizeWarning, minimize, solver_class

from optimize_helpers import Recorder

ROOT = Path(__file__).resolve().parents[2]
LB = np.array([-1.0, -5.0, 0.0, -3.0, 1.0])
UB = np.array([2.0, 5.0, 10.0, -1.0, 1.5])
BOUNDS = np.stack([LB, UB], axis=1)
CENTRE = np.array([3.0, -7.0, 4.0, 0.0, 1.2])


def sphere_rows(X):
    return np.sum((X - CENTRE) ** 2, axis=1)


def sphere_scalar(x):
    assert x.shape == (5,)
    return float(np.sum((x - CENTRE) ** 2))


# -- the objective ---------------------------------------------------------------------------

@pytest.mark.parametrize("method", ALGORITHMS)
def test_scalar_objective_with_vectorized_false(method):
    calls = []

    def f(x):
        calls.append(x.shape)
        return sphere_scalar(x)

    r = minimize(f, BOUNDS, method=method, n_agents=12, maxiter=5, rng=3, vectorized=False)
    assert set(calls) == {(5,)} and len(calls) == r.nfev == 60
    vec = minimize(sphere_rows, BOUNDS, method=method, n_agents=12, maxiter=5, rng=3)
    assert r.fun == vec.fun and np.array_equal(r.x, vec.x)  # the same run, called row by row
    # scipy's own scalar test function, as a DE user would hand it over
    ro = minimize(rosen, [(-2.0, 2.0)] * 4, method=method, n_agents=20, maxiter=10, rng=0,
                  vectorized=False)
    assert ro.success and ro.fun == rosen(ro.x)


def test_scalar_objective_without_the_switch_says_what_to_do():
    with pytest.raises(ConfigError, match="vectorized=False"):
        minimize(sphere_scalar_any := (lambda x: float(np.sum(x ** 2))), BOUNDS, method="gwo",
                 n_agents=5, maxiter=2)
    del sphere_scalar_any
    with pytest.raises(ConfigError, match="X.T"):  # DE's column layout
        minimize(lambda X: np.sum(X, axis=0), BOUNDS, method="gwo", n_agents=7, maxiter=2)
    with pytest.raises(ConfigError, match="scalar"):
        minimize(lambda x: x, BOUNDS, method="gwo", n_agents=5, maxiter=2, vectorized=False)


def test_vectorized_objective_gets_two_dimensional_1_and_3_row_calls():
    rec = Recorder(sphere_rows)
    minimize(rec, BOUNDS, method="ni-gwo", n_agents=10, maxfev=24, rng=0)
    sizes = [c.shape for c in rec.calls]
    assert (3, 5) in sizes  # NI-GWO's leaders, every iteration
    assert (1, 5) in sizes  # the row budget cuts the last call to one row: still 2-D
    assert sum(s[0] for s in sizes) == 24

    def scalar_for_one_row(X):  # e.g. rosen(X.T) style code that returns a float for one row
        f = sphere_rows(X)
        return float(f[0]) if X.shape[0] == 1 else f

    r = minimize(scalar_for_one_row, BOUNDS, method="ni-gwo", n_agents=10, maxfev=24, rng=0)
    assert r.nfev == 24


# -- bounds and x0 ---------------------------------------------------------------------------

@pytest.mark.parametrize("method", ALGORITHMS)
def test_scipy_bounds_and_pairs_are_the_same_box(method):
    ref = minimize(sphere_rows, BOUNDS, method=method, n_agents=10, maxiter=4, rng=1)
    for b in (Bounds(LB, UB), Bounds(LB.tolist(), UB.tolist(), keep_feasible=True),
              list(zip(LB, UB)), tuple((float(a), float(c)) for a, c in zip(LB, UB))):
        r = minimize(sphere_rows, b, method=method, n_agents=10, maxiter=4, rng=1)
        assert r.fun == ref.fun and np.array_equal(r.population, ref.population)
    rec = Recorder(lambda X: np.sum(X ** 2, axis=1))
    r = minimize(rec, Bounds(-1.0, 2.0), method=method, x0=np.full(3, 0.5), n_agents=8,
                 maxiter=2, rng=0)  # scalar lb, ub: the dimension comes from x0
    assert r.x.shape == (3,) and rec.rows.min() >= -1.0 and rec.rows.max() <= 2.0


def test_bounds_a_box_cannot_have_are_refused_clearly():
    with pytest.raises(ConfigError, match="finite"):
        minimize(sphere_rows, Bounds(LB, np.inf), method="gwo")
    with pytest.raises(ConfigError, match=r"row\(s\) \[1\]"):
        minimize(sphere_rows, [(0, 1), (0, None), (0, 1), (0, 1), (0, 1)], method="gwo")
    one = minimize(lambda X: X[:, 0], Bounds(0.0, 1.0), method="gwo", n_agents=5, maxiter=2)
    assert one.x.shape == (1,)  # Bounds(0, 1) without x0 is one-dimensional, as in scipy


@pytest.mark.parametrize("method", ALGORITHMS)
def test_x0_is_in_the_initial_population(method):
    x0 = np.array([1.5, -4.0, 4.0, -1.0, 1.2])
    init = np.tile(np.array([0.0, 0.0, 5.0, -2.0, 1.1]), (2, 1))
    rec = Recorder(sphere_rows)
    r = minimize(rec, BOUNDS, method=method, x0=x0, init=init, n_agents=10, maxiter=3, rng=0)
    first = rec.calls[0]
    np.testing.assert_array_equal(first[0], x0)  # x0 first, then the init rows
    np.testing.assert_array_equal(first[1:3], init)
    assert r.fun <= sphere_rows(x0[None])[0]


def test_x0_shapes_and_box_are_checked():
    with pytest.raises(ConfigError, match="outside the bounds"):
        minimize(sphere_rows, BOUNDS, method="gwo", x0=np.zeros(5))  # 0 < 1 in the last dim
    with pytest.raises(ConfigError, match=r"init"):
        minimize(sphere_rows, BOUNDS, method="gwo", x0=np.tile(LB, (2, 1)))
    with pytest.raises(ConfigError, match="x0"):
        minimize(sphere_rows, BOUNDS, method="gwo", init=LB)  # a (dim,) start belongs in x0


# -- tol / atol ------------------------------------------------------------------------------

@pytest.mark.parametrize("method", ALGORITHMS)
def test_tol_stops_when_the_spread_is_small(method):
    kw = dict(method=method, n_agents=20, maxiter=400, rng=5)
    r = minimize(sphere_rows, BOUNDS, tol=1e-2, **kw)
    assert r.status == 0 and r.message.startswith("converged") and r.nit < 400
    # the rule is scipy DE's, on the method's fitness set, and it was not met one step earlier
    s = solver_class(method)(sphere_rows, BOUNDS, n_agents=20, maxiter=400, rng=5, tol=1e-2)
    spreads = []
    while not s.done:
        s.step()
        f = s.convergence_fun()
        spreads.append((np.std(f), 1e-2 * abs(np.mean(f))))
    assert s.nit == r.nit and spreads[-1][0] <= spreads[-1][1]
    assert all(sd > lim for sd, lim in spreads[:-1])
    if method == "pso":
        np.testing.assert_array_equal(s.convergence_fun(), s.pbest_f)
    else:
        np.testing.assert_array_equal(s.convergence_fun(), s.population_fun)
    a = minimize(lambda X: np.full(X.shape[0], 7.0), BOUNDS, atol=0.0, **kw)  # std 0 <= 0
    assert a.status == 0 and a.nit == 1


@pytest.mark.parametrize("method", ALGORITHMS)
def test_tol_is_off_by_default(method):
    flat = minimize(lambda X: np.full(X.shape[0], 7.0), BOUNDS, method=method, n_agents=10,
                    maxiter=6, rng=0)
    assert flat.nit == 6 and flat.status == 2 and flat.params["tol"] is None
    with pytest.raises(ConfigError, match="tol"):
        minimize(sphere_rows, BOUNDS, method=method, tol=-1.0)
    with pytest.raises(ConfigError, match="atol"):
        minimize(sphere_rows, BOUNDS, method=method, atol="x")


def test_atol_and_tol_add_up_and_inf_never_converges():
    r = minimize(sphere_rows, BOUNDS, method="pso", n_agents=20, maxiter=300, rng=0, atol=1e-2)
    s = solver_class("pso")(sphere_rows, BOUNDS, n_agents=20, maxiter=300, rng=0, atol=1e-2,
                            tol=1e-2)
    while not s.done:
        s.step()
    assert r.status == 0 and s.nit < r.nit  # atol + tol * |mean| (~6): a wider margin, earlier

    def with_inf(X):
        f = sphere_rows(X)
        f[0] = np.inf  # always one infinite row: scipy DE never calls that converged
        return f

    r = minimize(with_inf, BOUNDS, method="gwo", n_agents=20, maxiter=30, rng=0, atol=1e6)
    assert r.status == 2 and r.nit == 30


# -- callbacks -------------------------------------------------------------------------------

@pytest.mark.parametrize("method", ALGORITHMS)
def test_callback_intermediate_result_keyword_and_stop_rules(method):
    seen = []

    def cb(intermediate_result):  # scipy passes it by this keyword
        assert isinstance(intermediate_result, scipy.optimize.OptimizeResult)
        seen.append((intermediate_result.nit, intermediate_result.status))
        if intermediate_result.nit == 3:
            raise StopIteration

    r = minimize(sphere_rows, BOUNDS, method=method, n_agents=10, maxiter=8, rng=0, callback=cb)
    assert seen == [(1, -1), (2, -1), (3, -1)]
    assert r.status == 99 and r.nit == 3 and r.success and "stopped by callback" in r.message
    for stop in (True, np.True_):
        r = minimize(sphere_rows, BOUNDS, method=method, n_agents=10, maxiter=8, rng=0,
                     callback=lambda res, stop=stop: stop if res.nit == 2 else None)
        assert r.status == 99 and r.nit == 2


@pytest.mark.parametrize("value", [np.zeros(3), 1, "yes", np.array([True])])
def test_callback_other_return_values_are_ignored_with_one_warning(value):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = minimize(sphere_rows, BOUNDS, method="ni-gwo", n_agents=10, maxiter=6, rng=0,
                     callback=lambda res: value)
    assert r.nit == 6 and r.status == 2  # not stopped, not crashed
    mine = [w for w in caught if issubclass(w.category, OptimizeWarning)]
    assert len(mine) == 1 and "ignored" in str(mine[0].message)
    assert mine[0].filename == __file__  # points at the caller's minimize line


def test_callback_false_and_none_continue_silently():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for v in (None, False, np.False_):
            r = minimize(sphere_rows, BOUNDS, method="gwo", n_agents=10, maxiter=4, rng=0,
                         callback=lambda res, v=v: v)
            assert r.nit == 4


def test_callback_de_style_xk_convergence():
    got = []

    def cb(xk, convergence):
        got.append((xk.copy(), convergence))
        xk[:] = 99.0  # a copy: the run is not disturbed
        return convergence > 1.0  # scipy DE: val > 1 means converged

    r = minimize(sphere_rows, BOUNDS, method="pso", n_agents=20, maxiter=300, rng=2, tol=1e-3,
                 callback=cb)
    assert all(x.shape == (5,) and isinstance(c, float) for x, c in got)
    assert got[-1][1] > 1.0 and all(c <= 1.0 for _, c in got[:-1])
    assert r.status in (0, 99) and r.nit == len(got) and not np.any(r.x == 99.0)
    kw = minimize(sphere_rows, BOUNDS, method="gwo", n_agents=10, maxiter=3, rng=2,
                  callback=lambda x, *, convergence: got.append(convergence))
    assert kw.nit == 3 and got[-1] == 0.0  # tol off: the value is 0
    with pytest.raises(ConfigError, match="callback"):
        minimize(sphere_rows, BOUNDS, method="gwo", callback=lambda a, b, c: None)


# -- the result ------------------------------------------------------------------------------

def test_result_is_a_mutable_scipy_optimize_result_with_a_short_repr():
    r = minimize(lambda X: np.sum(X ** 2, axis=1), np.tile([-1.0, 1.0], (100, 1)),
                 method="ni-gwo", n_agents=245, maxiter=3, rng=0)
    assert isinstance(r, scipy.optimize.OptimizeResult) and isinstance(r, OptimizeResult)
    for key in ("status", "success", "message", "nit", "nfev", "x", "fun"):
        assert r[key] is getattr(r, key)
    r.fun = 1.0
    r["note"] = "mine"
    assert r["fun"] == 1.0 and r.note == "mine" and "note" in dir(r)
    del r.note
    assert "note" not in r
    text = repr(r)
    assert len(text) < 1500 and "(245, 100)" in text and "message" in text
    spso = minimize(lambda X: np.sum(X ** 2, axis=1), np.tile([-1.0, 1.0], (30, 1)),
                    method="pso", n_agents=500, maxiter=201, rng=0)  # the 13 kB case
    assert len(repr(spso)) < 1500 and str(spso) == repr(spso)
    back = pickle.loads(pickle.dumps(r))
    assert type(back) is type(r) and np.array_equal(back.population, r.population)


def test_result_without_scipy_loaded_is_plain_and_never_imports_it():
    code = ("import sys, numpy as np; from gcs_planner.optimize import minimize, OptimizeResult; "
            "r = minimize(lambda X: X.sum(1), [(0, 1)] * 3, method='gwo', n_agents=6, maxiter=2); "
            "r.fun = 2.0; print(type(r).__name__, r['fun'], 'scipy.optimize' in sys.modules); "
            "s = r.to_scipy(); import scipy.optimize as so; "
            "print(isinstance(s, so.OptimizeResult), s.fun, s.status)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True, cwd=ROOT)
    assert out.stdout.split() == ["OptimizeResult", "2.0", "False", "True", "2.0", "2"]


def test_package_docstring_names_numba():
    doc = gcs_planner.optimize.__doc__
    assert "numpy only" not in doc and "numba" in doc


def test_unknown_options_and_arguments_are_still_refused():
    with pytest.raises(ConfigError, match="unknown option"):
        minimize(sphere_rows, BOUNDS, method="pso", options={"popsize": 15})
    with pytest.raises(TypeError):
        minimize(sphere_rows, BOUNDS, method="pso", popsize=15)  # type: ignore[call-arg]
