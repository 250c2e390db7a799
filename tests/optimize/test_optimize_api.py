"""The scipy-user side of the front door: maxfev, args, the maxiter rule, the dict-like result,
PSO's inertia schedules and walls, options changed between steps, and where numba caches."""

from __future__ import annotations

import os
import re
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs_planner.errors import ConfigError
from gcs_planner.optimize import ALGORITHMS, minimize, solver_class
from gcs_planner.optimize.pso import inertia_weight, reflect

from optimize_helpers import Recorder

ROOT = Path(__file__).resolve().parents[2]
BOUNDS = np.array([[-1.0, 2.0], [-5.0, 5.0], [0.0, 10.0], [-3.0, -1.0]])
CENTRE = np.array([3.0, -7.0, 4.0, 0.0])


def sphere(X, centre=CENTRE):
    return np.sum((X - centre) ** 2, axis=1)


@pytest.mark.parametrize("method", ALGORITHMS)
@pytest.mark.parametrize("maxfev", [7, 101, 260])
def test_maxfev_is_exact(method, maxfev):
    rec = Recorder(sphere)
    r = minimize(rec, BOUNDS, method=method, n_agents=20, maxfev=maxfev, rng=2)
    assert rec.rows.shape[0] == r.nfev == maxfev
    assert r.message == "maximum number of function evaluations reached"
    assert r.fun == pytest.approx(float(np.min(sphere(rec.rows))))
    assert r.params["maxfev"] == maxfev
    # only maxfev: the schedule spans ceil(maxfev / rows per iteration) iterations
    assert r.params["maxiter"] == -(-maxfev // 20) == r.nit


@pytest.mark.parametrize("method", ALGORITHMS)
def test_maxiter_binds_before_maxfev_and_counts_the_initial_population(method):
    rec = Recorder(sphere)
    r = minimize(rec, BOUNDS, method=method, n_agents=20, maxiter=3, maxfev=10_000, rng=2)
    assert r.nfev == rec.rows.shape[0] == 60 and r.nit == 3
    assert r.message == "maximum number of iterations reached"
    one = minimize(sphere, BOUNDS, method=method, n_agents=20, maxiter=1, rng=2)
    assert one.nfev == 20 and one.nit == 1  # maxiter = 1: the initial population, no move


def test_maxfev_with_components_and_fitness_of():
    calls = []

    def comps(X):
        calls.append(X.shape[0])
        return np.stack([np.sum(X ** 2, axis=1), np.abs(X).sum(axis=1)], axis=1)

    r = minimize(lambda X: comps(X).sum(1), BOUNDS, method="mp-gwo", n_agents=20, maxfev=53,
                 components=comps, fitness_of=lambda C: C.sum(axis=1), rng=0)
    assert r.nfev == 53 == sum(calls)


@pytest.mark.parametrize("method", ALGORITHMS)
def test_args_reach_fun(method):
    seen = []

    def fun(X, centre, scale):
        seen.append((centre.tobytes(), scale))
        return scale * sphere(X, centre)

    c = np.array([0.5, 1.0, 2.0, -2.0])
    r = minimize(fun, BOUNDS, (c, 3.0), method=method, n_agents=20, maxiter=4, rng=1)
    assert seen and all(s == (c.tobytes(), 3.0) for s in seen)
    assert r.fun == pytest.approx(3.0 * sphere(r.x[None], c)[0])
    single = minimize(lambda X, k: k * sphere(X), BOUNDS, 2.0, method=method, n_agents=20,
                      maxiter=2, rng=1)  # a single non-tuple argument is wrapped
    assert single.fun == pytest.approx(2.0 * sphere(single.x[None])[0])


def test_result_reads_like_scipy():
    r = minimize(sphere, BOUNDS, method="gwo", n_agents=10, maxiter=3, rng=0)
    assert r["x"] is r.x and r["fun"] == r.fun and r["nfev"] == r.nfev == 30
    assert list(r.keys())[:7] == ["x", "fun", "nit", "nfev", "success", "status", "message"]
    assert "population" in r and "jac" not in r
    assert dict(r)["nit"] == r.nit == 3 and r.get("jac") is None
    with pytest.raises(KeyError):
        r["jac"]
    with pytest.raises(AttributeError):
        r.jac  # noqa: B018


def test_inertia_schedules():
    assert inertia_weight(5, 10, "constant", 0.8, 0.4, 0.9) == 0.8
    assert inertia_weight(0, 10, "linear", 0.9, 0.4, 0.9) == 0.9
    assert inertia_weight(9, 10, "linear", 0.9, 0.4, 0.9) == pytest.approx(0.4)
    assert inertia_weight(3, 10, "damped", 0.8, 0.4, 0.5) == pytest.approx(0.1)
    runs = {s: minimize(sphere, BOUNDS, method="pso", n_agents=20, maxiter=8, rng=4,
                        options={"inertia": s}) for s in ("constant", "linear", "damped")}
    assert len({r.population.tobytes() for r in runs.values()}) == 3  # the schedule is used
    with pytest.raises(ConfigError, match="inertia"):
        minimize(sphere, BOUNDS, method="pso", options={"inertia": "chaotic"})


def test_reflect_mirrors_and_reverses():
    low, high = np.array([0.0, -1.0]), np.array([1.0, 1.0])
    x = np.array([[1.25, -1.5], [2.5, 3.5], [0.5, 0.0]])
    v = np.ones_like(x)
    y, w = reflect(x, v, low, high)
    assert np.allclose(y, [[0.75, -0.5], [0.5, -0.5], [0.5, 0.0]])
    assert np.array_equal(w, [[-1, -1], [1, 1], [1, 1]])  # 2.5 = two folds: same direction


@pytest.mark.parametrize("boundary", ["absorb", "reflect", "random"])
def test_pso_boundaries_keep_rows_inside_and_differ(boundary):
    rec = Recorder(sphere)
    r = minimize(rec, BOUNDS, method="pso", n_agents=20, maxiter=6, rng=3,
                 options={"boundary": boundary, "v_clamp": 1.0})
    rows = rec.rows
    assert np.all(rows >= BOUNDS[:, 0]) and np.all(rows <= BOUNDS[:, 1])
    on_wall = np.isclose(rows, BOUNDS[:, 0]) | np.isclose(rows, BOUNDS[:, 1])
    if boundary == "absorb":
        assert on_wall[20:].mean() > 0.2  # the optimum lies outside: particles pile on walls
    else:
        assert on_wall[20:].mean() < 0.05
    assert r.params["boundary"] == boundary


def test_changed_options_are_honoured_or_refused():
    s = solver_class("pso")(sphere, BOUNDS, n_agents=20, maxiter=10, rng=0)
    s.step()
    s.step()
    with pytest.raises(ConfigError, match="set_options"):
        s.options["v_clamp"] = 0.01  # the old silent bug: params changed, the run did not
    s.set_options(v_clamp=0.01)
    before = s.population.copy()
    s.step()
    vmax = 0.01 * (BOUNDS[:, 1] - BOUNDS[:, 0])
    assert np.all(np.abs(s.population - before) <= vmax + 1e-12)
    assert s.result().params["v_clamp"] == 0.01
    with pytest.raises(ConfigError, match="v_clamp"):
        s.set_options(v_clamp=-1.0)
    assert s.options["v_clamp"] == 0.01 and np.allclose(s.v_max, vmax)  # unchanged on error
    with pytest.raises(ConfigError, match="unknown"):
        s.set_options(omega=0.3)
    abc = solver_class("abc")(sphere, BOUNDS, n_agents=20, maxiter=4, rng=0)
    with pytest.raises(ConfigError, match="food_number"):
        abc.set_options(food_number=5)
    abc.set_options(limit=0)
    assert abc.result().params["limit"] == 0
    ni = solver_class("ni-gwo")(sphere, BOUNDS, n_agents=20, maxiter=4, rng=0)
    with pytest.raises(ConfigError, match="leader_rand"):
        ni.set_options(leader_rand="matrix")


def _env_without_numba_dir(**extra):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(extra)
    return env


def test_numba_cache_locator_points_at_the_user_cache(tmp_path):
    code = ("from gcs_planner.dwa import kernel as dwa_kernel; "  # first: the DWA alone must configure it too
            "print(dwa_kernel.raw_terms_kernel._cache._cache_path); "
            "from gcs_planner.optimize import hunt, fastclip; from gcs_planner.model import kernels; "
            "print(hunt._hunt_kernel._cache._cache_path); "
            "print(fastclip._clip_kernel._cache._cache_path); "
            "print(kernels.lateral_dp_kernel._cache._cache_path)")
    env = _env_without_numba_dir(XDG_CACHE_HOME=str(tmp_path), PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=120, check=True, cwd=tmp_path)
    for line in out.stdout.split():
        assert line.startswith(str(tmp_path / "gcs-planner" / "numba")), line
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=120, check=True, cwd=tmp_path)
    assert all(line.startswith(str(tmp_path / "mine")) for line in out.stdout.split())


def test_read_only_install_caches_in_the_user_folder(tmp_path):
    pkg = tmp_path / "site"
    shutil.copytree(ROOT / "gcs_planner" / "optimize", pkg / "gcs_planner" / "optimize",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("__init__.py", "errors.py"):
        shutil.copy(ROOT / "gcs_planner" / name, pkg / "gcs_planner" / name)
    for p in sorted(pkg.rglob("*"), reverse=True):
        p.chmod(p.stat().st_mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
    pkg.chmod(pkg.stat().st_mode & ~stat.S_IWUSR)
    cache = tmp_path / "xdg"
    code = ("import numpy as np, gcs_planner.optimize.hunt as h; "
            "print(h.hunt(np.zeros((4, 3)), np.ones((3, 3)), np.full(3, 1/3), 1.0, "
            "np.random.default_rng(0)).shape)")
    # GCS_KERNELS=jit: numba's JIT cache is what this is about (the ahead-of-time module, built
    # in the same folder, is tests/optimize/test_aot.py's)
    env = _env_without_numba_dir(XDG_CACHE_HOME=str(cache), PYTHONPATH=str(pkg),
                                 PYTHONDONTWRITEBYTECODE="1", GCS_KERNELS="jit")
    try:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env=env, timeout=180, cwd=tmp_path)
        assert out.returncode == 0, out.stderr
        assert "(4, 3)" in out.stdout
        written = [p.name for p in (cache / "gcs-planner" / "numba").rglob("*.nbi")]
        assert any(n.startswith("hunt._hunt_kernel") for n in written), written
        assert not list(pkg.rglob("*.nbi"))
    finally:
        for p in [pkg, *pkg.rglob("*")]:
            if p.is_dir():
                p.chmod(p.stat().st_mode | stat.S_IWUSR)


def test_docs_example_runs():
    text = (ROOT / "docs" / "algorithms.md").read_text(encoding="utf-8")
    m = re.search(r"<!-- example: outside-objective -->\n```python\n(.*?)```", text, re.S)
    assert m, "docs/algorithms.md lost its runnable example"
    namespace: dict = {}
    exec(compile(m.group(1), "docs/algorithms.md", "exec"), namespace)  # noqa: S102
    assert namespace["vec"].nfev == 5_000 and namespace["res"].note.startswith("mutable")
