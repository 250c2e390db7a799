"""The flight picture of a flight record: ``flight.png``.

Left, from above (x east, y north in the plan's ENU frame): each vehicle's planned path dashed with
its nodes, its flown track solid (start dot, end square), the traffic tracks as received dotted
(magenta, labelled with the ICAO address) and the no-fly zones shaded (cylinders and polygon
prisms; the operating area dashed).  Right, altitude z [m]
against the plan clock [s]: planned dashed (node to node), flown solid.  Plain data in (the CLI
reads the record with :func:`gcs_planner.live.record.load_record`); saved by
:func:`gcs_planner.figures.plan.save_figure`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from gcs_planner.figures.plan import _COLORS, draw_polygon_zones_top, frame_top_view, plt, save_figure
from gcs_planner.plan import Plan


def draw_flight(plan: Plan, tracks: Mapping[int, Mapping[str, np.ndarray]],
                traffic: Mapping[str, Mapping[str, np.ndarray]], path: str | Path, *, title: str = "") -> Path:
    """Write ``path`` (PNG).  ``tracks``: sysid -> columns ``x_m``, ``y_m``, ``z_m``, ``plan_t_s`` (T,)
    [m, s]; ``traffic``: ICAO (hex) -> columns ``x_m``, ``y_m`` (K,) [m]."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1.3, 1]})
    for z in plan.nfz:
        ax.add_patch(plt.Circle((z.x_m, z.y_m), z.radius_m, color="tab:red", alpha=0.2, lw=0))
        ax.add_patch(plt.Circle((z.x_m, z.y_m), z.radius_m, fill=False, color="tab:red", lw=0.8))
    draw_polygon_zones_top(ax, plan.polygons, plan.area_m, labels=False)
    pts = [plan.waypoints_m[..., :2].reshape(-1, 2)]
    for i, sysid in enumerate(plan.vehicle_sysids):
        c = _COLORS(i % 10)
        wp = plan.waypoints_m[i]
        ax.plot(wp[:, 0], wp[:, 1], "--o", color=c, lw=1.2, ms=3, alpha=0.8)
        ax2.plot(plan.times_s, wp[:, 2], "--o", color=c, lw=1.2, ms=3, alpha=0.8)
        tr = tracks.get(sysid)
        if tr is None or not len(tr.get("x_m", ())):
            continue
        x, y, zz, t = (np.asarray(tr[k], dtype=float) for k in ("x_m", "y_m", "z_m", "plan_t_s"))
        ok = np.isfinite(x) & np.isfinite(y)
        if ok.any():
            ax.plot(x[ok], y[ok], "-", color=c, lw=1.8, label=f"sysid {sysid}")
            ax.plot(x[ok][0], y[ok][0], "o", color=c, ms=4)
            ax.plot(x[ok][-1], y[ok][-1], "s", color=c, ms=4)
            pts.append(np.stack([x[ok], y[ok]], axis=1))
        okt = ok & np.isfinite(t) & np.isfinite(zz)
        if okt.any():
            ax2.plot(t[okt], zz[okt], "-", color=c, lw=1.6, label=f"sysid {sysid}")
    for k, (icao, tr) in enumerate(sorted(traffic.items())):
        x, y = np.asarray(tr["x_m"], dtype=float), np.asarray(tr["y_m"], dtype=float)
        ok = np.isfinite(x) & np.isfinite(y)
        if not ok.any():
            continue
        ax.plot(x[ok], y[ok], ":.", color="magenta", lw=1.2, ms=3, label="traffic" if k == 0 else None)
        ax.annotate(icao, (x[ok][-1], y[ok][-1]), fontsize=7, color="magenta")
    # frame the flight (traffic may come from far away)
    p = np.vstack(pts)
    lo, hi = p.min(axis=0), p.max(axis=0)
    frame_top_view(ax, lo, hi, 0.1 * max(float(np.max(hi - lo)), 1.0))
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    ax.set_title(title or f"{plan.scenario_name}: planned (dashed) vs flown (solid)")
    ax2.set_xlabel("plan time [s]")
    ax2.set_ylabel("altitude z [m] (above the plan origin)")
    ax2.grid(alpha=0.3)
    ax2.set_title("altitude against the plan clock")
    return save_figure(fig, path)
