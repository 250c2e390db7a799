"""Our NI-GWO against mealpy 3.0.3's OriginalGWO on the same fitness at the same evaluations.

The issue's bar: our NI-GWO at least 10 times faster and not worse in median fitness.  mealpy
pins ``numpy<=1.26``, so it runs in its own virtual environment ``benchmarks/.venv-mealpy``
(created on first use: mealpy==3.0.3, numpy<=1.26, numba, scipy, and this project with
``--no-deps``), in a subprocess; ours runs in this process.  Informational, never pass/fail.

    python benchmarks/mealpy_compare.py                       # planning fitness, default scenario
    python benchmarks/mealpy_compare.py --function sphere --dim 40
    python benchmarks/mealpy_compare.py --setup-only          # only create the venv

Evaluations: ours ``n_agents * maxiter`` rows (245 x 60 = 14,700); mealpy evaluates its initial
population plus ``epoch`` generations, so it gets ``epoch = maxiter - 1`` (also 14,700 calls,
counted by a wrapper and printed).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE / "mealpy"))

from fitness import make_fitness  # noqa: E402

from gcs_planner.optimize import minimize  # noqa: E402

VENV_PACKAGES = ["mealpy==3.0.3", "numpy<=1.26", "numba", "scipy", "pymap3d", "tifffile"]


def venv_python(venv: Path) -> Path:
    return venv / "bin" / "python"


def ensure_venv(venv: Path) -> Path:
    py = venv_python(venv)
    if not py.exists():
        print(f"creating {venv} ...", flush=True)
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", *VENV_PACKAGES], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "-e", str(ROOT), "--no-deps"],
                       check=True)
    return py


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--function", choices=["planning", "sphere", "rastrigin"], default="planning")
    ap.add_argument("--scenario", default="paper-5uav-v-11nfz")
    ap.add_argument("--dim", type=int, default=40, help="dimension of sphere / rastrigin")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--n-agents", type=int, default=245)
    ap.add_argument("--maxiter", type=int, default=60)
    ap.add_argument("--method", default="ni-gwo", help="our method (default ni-gwo)")
    ap.add_argument("--venv", type=Path, default=HERE / ".venv-mealpy")
    ap.add_argument("--setup-only", action="store_true")
    args = ap.parse_args()

    py = ensure_venv(args.venv)
    if args.setup_only:
        return
    seeds = list(range(args.seeds))
    spec = {"function": args.function, "scenario": args.scenario, "dim": args.dim,
            "seeds": seeds, "pop_size": args.n_agents, "epoch": args.maxiter - 1,
            "bench_dir": str(HERE / "mealpy")}

    t0 = time.perf_counter()
    out = subprocess.run([str(py), str(HERE / "mealpy" / "run_mealpy.py"), json.dumps(spec)],
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        sys.exit(f"mealpy worker failed:\n{out.stderr[-4000:]}")
    theirs = json.loads(out.stdout.strip().splitlines()[-1])
    t_mealpy_total = time.perf_counter() - t0

    fun, bounds = make_fitness(spec)
    fun(np.tile(bounds.mean(axis=1), (2, 1)))  # warm-up (numba JIT) outside the timing
    ours = []
    for s in seeds:
        r = minimize(fun, bounds, method=args.method, n_agents=args.n_agents,
                     maxiter=args.maxiter, rng=s)
        ours.append({"seed": s, "wall_s": r.wall_time_s, "fun": r.fun, "nfev": r.nfev})

    label = args.function if args.function != "planning" else f"planning:{args.scenario}"
    print(f"fitness {label}, dim {bounds.shape[0]}, budget {args.n_agents} x {args.maxiter}; "
          f"mealpy {theirs['mealpy']} (numpy {theirs['numpy']}), ours numpy {np.__version__}; "
          f"mealpy subprocess total {t_mealpy_total:.1f} s")
    print(f"{'seed':>4} | {'ours wall s':>11} {'ours fun':>14} {'nfev':>6} | "
          f"{'mealpy wall s':>13} {'mealpy fun':>14} {'nfev':>6}")
    for a, b in zip(ours, theirs["runs"]):
        print(f"{a['seed']:>4} | {a['wall_s']:>11.4f} {a['fun']:>14.6g} {a['nfev']:>6} | "
              f"{b['wall_s']:>13.4f} {b['fun']:>14.6g} {b['nfev']:>6}")
    med = lambda rows, k: statistics.median(r[k] for r in rows)  # noqa: E731
    ratio = med(theirs["runs"], "wall_s") / med(ours, "wall_s")
    print(f"median wall: ours ({args.method}) {med(ours, 'wall_s'):.4f} s, mealpy OriginalGWO "
          f"{med(theirs['runs'], 'wall_s'):.4f} s, ratio {ratio:.1f}x")
    print(f"median fitness: ours {med(ours, 'fun'):.6g}, mealpy {med(theirs['runs'], 'fun'):.6g}")
    faster = ratio >= 10.0
    not_worse = med(ours, "fun") <= med(theirs["runs"], "fun")
    print(f"bar (>= 10x faster and not worse in median fitness): "
          f"{'met' if faster and not_worse else 'NOT met'} "
          f"(faster: {faster}, not worse: {not_worse})")


if __name__ == "__main__":
    main()
