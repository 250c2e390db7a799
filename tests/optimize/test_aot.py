"""The ahead-of-time kernel module (``optimize/aot.py``) computes what numba's JIT computes, bit
for bit, declares the signatures the planner really calls with, and falls back to the JIT when
it must.

The module is built once per machine and kernel source (in the user's numba cache folder, like
the JIT's cache); these tests build it if it is missing, as the first plan would.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs_planner.optimize import aot

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(not aot.enabled(), reason="GCS_KERNELS=jit: the ahead-of-time module is off")


def _aot_kernels():
    for name in aot.AOT_MODULES:
        __import__(name)
    return [k for name in aot.AOT_MODULES for k in aot._LAZY[name] if k.aot is not None]


def _table():
    table = aot.aot_table()
    if not table:
        pytest.fail(f"the ahead-of-time module did not build (see {aot.aot_dir()}/*.failed)")
    return table


def _problem(name="paper-5uav-v-11nfz", **kw):
    from gcs_planner.model import build_problem
    from gcs_planner.scenario import load_scenario

    return build_problem(load_scenario(name), **kw)


def test_every_aot_kernel_is_in_the_built_module():
    table = _table()
    assert sorted(table) == sorted(k.export_name for k in _aot_kernels())
    for k in _aot_kernels():
        assert k._resolve().__wrapped__ is table[k.export_name][0]  # the compiled function, not numba's


@contextlib.contextmanager
def _using(kernel, fn):
    """Calls of ``kernel`` (a LazyKernel) go to ``fn`` inside the block."""
    saved = kernel._fn
    kernel._fn = fn
    try:
        yield
    finally:
        kernel._fn = saved


def _both(kernel, call):
    """``call()`` with ``kernel`` on the ahead-of-time function, then on numba's JIT dispatcher."""
    outs = []
    for fn in (_table()[kernel.export_name][0], kernel.dispatcher):
        with _using(kernel, fn):
            outs.append(call())
    return outs


@pytest.mark.parametrize("scenario", ["paper-5uav-v-11nfz", "fleet-20uav-v-8nfz"])
def test_cost_and_node_kernels_equal_the_jit_bit_for_bit(scenario):
    from gcs_planner.model import kernels

    pb = _problem(scenario)
    rng = np.random.default_rng(4)
    b = pb.bounds
    X = b[:, 0] + rng.random((60, pb.dim)) * (b[:, 1] - b[:, 0])
    X[::7] *= 1.5  # rows outside the bounds take the all-pairs branch
    pairs = kernels.all_pair_segments(pb.enc.n_uav, pb.enc.n_nodes)
    for call in (lambda: kernels.raw_terms_numba(pb.model, X), lambda: kernels.raw_terms_numba(pb.model, X, pairs=pairs)):
        a, j = _both(kernels.raw_terms_kernel, call)
        assert a.shape == (60, 6) and a.tobytes() == j.tobytes()
    a, j = _both(kernels.node_violations_kernel, lambda: kernels.node_violations_numba(pb.model, X))
    assert a.dtype == j.dtype == np.bool_ and np.array_equal(a, j)


def test_construction_hunt_and_clip_kernels_equal_the_jit_bit_for_bit():
    from gcs_planner import planner
    from gcs_planner.model import kernels
    from gcs_planner.optimize import fastclip, hunt

    table = _table()
    for name in ("paper-5uav-v-11nfz", "paper-7uav-diamond-11nfz"):
        pb = _problem(name)
        a, j = _both(kernels.lateral_dp_kernel,
                     lambda: [planner._construct(pb, order) for order in planner.CONSTRUCTION_ORDERS])
        for (xa, ha), (xj, hj) in zip(a, j):
            assert xa.tobytes() == xj.tobytes() and ha == hj
    rng = np.random.default_rng(1)
    X = rng.normal(size=(245, 100))
    L = rng.normal(size=(3, 1, 100))
    L3 = rng.normal(size=(3, 245, 100))
    w = np.array([0.5, 0.3, 0.2])
    for leaders in (L, L3):
        a = table["hunt___hunt_kernel"][0](X, leaders, w, 1.3, np.uint64(2**63 + 12345))
        j = hunt._hunt_kernel.dispatcher(X, leaders, w, 1.3, np.uint64(2**63 + 12345))
        assert a.tobytes() == j.tobytes()
    assert (table["hunt___uniforms_kernel"][0](np.uint64(7), 1000).tobytes()
            == hunt._uniforms_kernel.dispatcher(np.uint64(7), 1000).tobytes())
    X[3, 5] = np.nan
    lo, hi = -np.ones(100), np.ones(100)
    assert (table["fastclip___clip_kernel"][0](X, lo, hi).tobytes()
            == fastclip._clip_kernel.dispatcher(X, lo, hi).tobytes())


def test_a_call_with_other_arrays_goes_to_the_jit():
    """A non-contiguous or wrongly typed array is not handed to the compiled function (it would
    read it as C-contiguous float64): the JIT dispatcher takes that call."""
    from gcs_planner.optimize import fastclip

    _table()
    X = np.arange(40.0).reshape(4, 10)
    lo, hi = np.full(5, 3.0), np.full(5, 20.0)
    strided = X[:, ::2]
    assert not strided.flags.c_contiguous
    assert np.array_equal(fastclip.clip_rows(strided, lo, hi), np.clip(strided, lo, hi))
    as_int = np.arange(20).reshape(4, 5)
    assert np.array_equal(fastclip._clip_kernel(as_int.astype(float), lo, hi), np.clip(as_int, lo, hi))


def test_declared_signatures_are_the_ones_the_planner_calls_with(tmp_path):
    """Under the JIT, the types numba infers for the planner's real calls (NI-GWO staged plan of
    the default scenario, an MP-GWO plan, a 20-UAV fleet plan with the pruned pair list, the
    test-only uniform stream) are the declared ``aot`` signatures: a call site that changes a
    type (a Python int for a float, a strided array) is caught here, not by a slow fallback."""
    code = r"""
import json, numba
from numba.core import sigutils, types
from gcs_planner.planner import plan_mission
from gcs_planner.scenario import load_scenario
from gcs_planner.optimize import aot, hunt
plan_mission(load_scenario("paper-5uav-v-11nfz"), seed=1)
plan_mission(load_scenario("paper-3uav-v-7nfz"), algorithm="mp-gwo", n_agents=30, n_iter=3, seed=1)
plan_mission(load_scenario("fleet-20uav-v-8nfz"), n_agents=20, n_iter=2, seed=1)
hunt.uniforms(5, 10)
def norm(t):
    return t.copy(readonly=False) if isinstance(t, types.Array) else t
out = {}
for name in aot.AOT_MODULES:
    for k in aot._LAZY[name]:
        if k.aot is None:
            continue
        args, _ = sigutils.normalize_signature(k.aot)
        seen = [tuple(map(norm, s)) for s in k.dispatcher.signatures]
        out[k.export_name] = [str(tuple(args)), sorted({str(s) for s in seen})]
print(json.dumps(out))
"""
    env = dict(os.environ, GCS_KERNELS="jit", PYTHONPATH=str(ROOT))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600,
                         cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert set(out) == {k.export_name for k in _aot_kernels()}
    for name, (declared, seen) in out.items():
        assert seen == [declared], name


def test_plans_are_the_same_with_either_path(tmp_path):
    """The whole default plan (staged NI-GWO) written by the CLI with the ahead-of-time module and
    with ``GCS_KERNELS=jit``: the same result.json but the runtime."""
    docs = {}
    for how in ("aot", "jit"):
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        env.pop(aot.ENV, None)
        if how == "jit":
            env[aot.ENV] = "jit"
        for args in (["--seed", "4"],):  # the MP-GWO node test: bit for bit in the kernel test above
            out = tmp_path / f"{how}-{args[-1]}-{len(args)}"
            res = subprocess.run([sys.executable, "-m", "gcs_planner", "plan", *args, "--no-plots", "--out", str(out)],
                                 capture_output=True, text=True, env=env, timeout=600, cwd=tmp_path)
            assert res.returncode == 0, res.stderr
            doc = json.loads((out / "result.json").read_text())
            plan = doc["plan"]
            assert plan.pop("runtime_s") > 0
            plan["algorithm_params"].get("stages", {}).pop("construction_s", None)
            docs.setdefault(tuple(args), []).append(json.dumps(doc, sort_keys=True))
    for args, (a, j) in docs.items():
        assert a == j, args


def test_a_failed_build_warns_once_and_the_jit_serves(tmp_path):
    code = r"""
import warnings, numpy as np
from gcs_planner.optimize import aot, fastclip
assert aot.will_build()
def broken(built):
    raise RuntimeError("no C compiler here")
aot._build = broken
with warnings.catch_warnings(record=True) as w:
    warnings.simplefilter("always")
    out = fastclip.clip_rows(np.array([[5.0, -5.0, np.nan]]), np.zeros(3), np.ones(3))
print(out.tolist(), [str(x.message) for x in w], aot.will_build())
"""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=str(ROOT))
    env.pop(aot.ENV, None)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300,
                         cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    line = res.stdout.strip().splitlines()[-1]
    assert line.startswith("[[1.0, 0.0, 0.0]]"), line
    assert "ahead-of-time kernel build failed (RuntimeError: no C compiler here)" in line
    assert line.endswith("False")  # recorded: the next run does not retry for this key
    failed = list((tmp_path / "cache" / "aot").glob("*.failed"))
    assert len(failed) == 1 and "no C compiler" in failed[0].read_text()
    # the next process: no build, no warning, the JIT (already cached) serves
    code2 = ("import warnings, numpy as np\nwarnings.simplefilter('error')\n"
             "from gcs_planner.optimize import aot, fastclip\n"
             "print(fastclip.clip_rows(np.ones((1, 2)), np.zeros(2), np.ones(2)).tolist(), aot.aot_table())")
    res = subprocess.run([sys.executable, "-c", code2], capture_output=True, text=True, env=env, timeout=300,
                         cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[[1.0, 1.0]] {}"


def test_the_key_follows_the_kernel_sources(tmp_path, monkeypatch):
    key = aot.build_key()
    assert len(key) == 16 and key == aot.build_key()
    assert aot.will_build() is False or not (aot.aot_dir() / key / aot.META).exists()
    monkeypatch.setenv("NUMBA_OPT", "1")  # a numba setting that changes the code changes the key
    assert aot.build_key() != key


def test_a_plan_process_loads_no_numba():
    """With the module built, planning the default scenario imports neither numba nor llvmlite."""
    _table()
    code = ("import sys\nfrom gcs_planner.planner import plan_mission\nfrom gcs_planner.scenario import load_scenario\n"
            "p = plan_mission(load_scenario('paper-3uav-v-11nfz'), n_agents=20, n_iter=3, seed=1)\n"
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'numba', 'llvmlite', 'scipy'}))")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop(aot.ENV, None)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().splitlines()[-1] == "[]"
