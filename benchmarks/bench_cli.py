"""What a user waits for: ``gcs-planner plan`` as whole processes beside the warm in-process planner.

    python benchmarks/bench_cli.py [--runs 5] [--seed 1] [--no-cold] [--jit]

In one run, alternating:

1. **warm planner**: ``plan_mission(default scenario, seed)`` in this process, after a warm-up
   plan (median of ``--runs``, measured before and between the process runs);
2. **processes, warm cache**: ``gcs-planner plan --no-plots`` and ``gcs-planner plan`` (three
   figures), each ``--runs`` times, wall time from ``subprocess`` start to exit, and the split the
   command prints on its ``runtime`` line (start-up = interpreter + imports + argument parsing,
   imports of the planner, kernels = loading the ahead-of-time kernel module, plan, writing
   result.json, figures) plus exit (wall - the command's own clock);
3. **cold cache** (unless ``--no-cold``): the same two commands once each with a fresh
   ``NUMBA_CACHE_DIR`` (the first run after install: the kernel build);
4. with ``--jit``: the same with ``GCS_KERNELS=jit`` (numba's JIT from its on-disk cache, what
   every process paid before the ahead-of-time module), warm and cold.

Prints the medians and each command's ratio to the warm planner.  Measures and prints; never
passes or fails.  Run it with ``nice -n 5`` on a shared machine and note the load it prints.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PARTS = ("start-up", "imports", "kernels", "plan", "writing", "figures")
RUNTIME = re.compile(r"^runtime\s+planner ([\d.]+) s, command ([\d.]+) s [^(]*\((.*)\)\s*$", re.M)


def _load() -> str:
    return "%.2f %.2f %.2f" % os.getloadavg()


def _exe() -> list[str]:
    script = Path(sys.executable).with_name("gcs-planner")
    return [str(script)] if script.exists() else [sys.executable, "-m", "gcs_planner"]


def run_process(args: list[str], env: dict, out: Path) -> dict[str, float]:
    """One ``gcs-planner plan`` process: {"wall", "planner", "command", <parts>..., "exit"} [s]."""
    t0 = time.perf_counter()
    res = subprocess.run([*_exe(), "plan", *args, "--out", str(out)], capture_output=True, text=True, env=env,
                         timeout=900)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        raise SystemExit(f"gcs-planner plan {' '.join(args)} failed ({res.returncode}): {res.stderr.strip()[-500:]}")
    m = RUNTIME.search(res.stdout)
    if not m:
        raise SystemExit(f"no runtime line in:\n{res.stdout}")
    row = {"wall": wall, "planner": float(m.group(1)), "command": float(m.group(2))}
    for part in m.group(3).split(","):
        name, _, value = part.strip().rpartition(" ")[0].rpartition(" ")
        row[name] = float(value)
    row["exit"] = max(0.0, wall - row["command"])
    row["compiling"] = "compiling" in res.stderr
    return row


def warm_planner(seed: int, runs: int) -> list[float]:
    from gcs_planner.planner import plan_mission
    from gcs_planner.scenario import DEFAULT_SCENARIO, load_scenario

    sc = load_scenario(DEFAULT_SCENARIO)
    plan_mission(sc, seed=seed)  # warm-up: kernels loaded, caches filled
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        plan_mission(sc, seed=seed)
        times.append(time.perf_counter() - t0)
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-cold", action="store_true", help="skip the cold-cache runs (each builds the kernels)")
    ap.add_argument("--jit", action="store_true", help="also time GCS_KERNELS=jit (numba's JIT) processes")
    a = ap.parse_args()

    print(f"# bench_cli: {a.runs} runs, seed {a.seed}, load at start {_load()}", flush=True)
    base_env = {k: v for k, v in os.environ.items() if k != "GCS_PROGRESS"}
    modes = [("aot", {})] + ([("jit", {"GCS_KERNELS": "jit"})] if a.jit else [])
    commands = {"plan --no-plots": ["--no-plots"], "plan": []}
    rows: dict[tuple[str, str, str], list[dict]] = {}
    planner: list[float] = []
    with tempfile.TemporaryDirectory(prefix="bench-cli-") as tmp:
        out = Path(tmp) / "out"
        for mode, extra in modes:
            env = dict(base_env, **extra)
            if mode == "aot":
                env.pop("GCS_KERNELS", None)
            run_process(["--no-plots", "--seed", str(a.seed)], env, out)  # warm the user cache (build if needed)
        planner += warm_planner(a.seed, a.runs)
        for i in range(a.runs):
            for mode, extra in modes:
                env = dict(base_env, **extra)
                if mode == "aot":
                    env.pop("GCS_KERNELS", None)
                for name, args in commands.items():
                    rows.setdefault((mode, "warm", name), []).append(run_process([*args, "--seed", str(a.seed)], env, out))
            planner += warm_planner(a.seed, 1)
        if not a.no_cold:
            for mode, extra in modes:
                for name, args in commands.items():
                    cache = Path(tmp) / f"cache-{mode}-{len(args)}"
                    env = dict(base_env, **extra, NUMBA_CACHE_DIR=str(cache))
                    if mode == "aot":
                        env.pop("GCS_KERNELS", None)
                    rows[(mode, "cold", name)] = [run_process([*args, "--seed", str(a.seed)], env, out)]
        planner += warm_planner(a.seed, a.runs)
    p = statistics.median(planner)
    print(f"# load at end {_load()}")
    print(f"\nwarm in-process planner (plan_mission, default scenario, seed {a.seed}): median {p:.3f} s "
          f"of {len(planner)} (min {min(planner):.3f}, max {max(planner):.3f})\n")
    head = ["kernels", "cache", "command", "runs", "wall s", "x planner", *PARTS, "exit"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for (mode, cache, name), rs in rows.items():
        med = {k: statistics.median(r.get(k, 0.0) for r in rs) for k in ("wall", *PARTS, "exit")}
        cells = [mode, cache + (" (compiles)" if any(r["compiling"] for r in rs) else ""), f"`{name}`", str(len(rs)),
                 f"{med['wall']:.2f}", f"**{med['wall'] / p:.1f}x**" if cache == "warm" else f"{med['wall'] / p:.1f}x",
                 *[f"{med[k]:.3f}" if any(k in r for r in rs) else "" for k in PARTS], f"{med['exit']:.3f}"]
        print("| " + " | ".join(cells) + " |")
    print("\n(split columns: medians of what `gcs-planner plan` prints on its runtime line; exit = wall - command)")


if __name__ == "__main__":
    main()
