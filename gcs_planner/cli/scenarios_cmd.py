"""``gcs-planner scenarios``: list the embedded scenarios, or print one's TOML with ``--show``."""

from __future__ import annotations

from typing import Optional

import typer

from gcs_planner.cli.common import user_errors


def scenarios(
    show: Optional[str] = typer.Option(
        None, "--show", metavar="NAME", help="Print the TOML of this embedded scenario (or .toml path)."
    ),
    check: bool = typer.Option(
        False, "--check", help="Also load and validate each scenario (or the one given with --show)."
    ),
) -> None:
    """List the embedded scenarios with a one-line description; --show NAME prints its TOML."""
    from gcs_planner.scenario import DEFAULT_SCENARIO, list_scenarios, load_scenario, scenario_toml_text

    with user_errors():
        if show is not None:
            text = scenario_toml_text(show)
            if check:
                load_scenario(show)
            typer.echo(text, nl=not text.endswith("\n"))
            return
        rows = list_scenarios()
        width = max((len(n) for n, _ in rows), default=0)
        for name, desc in rows:
            if check:
                load_scenario(name)
            mark = " (default)" if name == DEFAULT_SCENARIO else ""
            typer.echo(f"{name:<{width}}  {desc}{mark}")


def register(app: typer.Typer) -> None:
    """Add the ``scenarios`` command to ``app``."""
    app.command("scenarios")(scenarios)
