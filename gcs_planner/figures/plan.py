"""Every matplotlib figure of gcs-planner (the only module that imports matplotlib; Agg backend).

A module of independent functions: each takes plain data (a :class:`~gcs_planner.plan.Plan`, a
terrain, arrays), draws one figure, saves it atomically to ``path`` and returns the path.  Other
parts of the project add their figures here as further functions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gcs_planner.plan import Plan  # noqa: E402

_COLORS = plt.get_cmap("tab10")


def save_figure(fig: Any, path: str | Path, *, dpi: int = 110, **savefig_kw: Any) -> Path:
    """Render ``fig`` as PNG and write it atomically (:func:`gcs_planner.plan_file.atomic_write_bytes`),
    then close it.  Every figure module of gcs-planner saves through here."""
    import io

    from gcs_planner.plan_file import atomic_write_bytes

    savefig_kw.setdefault("bbox_inches", "tight")
    # zlib level 1: the default 6 was 0.28 s of a 6.5 s profile of the plan's three figures;
    # files 4-9 % larger
    savefig_kw.setdefault("pil_kwargs", {"compress_level": 1})
    try:
        buf = io.BytesIO()
        fig.savefig(buf, dpi=dpi, format="png", **savefig_kw)
        return atomic_write_bytes(path, buf.getvalue())
    finally:
        plt.close(fig)


_save = save_figure


def frame_top_view(ax: Any, lo: np.ndarray, hi: np.ndarray, pad_m: float) -> None:
    """A top view's frame: east/north limits ``lo``..``hi`` (2+,) [m] padded by ``pad_m``, equal
    aspect, axis labels, a light grid."""
    ax.set_xlim(lo[0] - pad_m, hi[0] + pad_m)
    ax.set_ylim(lo[1] - pad_m, hi[1] + pad_m)
    ax.set_aspect("equal")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.grid(alpha=0.3)


def draw_polygon_zones_top(ax: Any, polygons: Any, area_m: Any = (), *, labels: bool = True) -> None:
    """Polygon prisms (:class:`~gcs_planner.plan.PolygonZoneM`, filled, their holes open) and an
    operating area ring (dashed outline) on a top view ``ax``; each prism labelled with its name
    (or ``P<k>``) and its floor / ceiling."""
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MplPath

    for k, z in enumerate(polygons):
        verts, codes = [], []
        for ring in z.rings():
            r = np.asarray(ring, dtype=float)
            verts += [*r, r[0]]
            codes += [MplPath.MOVETO] + [MplPath.LINETO] * (len(r) - 1) + [MplPath.CLOSEPOLY]
        path = MplPath(np.asarray(verts), codes)
        ax.add_patch(PathPatch(path, facecolor="tab:red", alpha=0.25, lw=0))
        ax.add_patch(PathPatch(path, fill=False, edgecolor="tab:red", lw=1))
        if labels:
            c = np.asarray(z.outer_m, dtype=float).mean(axis=0)
            fl = "ground" if z.floor_m is None else f"{z.floor_m:.0f}"
            ax.text(c[0], c[1], f"{z.name or f'P{k}'}\n{fl}-{z.ceiling_m:.0f} m", ha="center", va="center",
                    fontsize=6, color="darkred")
    if len(area_m):
        a = np.asarray(tuple(area_m) + tuple(area_m[:1]), dtype=float)
        ax.plot(a[:, 0], a[:, 1], "--", color="tab:green", lw=1.3, label="operating area")


def _draw_polygon_zones_3d(ax: Any, plan: Plan, zmin: float) -> None:
    """Walls of every prism ring (holes too) from its floor (or ``zmin``) to its ceiling, its
    top outlined; the operating area as a dashed loop at ``zmin``."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    for z in plan.polygons:
        lo = zmin if z.floor_m is None else z.floor_m
        quads = []
        for ring in z.rings():
            r = np.asarray(ring, dtype=float)
            q = np.roll(r, -1, axis=0)
            quads += [[(a[0], a[1], lo), (b[0], b[1], lo), (b[0], b[1], z.ceiling_m), (a[0], a[1], z.ceiling_m)]
                      for a, b in zip(r, q)]
            loop = np.vstack([r, r[:1]])
            ax.plot(loop[:, 0], loop[:, 1], np.full(len(loop), z.ceiling_m), color="tab:red", lw=0.8)
            if z.floor_m is not None:
                ax.plot(loop[:, 0], loop[:, 1], np.full(len(loop), lo), color="tab:red", lw=0.6, ls=":")
        ax.add_collection3d(Poly3DCollection(quads, facecolor="tab:red", alpha=0.15, edgecolor="none"))
    if plan.area_m:
        a = np.asarray(plan.area_m + plan.area_m[:1], dtype=float)
        ax.plot(a[:, 0], a[:, 1], np.full(len(a), zmin), "--", color="tab:green", lw=1.2)
_SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")


def _power_of_ten(v: float, _pos: Any = None) -> str:
    e = int(round(np.log10(v))) if v > 0 else 0
    return f"10{str(e).translate(_SUPERSCRIPT)}" if v > 0 and abs(v / 10.0 ** e - 1.0) < 1e-9 else f"{v:g}"


def _plain_log_axis(ax: Any) -> None:
    """A log-scale y axis with the default ticks labelled in plain text ("10\u00b3" in Unicode
    superscripts, "2000") instead of mathtext: parsing mathtext was a quarter of the convergence
    figure's time."""
    from matplotlib.ticker import FuncFormatter, LogFormatter

    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(FuncFormatter(_power_of_ten))
    ax.yaxis.set_minor_formatter(LogFormatter(labelOnlyBase=False))


def _terrain_grid(terrain: Any, extent: tuple[float, float, float, float], n: int = 80):
    x0, x1, y0, y1 = extent
    gx, gy = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n))
    if terrain is None:
        return gx, gy, np.zeros_like(gx)
    return gx, gy, np.asarray(terrain.height_m(gx, gy), dtype=float).reshape(gx.shape)


def _extent(plan: Plan, bounds: Any = None) -> tuple[float, float, float, float]:
    if bounds is not None:
        return (float(bounds.x_min_m), float(bounds.x_max_m), float(bounds.y_min_m), float(bounds.y_max_m))
    wp = plan.waypoints_m
    pts = [wp[..., :2].reshape(-1, 2)]
    for z in plan.nfz:
        pts.append(np.array([[z.x_m - z.radius_m, z.y_m - z.radius_m], [z.x_m + z.radius_m, z.y_m + z.radius_m]]))
    pts += [np.asarray(z.outer_m, dtype=float) for z in plan.polygons]
    if plan.area_m:
        pts.append(np.asarray(plan.area_m, dtype=float))
    p = np.vstack(pts)
    pad = 0.05 * float(np.ptp(p, axis=0).max() or 1.0)
    return (p[:, 0].min() - pad, p[:, 0].max() + pad, p[:, 1].min() - pad, p[:, 1].max() + pad)


def plot_paths_3d(plan: Plan, path: str | Path, *, terrain: Any = None, bounds: Any = None,
                  title: str | None = None) -> Path:
    """3-D view: each UAV's path, the no-fly-zone cylinders and polygon prisms (holes as inner
    walls, a floor drawn dotted), the operating area and the terrain surface."""
    ext = _extent(plan, bounds)
    fig = plt.figure(figsize=(8, 6.5))
    ax = fig.add_subplot(111, projection="3d")
    gx, gy, gz = _terrain_grid(terrain, ext, 31)  # 30 x 30 quads: what the 60-point grid drew (rcount 50)
    ax.plot_surface(gx, gy, gz, cmap="terrain", alpha=0.55, linewidth=0, antialiased=False)
    th = np.linspace(0, 2 * np.pi, 40)
    zmin = float(gz.min())
    for z in plan.nfz:
        hh = np.array([zmin, z.height_m])
        T, H = np.meshgrid(th, hh)
        ax.plot_surface(z.x_m + z.radius_m * np.cos(T), z.y_m + z.radius_m * np.sin(T), H,
                        color="tab:red", alpha=0.18, linewidth=0)
    _draw_polygon_zones_3d(ax, plan, zmin)
    for i, wp in enumerate(plan.waypoints_m):
        c = _COLORS(i % 10)
        ax.plot(wp[:, 0], wp[:, 1], wp[:, 2], "-o", color=c, ms=2.5, lw=1.6, label=f"UAV {i + 1}")
        ax.scatter(*wp[0], color=c, marker="^", s=30)
        ax.scatter(*wp[-1], color=c, marker="*", s=50)
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_zlabel("up [m]")
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title(title or f"{plan.scenario_name}: {plan.algorithm} paths")
    fig.subplots_adjust(left=0.0, right=0.97, bottom=0.03, top=0.95)
    return _save(fig, path, bbox_inches=None)  # fixed margins: "tight" draws the figure twice


def plot_top_view(plan: Plan, path: str | Path, *, terrain: Any = None, bounds: Any = None,
                  title: str | None = None) -> Path:
    """Top view: terrain contours, no-fly zones (cylinders, polygon prisms with their holes and
    heights), the operating area, paths with their nodes, start and goal slots."""
    ext = _extent(plan, bounds)
    fig, ax = plt.subplots(figsize=(7.5, 7))
    gx, gy, gz = _terrain_grid(terrain, ext, 80)  # 80 x 80 samples: the contours of 120 x 120 at this size
    if np.ptp(gz) > 0:
        cs = ax.contourf(gx, gy, gz, levels=14, cmap="terrain", alpha=0.6)
        ax.contour(gx, gy, gz, levels=14, colors="k", linewidths=0.3, alpha=0.4)
        fig.colorbar(cs, ax=ax, shrink=0.75, label="terrain height [m]")
    for k, z in enumerate(plan.nfz):
        ax.add_patch(plt.Circle((z.x_m, z.y_m), z.radius_m, color="tab:red", alpha=0.25))
        ax.add_patch(plt.Circle((z.x_m, z.y_m), z.radius_m, fill=False, color="tab:red", lw=1))
        ax.text(z.x_m, z.y_m, str(k), ha="center", va="center", fontsize=7, color="darkred")
    draw_polygon_zones_top(ax, plan.polygons, plan.area_m)
    for i, wp in enumerate(plan.waypoints_m):
        c = _COLORS(i % 10)
        ax.plot(wp[:, 0], wp[:, 1], "-o", color=c, ms=2.5, lw=1.5, label=f"UAV {i + 1}")
        ax.plot(wp[0, 0], wp[0, 1], "^", color=c, ms=8, mec="k")
        ax.plot(wp[-1, 0], wp[-1, 1], "*", color=c, ms=11, mec="k")
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_aspect("equal")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.legend(loc="lower right", fontsize=7)
    m = plan.metrics or {}
    ax.set_title(title or (f"{plan.scenario_name}: crossings {m.get('nfz_crossings', '?')}, "
                           f"conflicts {m.get('conflicts', '?')}"))
    fig.subplots_adjust(left=0.11, right=0.97, bottom=0.07, top=0.95)
    return _save(fig, path, bbox_inches=None)  # fixed margins: "tight" draws the figure twice


def plot_convergence(histories: dict[str, np.ndarray], path: str | Path, *, title: str = "Convergence",
                     mean_histories: dict[str, np.ndarray] | None = None, log: bool = True) -> Path:
    """Best-so-far fitness per iteration of one or more runs ({label: (nit,)}), optionally with
    the population mean dashed."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for k, (label, h) in enumerate(histories.items()):
        h = np.asarray(h, dtype=float)
        ax.plot(np.arange(1, h.size + 1), h, color=_COLORS(k % 10), lw=1.8, label=f"{label} best")
        if mean_histories and label in mean_histories:
            mh = np.asarray(mean_histories[label], dtype=float)
            ax.plot(np.arange(1, mh.size + 1), mh, "--", color=_COLORS(k % 10), lw=1, label=f"{label} mean")
    if log:
        vals = np.concatenate([np.asarray(h, float) for h in histories.values()] or [np.ones(1)])
        if np.all(vals[np.isfinite(vals)] > 0):
            _plain_log_axis(ax)
    ax.set_xlabel("iteration")
    ax.set_ylabel("fitness (eq. 18)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return _save(fig, path)


def plot_plan_convergence(plan: Plan, path: str | Path) -> Path:
    """The convergence figure of one plan: best and population mean per iteration (log scale),
    and the best alone on a linear scale (where the late, small improvements show)."""
    label = plan.algorithm or "run"
    best = np.asarray(plan.convergence_best, dtype=float)
    mean = np.asarray(plan.convergence_mean, dtype=float)
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4.2))
    it = np.arange(1, best.size + 1)
    ax0.plot(it, best, color=_COLORS(0), lw=1.8, label=f"{label} best")
    if mean.size == best.size:
        ax0.plot(it, mean, "--", color=_COLORS(0), lw=1, label=f"{label} population mean")
    vals = np.concatenate([best, mean])
    if vals.size and np.all(vals[np.isfinite(vals)] > 0):
        _plain_log_axis(ax0)
    ax1.plot(it, best, color=_COLORS(1), lw=1.8, label=f"{label} best")
    if np.isfinite(plan.fitness):
        ax1.axhline(plan.fitness, color="k", lw=0.8, ls=":", label=f"final (after stages) {plan.fitness:.2f}")
    for ax in (ax0, ax1):
        ax.set_xlabel("iteration")
        ax.set_ylabel("fitness (eq. 18)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{plan.scenario_name}: {label} convergence ({plan.n_agents} x {plan.n_iter}, {plan.nfev} rows)")
    fig.subplots_adjust(left=0.07, right=0.985, bottom=0.12, top=0.88, wspace=0.2)
    return _save(fig, path, bbox_inches=None)  # fixed margins: "tight" draws the figure twice
