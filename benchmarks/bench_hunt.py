"""The GWO hunting step: numpy reference (``leader_candidates`` + tensordot) against the fused
numba kernel (``optimize.hunt``), at the paper's 245 wolves x 100 variables.

    python benchmarks/bench_hunt.py [--n 242] [--dim 100] [--repeats 200]

Measures and prints (median per step, and the ratio within this run); never passes or fails.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from gcs_planner.optimize.gwo import leader_candidates
from gcs_planner.optimize.hunt import hunt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=242, help="wolves moved (NI-GWO: n_agents - 3)")
    ap.add_argument("--dim", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=200)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (args.n, args.dim))
    L = rng.uniform(-1, 1, (3, args.dim))
    w = np.array([0.5, 0.3, 0.2])
    cases = {
        "numpy reference": lambda: np.tensordot(w, leader_candidates(X, L, 1.3, rng), axes=1),
        "fused numba": lambda: hunt(X, L, w, 1.3, rng),
    }
    for f in cases.values():
        f()  # JIT / warm-up
    med = {}
    for name, f in cases.items():
        ts = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            f()
            ts.append(time.perf_counter() - t0)
        med[name] = statistics.median(ts)
    print(f"hunting step, {args.n} x {args.dim}, median of {args.repeats}; load {os.getloadavg()[0]:.2f}")
    for name, t in med.items():
        print(f"  {name:<16} {t * 1e3:8.3f} ms")
    print(f"  ratio            {med['numpy reference'] / med['fused numba']:8.1f}x")


if __name__ == "__main__":
    main()
