"""The default plan's time, two source trees side by side in one run (old commit vs new).

    git worktree add /tmp/old-planner <old commit>
    python benchmarks/side_by_side.py /tmp/old-planner . [--seeds 5] [--rounds 3]

Each round runs one fresh interpreter per tree (alternating, so both see the same machine load)
that plans every embedded ``paper-*`` scenario with the default planner for seeds 0..S-1 after a
warm-up plan, and prints the per-scenario median wall time and feasible count.  The ratio
new / old is the figure to read: absolute times on a shared machine are noisy.  "same plans"
says whether every seed's plan fitness is identical (bit for bit) in the two trees.

Measures and prints; never passes or fails.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

CHILD = r"""
import json, statistics, sys, time
from gcs_planner.model import build_problem
from gcs_planner.planner import plan_mission
from gcs_planner.scenario import list_scenarios, load_scenario
out = {}
for name in [n for n, _ in list_scenarios() if n.startswith("paper-")]:
    sc = load_scenario(name)
    pb = build_problem(sc)
    plan_mission(sc, seed=99, problem=pb)
    ts, feas, fits = [], 0, []
    for seed in range(int(sys.argv[1])):
        t0 = time.perf_counter()
        p = plan_mission(sc, seed=seed, problem=pb)
        ts.append(time.perf_counter() - t0)
        feas += p.metrics["feasible"]
        fits.append(p.fitness)
    out[name] = [statistics.median(ts), feas, fits]
print(json.dumps(out))
"""


def run(tree: str, seeds: int) -> dict:
    env = dict(os.environ, PYTHONPATH=os.path.abspath(tree))
    res = subprocess.run([sys.executable, "-c", CHILD, str(seeds)], capture_output=True, text=True,
                         env=env, timeout=3600, check=True, cwd=os.path.abspath(tree))
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    print(f"# old {args.old} vs new {args.new}: {args.rounds} rounds x seeds 0..{args.seeds - 1}; "
          f"load {os.getloadavg()[0]:.2f}")
    runs: dict[str, list[dict]] = {"old": [], "new": []}
    for _ in range(args.rounds):
        for which in ("old", "new"):
            runs[which].append(run(getattr(args, which), args.seeds))
    print(f"{'scenario':28s} {'old s':>7s} {'new s':>7s} {'new/old':>8s} {'feasible old':>12s} {'new':>5s} "
          f"{'same plans':>10s}")
    ratios = []
    for name in runs["old"][0]:
        o = statistics.median(r[name][0] for r in runs["old"])
        n = statistics.median(r[name][0] for r in runs["new"])
        fo = sum(r[name][1] for r in runs["old"])
        fn = sum(r[name][1] for r in runs["new"])
        ratios.append(n / o)
        tot = args.rounds * args.seeds
        same = all(r_o[name][2] == r_n[name][2] for r_o, r_n in zip(runs["old"], runs["new"]))
        print(f"{name:28s} {o:7.3f} {n:7.3f} {n / o:8.3f} {fo:>8d}/{tot:<3d} {fn:>3d}/{tot} "
              f"{'yes' if same else 'NO':>10s}")
    print(f"median ratio new/old {statistics.median(ratios):.3f}; load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
