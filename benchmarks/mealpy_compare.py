"""Our NI-GWO against mealpy 3.0.3's OriginalGWO on the same fitness at the same evaluations.

The issue's bar: our NI-GWO at least 10 times faster and not worse in median fitness.  mealpy
pins ``numpy<=1.26``, so it runs in its own virtual environment ``benchmarks/.venv-mealpy``
(created on first use: mealpy==3.0.3, numpy<=1.26, numba, scipy, and this project with
``--no-deps``), in a subprocess; ours runs in this process.  Informational, never pass/fail.

    python benchmarks/mealpy_compare.py                       # planning fitness, default scenario
    python benchmarks/mealpy_compare.py --seeds 20
    python benchmarks/mealpy_compare.py --function sphere --dim 40   # plain rows only
    python benchmarks/mealpy_compare.py --setup-only          # only create the venv

Side by side, per seed, on the planning fitness (``Problem.fun``, the same function object both
sides, built outside the timing):

* **plain**: our NI-GWO from a uniform population, 245 x 60 = 14,700 rows, against mealpy
  OriginalGWO with ``epoch = 59`` (it evaluates its initial population plus ``epoch``
  generations: also 14,700 calls, counted by a wrapper and printed).
* **planner**: ``plan_mission`` as ``gcs-planner plan`` runs it (NI-GWO with the staged mode's
  detour-seeded initialisation and polish, 15,191 rows; its wall time includes the construction
  and the polish), against mealpy OriginalGWO given at least as many calls (``epoch = 62``,
  15,435), started (a) as a mealpy user would, uniformly, and (b) from the same seeded rows as
  our planner's (stage 1, with the rest uniform; the construction's time is not counted on
  mealpy's side).  (b) says how much of the gap is the initialisation and how much the search.

The bar is judged on the planner row against (a): what a user gets from ``gcs-planner plan`` against
what the same user would get by handing our fitness to mealpy.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import tempfile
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


def med(rows: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in rows)


def seeded_start(problem, seed: int, n_agents: int) -> np.ndarray:
    """The planner's stage-1 rows for ``seed`` (the same Generator derivation as
    ``plan_mission``), topped up with uniform rows to a full ``(n_agents, dim)`` population."""
    from gcs_planner.planner import seeded_rows

    rng_init = np.random.default_rng(seed).spawn(3)[0]
    rows, _ = seeded_rows(problem, n_agents, rng_init)
    b = problem.bounds
    fill = np.random.default_rng([seed, 1]).uniform(b[:, 0], b[:, 1], (n_agents - len(rows), b.shape[0]))
    return np.vstack([rows, fill])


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
    planning = args.function == "planning"
    spec = {"function": args.function, "scenario": args.scenario, "dim": args.dim,
            "seeds": seeds, "pop_size": args.n_agents, "bench_dir": str(HERE / "mealpy")}
    fun, bounds = make_fitness(spec)
    fun(np.tile(bounds.mean(axis=1), (2, 1)))  # warm-up (numba JIT) outside the timing
    minimize(fun, bounds, method=args.method, n_agents=8, maxiter=2, rng=0)  # and the optimizer's

    # Seed by seed, ours then mealpy's (a worker subprocess per seed), so that both sides of one
    # seed are timed within seconds of each other: this machine's load drifts over minutes.
    ours: dict[str, list[dict]] = {"plain": [], "planner": []}
    theirs: dict = {"cases": {}}
    tmp = tempfile.TemporaryDirectory()
    if planning:
        from gcs_planner.planner import plan_mission
        from gcs_planner.scenario import load_scenario

        problem = fun.__self__  # the Problem behind the bound method
        scenario = load_scenario(args.scenario)
        plan_mission(scenario, algorithm=args.method, seed=10**6, problem=problem)  # warm-up
    t_mealpy_total = 0.0
    for s in seeds:
        r = minimize(fun, bounds, method=args.method, n_agents=args.n_agents,
                     maxiter=args.maxiter, rng=s)
        ours["plain"].append({"seed": s, "wall_s": r.wall_time_s, "fun": r.fun, "nfev": r.nfev})
        cases = [{"name": "plain", "epoch": args.maxiter - 1, "init": None}]
        if planning:
            plan = plan_mission(scenario, algorithm=args.method, n_agents=args.n_agents,
                                n_iter=args.maxiter, seed=s, problem=problem)
            ours["planner"].append({"seed": s, "wall_s": plan.runtime_s, "fun": plan.fitness,
                                    "nfev": plan.nfev, "feasible": bool(plan.success)})
            path = Path(tmp.name) / f"start{s}.npy"
            np.save(path, seeded_start(problem, s, args.n_agents))
            epoch = math.ceil(plan.nfev / args.n_agents) - 1  # mealpy: n_agents * (epoch + 1) >= nfev
            cases += [{"name": "planner-budget", "epoch": epoch, "init": None},
                      {"name": "planner-budget-seeded", "epoch": epoch, "init": {str(s): str(path)}}]
        t0 = time.perf_counter()
        out = subprocess.run([str(py), str(HERE / "mealpy" / "run_mealpy.py"),
                              json.dumps({**spec, "seeds": [s], "cases": cases})],
                             capture_output=True, text=True, check=False)
        t_mealpy_total += time.perf_counter() - t0
        if out.returncode != 0:
            sys.exit(f"mealpy worker failed (seed {s}):\n{out.stderr[-4000:]}")
        got = json.loads(out.stdout.strip().splitlines()[-1])
        theirs["mealpy"], theirs["numpy"] = got["mealpy"], got["numpy"]
        for name, runs in got["cases"].items():
            theirs["cases"].setdefault(name, []).extend(runs)
        print(f"seed {s} done", file=sys.stderr, flush=True)
    tmp.cleanup()

    label = args.function if not planning else f"planning:{args.scenario}"
    print(f"fitness {label}, dim {bounds.shape[0]}, budget {args.n_agents} x {args.maxiter}; "
          f"mealpy {theirs['mealpy']} (numpy {theirs['numpy']}), ours numpy {np.__version__}; "
          f"mealpy subprocesses total {t_mealpy_total:.1f} s (one per seed, interleaved with ours)")
    rows = [("plain", ours["plain"], "plain", f"ours {args.method} (uniform start)",
             "mealpy OriginalGWO (uniform start)")]
    if planning:
        rows += [("planner", ours["planner"], "planner-budget", "ours plan_mission (staged)",
                  "mealpy OriginalGWO (uniform start)"),
                 ("planner", ours["planner"], "planner-budget-seeded", "ours plan_mission (staged)",
                  "mealpy OriginalGWO (our seeded start)")]
    verdicts = {}
    for key, mine, case, my_label, their_label in rows:
        them = theirs["cases"][case]
        print(f"\n{my_label}  vs  {their_label}")
        print(f"{'seed':>4} | {'ours wall s':>11} {'ours fun':>12} {'nfev':>6} | "
              f"{'mealpy wall s':>13} {'mealpy fun':>12} {'nfev':>6}")
        for a, b in zip(mine, them):
            print(f"{a['seed']:>4} | {a['wall_s']:>11.4f} {a['fun']:>12.6g} {a['nfev']:>6} | "
                  f"{b['wall_s']:>13.4f} {b['fun']:>12.6g} {b['nfev']:>6}")
        ratio = med(them, "wall_s") / med(mine, "wall_s")
        not_worse = med(mine, "fun") <= med(them, "fun")
        print(f"median wall: ours {med(mine, 'wall_s'):.4f} s, mealpy {med(them, 'wall_s'):.4f} s, "
              f"ratio {ratio:.1f}x; median fitness: ours {med(mine, 'fun'):.6g}, "
              f"mealpy {med(them, 'fun'):.6g} ({'not worse' if not_worse else 'WORSE'})")
        if "feasible" in mine[0]:
            print(f"ours feasible (0 crossings, 0 conflicts): {sum(r['feasible'] for r in mine)}"
                  f"/{len(mine)}")
        verdicts[case] = (ratio >= 10.0, not_worse)
    judged = "planner-budget" if planning else "plain"
    faster, not_worse = verdicts[judged]
    print(f"\nbar (>= 10x faster and not worse in median fitness), judged on the "
          f"{'planner' if planning else 'plain'} row against mealpy's uniform start: "
          f"{'met' if faster and not_worse else 'NOT met'} (faster: {faster}, not worse: {not_worse})")


if __name__ == "__main__":
    main()
