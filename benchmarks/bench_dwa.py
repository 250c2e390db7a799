"""Benchmark: wall time of one DWA decision (median over many), per vehicle.

    python benchmarks/bench_dwa.py [--n 300] [--obstacles 6] [--zones 7]

A multirotor-scale state with ``--obstacles`` moving obstacles near the vehicle (all relevant,
so the obstacle terms are really evaluated) and ``--zones`` no-fly zones nearby.  Prints the
median / p90 decision time.  No assertion on timings (the bar is 5 ms median).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gcs_planner.dwa import DwaConfig, Obstacles, Reference, dwa_control


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300, help="decisions to time")
    ap.add_argument("--obstacles", type=int, default=6, help="moving obstacles within reach")
    ap.add_argument("--zones", type=int, default=7, help="no-fly zones near the vehicle")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    cfg = DwaConfig()
    ref = Reference(path_m=np.array([[0, 0, 30], [120, 0, 30], [240, 60, 40], [360, 60, 40.0]]),
                    times_s=np.array([0.0, 12.0, 26.0, 38.0]))
    states = []
    for _ in range(args.n):
        t = float(rng.uniform(0, 30))
        pos = ref.at(t) + rng.normal(0, 2, 3)
        vel = rng.normal(0, 4, 3) * [1, 1, 0.2]
        ang = rng.uniform(0, 2 * np.pi, args.obstacles)
        rad = rng.uniform(10, 35, args.obstacles)
        op = pos + np.stack([rad * np.cos(ang), rad * np.sin(ang), rng.normal(0, 2, args.obstacles)], 1)
        ov = (pos - op) / rng.uniform(3, 6, args.obstacles)[:, None]  # heading roughly at the vehicle
        obs = Obstacles(pos_m=op, vel_mps=ov, radius_m=rng.uniform(1, 3, args.obstacles))
        za = rng.uniform(0, 2 * np.pi, args.zones)
        zr = rng.uniform(15, 40, args.zones)
        nfz = np.stack([pos[0] + (zr + 20) * np.cos(za), pos[1] + (zr + 20) * np.sin(za), zr,
                        np.full(args.zones, 100.0)], 1)
        states.append((t, pos, vel, obs, nfz))
    dwa_control(pos_m=states[0][1], vel_mps=states[0][2], t_s=states[0][0], ref=ref, obstacles=states[0][3],
                nfz=states[0][4], cfg=cfg)  # warm-up
    times, modes = [], {}
    for t, pos, vel, obs, nfz in states:
        t0 = time.perf_counter()
        d = dwa_control(pos_m=pos, vel_mps=vel, t_s=t, ref=ref, obstacles=obs, nfz=nfz, cfg=cfg, prev_cmd_mps=vel)
        times.append(time.perf_counter() - t0)
        modes[str(d.mode)] = modes.get(str(d.mode), 0) + 1
    ms = np.array(times) * 1e3
    print(f"DWA decision: {cfg.n_samples} samples x {cfg.n_steps} steps, {args.obstacles} obstacles, "
          f"{args.zones} zones, {args.n} decisions")
    print(f"  median {np.median(ms):.2f} ms   p90 {np.percentile(ms, 90):.2f} ms   max {ms.max():.2f} ms")
    print(f"  modes: {modes}")


if __name__ == "__main__":
    main()
