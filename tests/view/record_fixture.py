"""A small synthetic flight record in the layout of docs/live.md (written by hand here, as the
record writer of `fly` will): per-vehicle track CSVs, a traffic CSV, events as JSON lines and
summary.json naming the plan."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np

from gcs_planner.geo import enu_to_geodetic
from gcs_planner.plan import Plan

LAG_S = (0.0, 2.0, 0.0, 0.0, 0.0)  # vehicle i flies LAG_S[i] seconds behind the plan
SAMPLE_S = 0.1  # telemetry period [s]
FLY_S = 40.0  # the record stops here (plan clock) for every vehicle but the first, which flies to the end


def write_record(plan: Plan, result_path: Path, folder: Path) -> Path:
    folder.mkdir(parents=True)
    shutil.copy(result_path, folder / "plan_copy_for_summary.json")
    for i, sysid in enumerate(plan.vehicle_sysids):
        t_end = plan.arrival_time_s if i == 0 else FLY_S
        plan_t = np.arange(0.0, t_end + 1e-9, SAMPLE_S)
        p = plan.position_at(plan_t - LAG_S[i % len(LAG_S)])[i]
        geo = enu_to_geodetic(p, plan.origin)
        with (folder / f"uav{sysid}.csv").open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t_s", "plan_t_s", "x_m", "y_m", "z_m", "lat_deg", "lon_deg", "alt_amsl_m", "mode", "state"])
            for k in range(len(plan_t)):
                w.writerow([f"{plan_t[k] + 0.5:.3f}", f"{plan_t[k]:.3f}", *(f"{v:.3f}" for v in p[k]),
                            *(f"{v:.7f}" for v in geo[k][:2]), f"{geo[k][2]:.3f}", "OFFBOARD", "tracking"])
        if i == 2:  # a crash leaves a half-written last row
            with (folder / f"uav{sysid}.csv").open("a") as fh:
                fh.write("40.6,40.1,12")
    # traffic: one target in ENU columns, one in geodetic only
    t = np.arange(0.0, 30.0, 0.5)
    a = np.stack([1000 + 100 * t, np.full_like(t, 5000.0), np.full_like(t, 800.0)], axis=1)
    b_enu = np.stack([np.full_like(t, 6000.0), 8000 - 80 * t, np.full_like(t, 900.0)], axis=1)
    b = enu_to_geodetic(b_enu, plan.origin)
    with (folder / "traffic.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "plan_t_s", "icao_address", "callsign", "x_m", "y_m", "z_m", "lat_deg", "lon_deg",
                    "alt_amsl_m"])
        for k in range(len(t)):
            w.writerow([t[k] + 0.5, t[k], "ABC123", "TEST1", *a[k], "", "", ""])
            w.writerow([t[k] + 0.5, t[k], "DEF456", "TEST2", "", "", "", *b[k]])
    events = [
        {"t_s": 5.5, "plan_t_s": 5.0, "sysid": 2, "kind": "state", "from": "armed", "to": "tracking"},
        {"t_s": 20.5, "plan_t_s": 20.0, "sysid": 3, "kind": "failsafe", "reason": "link lost 3.0 s"},
        {"t_s": 25.5, "plan_t_s": 25.0, "kind": "replan", "reason": "new no-fly zone Z12", "nfz_added": 1},
    ]
    text = "\n".join(json.dumps(e) for e in events) + '\n{"t_s": 30.1, "kind": "fail'  # torn last line
    (folder / "events.jsonl").write_text(text)
    (folder / "summary.json").write_text(json.dumps({"result": "plan_copy_for_summary.json", "vehicles": 5,
                                                     "min_separation_m": 300.0}))
    return folder


def truth_flown(plan: Plan, i: int, t_s: float) -> np.ndarray:
    """Where the synthetic record has vehicle i at plan time ``t_s`` (None when it has stopped)."""
    t_end = plan.arrival_time_s if i == 0 else FLY_S
    if t_s > np.arange(0.0, t_end + 1e-9, SAMPLE_S)[-1] + 1e-6:  # after the last sample
        return None
    return plan.position_at(t_s - LAG_S[i % len(LAG_S)])[i]
