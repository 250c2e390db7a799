"""``gcs-planner plan``: plan a scenario, write result.json and the figures, print a summary.

The command only parses, calls :func:`gcs_planner.planner.plan_mission`, renders and maps errors.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import numpy as np
import typer

from gcs_planner.cli import common
from gcs_planner.cli.common import progress_enabled, user_errors


def _summary(plan, files: list[Path], command: tuple[float, str], split: dict[str, float], cell: float) -> list[str]:
    m = plan.metrics
    c = plan.costs
    lines = [
        f"scenario   {plan.scenario_name}: {plan.n_vehicles} UAVs, {plan.waypoints_m.shape[1] - 2} inner nodes, "
        f"t_s {m.get('t_s', float('nan')):.2f} s, arrival {m['arrival_time_s']:.1f} s",
        f"algorithm  {plan.algorithm} {plan.n_agents} x {plan.n_iter}, seed {plan.seed}, "
        f"{plan.nfev} evaluations, staged={plan.algorithm_params.get('stages', {}).get('polish')}",
        f"fitness    {plan.fitness:.3f}  (length {c['length']:.1f}, threat {c['threat']:.2f}, "
        f"chara {c['chara']:.2f} [yaw {c['yaw']:.2f}, pitch {c['pitch']:.2f}, height {c['height']:.1f}], "
        f"coord {c['coord']:.1f})",
        f"safety     no-fly-zone crossings {m['nfz_crossings']}"
        + (f" ({m.get('polygon_crossings', 0)} of polygons)" if plan.polygons else "")
        + (f", operating-area exits {m.get('area_exits', 0)}" if plan.area_m else "")
        + f", conflicts {m['conflicts']} "
        f"(min separation {m['min_separation_m']:.1f} m / {plan.safety_distance_m:g} m), "
        f"terrain-clearance violations {m['terrain_violations']}",
        _repair_line(m.get("repair")),
        f"length     mean {m['path_length_mean_m']:.1f} m ({m['path_length_mean_m'] / cell:.1f} cells) per UAV, "
        f"total {m['path_length_total_m']:.1f} m",
        f"runtime    planner {plan.runtime_s:.3f} s, command {command[0]:.2f} s {command[1]} ("
        + ", ".join(f"{k} {v:.3f} s" for k, v in split.items()) + ")",
        f"result     {'OK: ' if plan.success else 'NOT FEASIBLE: '}{plan.message}",
    ]
    lines += [f"wrote      {f}" for f in files]
    return [ln for ln in lines if ln]


def _repair_line(rec: dict | None) -> str:
    """The repair stage's line (docs/model.md): not needed, or what it cost and what it left."""
    if not rec:
        return ""  # plain mode, or a result.json from before the repair stage
    if not rec.get("needed"):
        return f"repair     not needed (budget {rec.get('budget_rows', 0)} evaluations)"
    end = "feasible" if rec.get("feasible_after") else f"still: {rec.get('after')}"
    return (f"repair     +{rec['rows']} evaluations of at most {rec.get('budget_rows', 0)}, "
            f"{rec['restarts']} restart(s), {rec['wall_s']:.2f} s: {rec['before']} -> {end}")


def plan_command(
    scenario: str = typer.Argument(None, help="Embedded scenario name or a .toml path (default: the embedded default)."),
    algorithm: str = typer.Option("ni-gwo", "--algorithm", "-a", help="ni-gwo | gwo | mp-gwo | pso | abc"),
    seed: Optional[int] = typer.Option(None, "--seed", help="Random seed (same seed, same plan); default: a fresh one, recorded in result.json."),
    pop: Optional[int] = typer.Option(None, "--pop", help="Population size (default: the paper's, Table A2)."),
    iters: Optional[int] = typer.Option(None, "--iters", help="Iterations (default: the paper's, Table A2)."),
    out: Path = typer.Option(Path("out"), "--out", "-o", help="Output folder."),
    no_polish: bool = typer.Option(False, "--no-polish", help="Plain algorithm: no detour-seeded start, no final polish."),
    no_plots: bool = typer.Option(False, "--no-plots", help="Do not draw the figures."),
    export: Optional[Path] = typer.Option(None, "--export", help="Also export the missions (.plan, .waypoints, fleet.json) into DIR."),
) -> None:
    """Plan synchronized 3-D paths for a UAV formation and write result.json + figures."""
    from gcs_planner.cli.common import command_time_s, process_age_s

    t0 = time.perf_counter()
    age0 = process_age_s() if common.STARTED_AS_PROCESS else None
    split: dict[str, float] = {} if age0 is None else {"start-up": age0}  # the command's time, by part [s]
    with user_errors():
        from gcs_planner.optimize import aot
        from gcs_planner.plan_file import write_plan
        from gcs_planner.planner import plan_mission
        from gcs_planner.scenario import DEFAULT_SCENARIO, load_scenario

        sc = load_scenario(scenario or DEFAULT_SCENARIO)
        t1 = time.perf_counter()
        split["imports"] = t1 - t0
        if aot.will_build():
            typer.echo("compiling the planner's kernels: the first run on this machine (once, about 20-80 s) ...",
                       err=True)
        aot.aot_table()  # load (or build, the first time) the kernels before the planner's clock starts
        t2 = time.perf_counter()
        split["kernels"] = t2 - t1
        show = progress_enabled()
        if show:
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                           TextColumn("best {task.fields[best]:.4g}"), TimeElapsedColumn(),
                           console=Console(stderr=True), transient=True)
        with (bar if show else _Null()) as prog:
            task = prog.add_task(f"{algorithm} on {sc.name}", total=iters or 1, best=float("nan")) if show else None

            def progress(i: int, n: int, best: float) -> None:
                if show:
                    prog.update(task, completed=i, total=n, best=best)

            if seed is None:  # draw one so the result records it and the run can be repeated
                seed = int(np.random.SeedSequence().entropy % 2**31)
            plan = plan_mission(sc, algorithm=algorithm, n_agents=pop, n_iter=iters, seed=seed,
                                polish=not no_polish, progress=progress)
        t3 = time.perf_counter()
        split["plan"] = t3 - t2
        out.mkdir(parents=True, exist_ok=True)
        files = [write_plan(plan, out / "result.json")]
        if export is not None:
            from mission_io.export import export_fleet

            export_fleet(plan, export, source_path=out / "result.json")
        t4 = time.perf_counter()
        split["writing"] = t4 - t3
        if not no_plots:
            from gcs_planner.figures import plan as plots

            files.append(plots.plot_paths_3d(plan, out / "paths3d.png", terrain=sc.terrain, bounds=sc.bounds))
            files.append(plots.plot_top_view(plan, out / "top.png", terrain=sc.terrain, bounds=sc.bounds))
            files.append(plots.plot_plan_convergence(plan, out / "convergence.png"))
            split["figures"] = time.perf_counter() - t4
        if export is not None:
            files.append(export / "fleet.json")
        for line in _summary(plan, files, command_time_s(t0), split, float(getattr(sc, "cell_size_m", 1.0) or 1.0)):
            typer.echo(line)


class _Null:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def register(app: typer.Typer) -> None:
    """Add the ``plan`` command to ``app``."""
    app.command("plan")(plan_command)
