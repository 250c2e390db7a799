"""``gcs-planner bench``: run the paper's section 4 experiments into a resumable CSV, then write the
markdown tables (``report.md``) and the figures.  The work is in :mod:`gcs_planner.bench`."""

from __future__ import annotations

import json
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Optional

import typer

from gcs_planner.cli.common import progress_enabled, user_errors


class _NullBar:
    def __enter__(self) -> "_NullBar":
        return self

    def __exit__(self, *exc: object) -> None:
        return None


def _git_commit() -> str | None:
    """The checked-out commit of the source tree, if it is a git work tree (for the record)."""
    import subprocess

    try:
        res = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5,
                             cwd=Path(__file__).resolve().parent)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return res.stdout.strip() or None


def _load_avg() -> list[float] | None:
    import os

    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def _split(text: str | None) -> tuple[str, ...] | None:
    if text is None:
        return None
    items = tuple(t.strip() for t in text.split(",") if t.strip())
    return items or None


def bench_command(
    experiment: str = typer.Option("uav-count,nfz-count", "--experiment", "-e",
                                   help="Comma list of uav-count, nfz-count, formations, params, or all."),
    runs: int = typer.Option(20, "--runs", help="Runs per scenario x algorithm x budget (the paper: 20)."),
    workers: int = typer.Option(2, "--workers", "-w", help="Local worker processes (1: run inline)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler",
                                            help="Dask scheduler address (tcp://host:8786): run there instead."),
    out: Path = typer.Option(Path("bench"), "--out", "-o", help="Output folder (runs.csv, runs.jsonl, report.md, figures/)."),
    algorithms: Optional[str] = typer.Option(None, "--algorithms", "-a", help="Comma list (default: all five)."),
    scenarios: Optional[str] = typer.Option(None, "--scenarios", help="Comma list replacing each experiment's scenarios."),
    seed: int = typer.Option(20241106, "--seed", help="Base seed; every run's seed is derived from it."),
    mode: str = typer.Option("plain", "--mode", help="plain (the paper's method), staged (gcs-planner's default) or both."),
    pop: Optional[int] = typer.Option(None, "--pop", help="Force N_pop for every run (default: Table A2)."),
    iters: Optional[int] = typer.Option(None, "--iters", help="Force N_iter for every run (default: Table A2)."),
    budget_scale: float = typer.Option(1.0, "--budget-scale", help="Scale N_pop and N_iter (quick looks, tests)."),
    figures: bool = typer.Option(True, "--figures/--no-figures", help="Draw the figures after the runs."),
    report_only: bool = typer.Option(False, "--report-only", help="Run nothing: tables and figures from the CSV."),
    mixed_code: bool = typer.Option(False, "--mixed-code",
                                    help="Add runs to an --out folder made by other planning code (refused otherwise)."),
    results_md: Optional[Path] = typer.Option(None, "--results-md",
                                              help="Also refresh the generated blocks of this markdown file."),
) -> None:
    """Reproduce the paper's experiments (Tables 2-3, Figures 9-12, 14); resumable."""
    with user_errors():
        from gcs_planner.bench.experiments import Mode, Overrides, expand
        from gcs_planner.bench.runner import load_rows, load_sidecar, run_bench
        from gcs_planner.bench.tables import fill_generated, generated_blocks, render_report
        from gcs_planner.errors import ConfigError
        from gcs_planner.plan_file import atomic_write_text

        modes = {"plain": (Mode.PLAIN,), "staged": (Mode.STAGED,), "both": (Mode.PLAIN, Mode.STAGED)}
        if mode not in modes:
            raise ConfigError(f"--mode must be plain, staged or both, got {mode!r}", field="mode")
        ov = Overrides(runs=runs, base_seed=seed, algorithms=_split(algorithms), scenarios=_split(scenarios),
                       n_agents=pop, n_iter=iters, budget_scale=budget_scale, modes=modes[mode])
        specs = expand(_split(experiment) or ("all",), ov)
        if not report_only:
            show = progress_enabled()
            if show:
                from rich.console import Console
                from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
                from rich.progress import TimeRemainingColumn

                bar = Progress(TextColumn("[bold]bench"), BarColumn(), MofNCompleteColumn(),
                               TextColumn("{task.fields[last]}"), TimeElapsedColumn(), TimeRemainingColumn(),
                               console=Console(stderr=True), transient=True)
            with (bar if show else _NullBar()) as prog:
                task = prog.add_task("runs", total=None, last="") if show else None

                def progress(done: int, total: int, row: dict) -> None:
                    if show:
                        prog.update(task, completed=done, total=total,
                                    last=f"{row['algorithm']} {row['scenario']} f={row['fitness']:.4g}")

                target = "dask " + scheduler if scheduler else (f"{workers} worker(s)" if workers > 1 else "inline")
                typer.echo(f"bench: {len({s.key for s in specs})} runs of {experiment} on {target} -> {out}",
                           err=True)
                summary = run_bench(specs, out, workers=workers, scheduler=scheduler, progress=progress,
                                    allow_mixed_code=mixed_code)
            if summary.dropped_partial_line is not None:
                typer.echo(f"note: {summary.csv_path} line {summary.dropped_partial_line} was cut short; "
                           "dropped, that run was redone", err=True)
            typer.echo(f"runs       {summary.total} asked, {summary.skipped} already in {summary.csv_path}, "
                       f"{summary.done} run now in {summary.wall_s:.1f} s")
            record = {"utc": datetime.now(timezone.utc).isoformat(timespec="seconds"), "argv": sys.argv[1:],
                      "commit": _git_commit(), "load_avg_after": _load_avg(), "workers": workers, "scheduler": scheduler, "asked": summary.total,
                      "skipped": summary.skipped, "done": summary.done, "wall_s": round(summary.wall_s, 3)}
            out.mkdir(parents=True, exist_ok=True)
            with open(out / "sessions.jsonl", "a", encoding="utf-8") as fh:
                fh.write(json.dumps(record) + "\n")
        t0 = time.perf_counter()
        rows = load_rows(out / "runs.csv")
        if not rows:
            raise ConfigError(f"no runs in {out / 'runs.csv'}", field="out")
        report = out / "report.md"
        atomic_write_text(report, render_report(rows))
        files = [report]
        if results_md is not None:
            if not results_md.exists():
                raise ConfigError(f"{results_md} does not exist (it is the template to fill)", field="results_md")
            atomic_write_text(results_md, fill_generated(results_md.read_text(encoding="utf-8"),
                                                         generated_blocks(rows)))
            files.append(results_md)
        if figures:
            from gcs_planner.figures.bench import write_figures

            files += write_figures(out, rows, load_sidecar(out))
        for f in files:
            typer.echo(f"wrote      {f}")
        typer.echo(f"report     {len(rows)} runs in the CSV, tables and figures in {time.perf_counter() - t0:.1f} s")


def register(app: typer.Typer) -> None:
    """Add ``bench`` to ``app``."""
    app.command("bench")(bench_command)
