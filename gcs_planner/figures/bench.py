"""Bench figures (matplotlib, headless Agg), drawn from ``runs.csv`` rows and the ``runs.jsonl``
sidecar (convergence histories and waypoints per run):

* :func:`convergence_figure` — Figures 9 and 10: mean over runs of the best fitness per iteration,
  one curve per algorithm, one panel per scenario;
* :func:`params_figure` — Figure 11: NI-GWO mean fitness over N_pop x N_iter (heat map + lines);
* :func:`paths_figure` — Figures 12 and 14: top views of the paths of the best run of each
  panel (scenario or algorithm), no-fly zones drawn to scale.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gcs_planner.bench import paper  # noqa: E402
from gcs_planner.bench.experiments import EXPERIMENTS  # noqa: E402
from gcs_planner.bench.runner import row_key  # noqa: E402
from gcs_planner.bench.tables import algorithms_in, group  # noqa: E402

COLORS = {"abc": "tab:purple", "pso": "tab:orange", "gwo": "tab:blue", "mp-gwo": "tab:green",
          "ni-gwo": "tab:red"}


def _save(fig: Any, path: str | Path, dpi: int = 90) -> Path:
    from gcs_planner.figures.plan import save_figure

    return save_figure(fig, path, dpi=dpi)


def _label(experiment: str, scenario: str) -> str:
    exp = EXPERIMENTS.get(experiment)
    if exp and exp.labels and scenario in exp.scenarios:
        return exp.labels[exp.scenarios.index(scenario)]
    return scenario


def _scenarios(rows: list[dict]) -> list[str]:
    return list(dict.fromkeys(r["scenario"] for r in rows))


def mean_convergence(rows: list[dict], sidecar: dict[tuple, dict]) -> np.ndarray | None:
    """Mean over the given runs of the best-fitness history (runs of unequal length are cut to the
    shortest); None when no run has a history."""
    hist = [np.asarray(sidecar[row_key(r)]["best"], dtype=float) for r in rows
            if row_key(r) in sidecar and sidecar[row_key(r)].get("best")]
    if not hist:
        return None
    n = min(len(h) for h in hist)
    return np.mean(np.stack([h[:n] for h in hist]), axis=0)


def convergence_figure(rows: list[dict], sidecar: dict[tuple, dict], experiment: str, mode: str,
                       path: str | Path) -> Path | None:
    """Figures 9/10: one panel per scenario of ``experiment``; None if there is nothing to draw."""
    sub = [r for r in rows if r["experiment"] == experiment and r["mode"] == mode]
    scen = _scenarios(sub)
    if not scen:
        return None
    fig, axes = plt.subplots(1, len(scen), figsize=(4.2 * len(scen), 3.4), squeeze=False)
    for ax, sc in zip(axes[0], scen):
        for algo in algorithms_in(sub):
            mine = [r for r in sub if r["scenario"] == sc and r["algorithm"] == algo]
            curve = mean_convergence(mine, sidecar)
            if curve is None:
                continue
            ax.plot(np.arange(1, len(curve) + 1), curve, color=COLORS.get(algo), lw=1.5,
                    label=f"{paper.ALGO_LABELS.get(algo, algo)} ({len(mine)} runs)")
        ax.set_yscale("log")
        ax.set_title(_label(experiment, sc))
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3, which="both")
    axes[0][0].set_ylabel("mean best fitness")
    axes[0][-1].legend(fontsize=7)
    exp = EXPERIMENTS.get(experiment)
    ref = exp.paper_ref.split(", ")[-1] if exp else experiment
    fig.suptitle(f"{ref}: mean best fitness over runs ({mode})", fontsize=10, y=1.02)
    return _save(fig, path)


def params_figure(rows: list[dict], mode: str, path: str | Path, experiment: str = "params") -> Path | None:
    """Figure 11: mean NI-GWO fitness by N_pop and N_iter; None if there are no such runs."""
    stats = group([r for r in rows if r["experiment"] == experiment and r["mode"] == mode])
    if not stats:
        return None
    pops = sorted({k[4] for k in stats})
    iters = sorted({k[5] for k in stats})
    grid = np.full((len(pops), len(iters)), np.nan)
    for k, st in stats.items():
        grid[pops.index(k[4]), iters.index(k[5])] = st.fitness_mean
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10.5, 3.8), gridspec_kw={"wspace": 0.45})
    im = a1.imshow(grid, origin="lower", aspect="auto", cmap="viridis_r")
    a1.set_xticks(range(len(iters)), [str(i) for i in iters])
    a1.set_yticks(range(len(pops)), [str(p) for p in pops])
    a1.set_xlabel("N_iter")
    a1.set_ylabel("N_pop")
    lo, hi = np.nanmin(grid), np.nanmax(grid)
    for i in range(len(pops)):
        for j in range(len(iters)):
            if np.isfinite(grid[i, j]):
                dark = hi > lo and (grid[i, j] - lo) / (hi - lo) > 0.5  # viridis_r: high values are dark
                a1.text(j, i, f"{grid[i, j]:.0f}", ha="center", va="center", fontsize=7,
                        color="w" if dark else "k")
    fig.colorbar(im, ax=a1, label="mean fitness")
    for j, it in enumerate(iters):
        a2.plot(pops, grid[:, j], marker="o", label=f"N_iter = {it}")
    a2.set_xlabel("N_pop")
    a2.set_ylabel("mean fitness")
    a2.set_yscale("log")
    a2.grid(alpha=0.3, which="both")
    a2.legend(fontsize=7)
    fig.suptitle(f"Figure 11: NI-GWO parameter study ({mode})", fontsize=10, y=1.02)
    return _save(fig, path)


def _draw_top(ax: Any, scenario: Any, waypoints_m: np.ndarray, title: str) -> None:
    from matplotlib.patches import Circle

    cell = float(getattr(scenario, "cell_size_m", 1.0)) or 1.0
    for x, y, r, _h in scenario.nfz_array():
        ax.add_patch(Circle((x / cell, y / cell), r / cell, color="0.6", alpha=0.5, lw=0))
    wp = np.asarray(waypoints_m, dtype=float) / cell
    for m in range(wp.shape[0]):
        ax.plot(wp[m, :, 0], wp[m, :, 1], lw=1.0, marker=".", ms=3)
    ax.plot(wp[:, 0, 0], wp[:, 0, 1], "k^", ms=4)
    ax.plot(wp[:, -1, 0], wp[:, -1, 1], "ks", ms=4)
    b = scenario.bounds
    ax.set_xlim(b.x_min_m / cell, b.x_max_m / cell)
    ax.set_ylim(b.y_min_m / cell, b.y_max_m / cell)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x [cells]", fontsize=8)
    ax.tick_params(labelsize=7)


def paths_figure(rows: list[dict], sidecar: dict[tuple, dict], experiment: str, mode: str,
                 path: str | Path, *, by: str = "scenario") -> Path | None:
    """Figures 12 (``by="scenario"``) / 14 (``by="algorithm"``, first scenario): top views of the
    best-fitness run of each panel; None if no run has waypoints in the sidecar."""
    from gcs_planner.scenario import load_scenario

    sub = [r for r in rows if r["experiment"] == experiment and r["mode"] == mode and row_key(r) in sidecar]
    if not sub:
        return None
    if by == "algorithm":
        first = _scenarios(sub)[0]
        sub = [r for r in sub if r["scenario"] == first]
        panels = [(a, [r for r in sub if r["algorithm"] == a]) for a in algorithms_in(sub)]
    else:
        panels = [(s, [r for r in sub if r["scenario"] == s]) for s in _scenarios(sub)]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.3 * len(panels), 3.6), squeeze=False)
    for ax, (name, runs) in zip(axes[0], panels):
        best = min(runs, key=lambda r: r["fitness"])
        sc = load_scenario(best["scenario"])
        label = paper.ALGO_LABELS.get(name, name) if by == "algorithm" else _label(experiment, name)
        title = (f"{label}\nf={best['fitness']:.0f}, {best['nfz_crossings']} crossing(s), "
                 f"{best['conflicts']} conflict(s)")
        _draw_top(ax, sc, np.asarray(sidecar[row_key(best)]["waypoints_m"]), title)
    axes[0][0].set_ylabel("y [cells]", fontsize=8)
    fig.suptitle(f"{experiment}: best run per panel ({mode}); grey: no-fly zones", fontsize=10, y=1.02)
    return _save(fig, path)


def write_figures(out_dir: str | Path, rows: list[dict], sidecar: dict[tuple, dict]) -> list[Path]:
    """All figures the rows allow, as ``out_dir/figures/<name>.png``; returns the written paths."""
    fdir = Path(out_dir) / "figures"
    written: list[Path | None] = []
    for mode in dict.fromkeys(r["mode"] for r in rows):
        for exp, fig_name in (("uav-count", "fig09"), ("nfz-count", "fig10")):
            written.append(convergence_figure(rows, sidecar, exp, mode, fdir / f"{fig_name}-convergence-{exp}-{mode}.png"))
        written.append(params_figure(rows, mode, fdir / f"fig11-params-{mode}.png"))
        written.append(paths_figure(rows, sidecar, "formations", mode, fdir / f"fig12-formations-{mode}.png"))
        fig14 = fdir / f"fig14-algorithms-{mode}.png"
        written.append(paths_figure(rows, sidecar, "nfz-count", mode, fig14, by="algorithm")
                       or paths_figure(rows, sidecar, "uav-count", mode, fig14, by="algorithm"))
    return [p for p in written if p is not None]
