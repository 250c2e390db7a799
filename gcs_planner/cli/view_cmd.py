"""``view``: one self-contained HTML page of a plan, an export folder or a flight record."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from gcs_planner.cli.common import user_errors


def register(app: typer.Typer) -> None:
    """Add ``view`` to ``app``."""

    @app.command("view")
    def view(
        source: Path = typer.Argument(..., help="result JSON (out/result.json), export folder (fleet.json) "
                                                "or flight record folder"),
        out: Optional[Path] = typer.Option(None, "--out", "-o", help="HTML file to write (default: view.html "
                                                                     "next to the source)"),
        plan: Optional[Path] = typer.Option(None, "--plan", help="the plan (result JSON) of an export or record "
                                                                 "folder that does not lead to it"),
        frames: int = typer.Option(121, "--frames", min=2, max=2000, help="time-slider steps over the plan's clock"),
        open_browser: bool = typer.Option(False, "--open", help="open the page in the default browser"),
    ) -> None:
        """Write an interactive HTML view (3-D, top view, altitude over time, time slider); works offline."""
        with user_errors():
            from gcs_planner.figures.view import build_view_figure, write_view_html
            from gcs_planner.figures.view_input import load_view_input

            vi = load_view_input(source, plan)
            target = out or ((source if source.is_dir() else source.parent) / "view.html")
            size = write_view_html(build_view_figure(vi, n_frames=frames), target)
            for note in vi.notes:
                typer.echo(f"note: {note}", err=True)
            what = (f"{vi.plan.n_vehicles} vehicles, {len(vi.plan.nfz) + len(vi.plan.polygons)} zones" if vi.plan
                    else f"{len(vi.missions)} missions")
            typer.echo(f"wrote {target} ({size / 1e6:.1f} MB, {vi.kind}: {what})")
            if open_browser:
                import webbrowser

                webbrowser.open(target.resolve().as_uri())
