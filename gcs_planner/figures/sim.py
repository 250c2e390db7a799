"""The simulation picture: planned paths dashed, flown paths solid, obstacle tracks, no-fly zones.

Only the CLI calls this; matplotlib is imported lazily with the headless Agg backend, so the
planning core never imports it.  The PNG is written atomically (temp file + rename).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from gcs_planner.plan import NoFlyZoneM, PolygonZoneM
    from gcs_planner.dwa.simulate import SimResult


def draw_simulation(
    result: "SimResult", path: str | Path, *, nfz: Sequence["NoFlyZoneM | PolygonZoneM"] = (), title: str = "",
    dpi: int = 130,
) -> Path:
    """Write ``path`` (PNG): left, top view (x east, y north) with the planned paths dashed, the
    flown paths solid, obstacle tracks dotted (a dot where each obstacle came closest to a vehicle)
    and no-fly zones shaded (``nfz``: cylinders and polygon prisms); right, the clearance to obstacles and the separation between vehicles
    over time, with the collision / safety-distance lines."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from gcs_planner.figures.plan import draw_polygon_zones_top
    from gcs_planner.plan import split_zones

    path = Path(path)
    nfz, polygons = split_zones(nfz)
    m = result.metrics
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1.35, 1]})
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for z in nfz:
        ax.add_patch(Circle((z.x_m, z.y_m), z.radius_m, color="tab:red", alpha=0.18, lw=0))
        ax.add_patch(Circle((z.x_m, z.y_m), z.radius_m, fill=False, color="tab:red", lw=0.8))
    draw_polygon_zones_top(ax, polygons, labels=False)
    for i in range(result.pos_m.shape[0]):
        c = colors[i % len(colors)]
        ax.plot(result.planned_m[i, :, 0], result.planned_m[i, :, 1], "--", color=c, lw=1.2, alpha=0.8)
        ax.plot(result.pos_m[i, :, 0], result.pos_m[i, :, 1], "-", color=c, lw=1.8, label=f"vehicle {i + 1}")
        ax.plot(*result.pos_m[i, 0, :2], "o", color=c, ms=4)
        ax.plot(*result.pos_m[i, -1, :2], "s", color=c, ms=4)
    k_n = result.obstacle_pos_m.shape[1]
    if k_n:
        o = result.obstacle_pos_m  # (T, K, 3)
        d = np.linalg.norm(result.pos_m.transpose(1, 0, 2)[:, :, None] - o[:, None], axis=3)  # (T, M, K)
        t_close = d.min(axis=1).argmin(axis=0)  # (K,) step of closest approach
        for k in range(k_n):
            ax.plot(o[:, k, 0], o[:, k, 1], ":", color="magenta", lw=1.2, label="obstacle" if k == 0 else None)
            ax.add_patch(Circle(tuple(o[t_close[k], k, :2]), result.obstacle_radius_m[k], color="magenta", alpha=0.35))
        clear = d - m.get("vehicle_radius_m", 0.0) - result.obstacle_radius_m[None, None, :]
        ax2.plot(result.times_s, clear.min(axis=(1, 2)), color="magenta", label="clearance to obstacles")
    # frame the flight, not the whole (possibly far-reaching) obstacle lines
    pts = np.concatenate([result.pos_m.reshape(-1, 3), result.planned_m.reshape(-1, 3)])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = max(hi[0] - lo[0], hi[1] - lo[1], 1.0)
    for z in nfz:  # and the zones near it
        if (lo[0] - 0.3 * span < z.x_m < hi[0] + 0.3 * span) and (lo[1] - 0.3 * span < z.y_m < hi[1] + 0.3 * span):
            lo[:2] = np.minimum(lo[:2], [z.x_m - z.radius_m, z.y_m - z.radius_m])
            hi[:2] = np.maximum(hi[:2], [z.x_m + z.radius_m, z.y_m + z.radius_m])
    for z in polygons:
        r = np.asarray(z.outer_m, dtype=float)
        c = r.mean(axis=0)
        if (lo[0] - 0.3 * span < c[0] < hi[0] + 0.3 * span) and (lo[1] - 0.3 * span < c[1] < hi[1] + 0.3 * span):
            lo[:2] = np.minimum(lo[:2], r.min(axis=0))
            hi[:2] = np.maximum(hi[:2], r.max(axis=0))
    from gcs_planner.figures.plan import frame_top_view

    frame_top_view(ax, lo, hi, 0.08 * max(hi[0] - lo[0], hi[1] - lo[1], 1.0))
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or "planned (dashed) vs flown (solid)")
    m_n = result.pos_m.shape[0]
    if m_n > 1:
        iu, ju = np.triu_indices(m_n, 1)
        sep = np.linalg.norm(result.pos_m[iu] - result.pos_m[ju], axis=2).min(axis=0)
        ax2.plot(result.times_s, sep, color="tab:blue", label="min separation between vehicles")
        if m.get("safety_distance_m"):
            ax2.axhline(m["safety_distance_m"], color="tab:blue", ls="--", lw=0.8, label="safety distance")
    ax2.axhline(0.0, color="k", lw=0.8)
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("distance [m]")
    ax2.set_yscale("symlog", linthresh=1.0)
    y_lo = min(0.0, float(np.min(clear)) if k_n else 0.0)
    ax2.set_ylim(bottom=y_lo - 0.5 if y_lo < 0 else -0.2)
    ax2.grid(alpha=0.3)
    ax2.legend(loc="best", fontsize=8)
    ax2.set_title(f"collisions: obstacle {m.get('collisions_obstacle', 0)}, vehicle {m.get('collisions_vehicle', 0)}; "
                  f"NFZ entries {m.get('nfz_entries', 0)}", fontsize=10)
    fig.tight_layout()
    from gcs_planner.figures.plan import save_figure

    return save_figure(fig, path, dpi=dpi, bbox_inches=None)
