"""The ``gcs-planner`` typer application.  Each command group lives in its own module with a
``register(app)`` function; this file only wires them together."""

from __future__ import annotations

import importlib

import typer

app = typer.Typer(
    name="gcs-planner",
    help="Plan synchronized UAV formation paths (NI-GWO), export MAVLink missions, fly them.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# one module per command group (gcs_planner/cli/<name>.py, each with register(app))
_COMMAND_MODULES = (
    "plan_cmd",  # plan
    "scenarios_cmd",  # scenarios
    "scenario_cmd",  # scenario (build one from zone files and lat/lon)
    "export_cmd",  # export, show
    "transfer_cmd",  # upload, download
    "simulate_cmd",  # simulate
    "fly_cmd",  # fly
    "start_cmd",  # start
    "mock_cmd",  # mock
    "bench_cmd",  # bench
    "view_cmd",  # view
    "key_cmd",  # key new, key install
)

for _name in _COMMAND_MODULES:
    importlib.import_module(f"gcs_planner.cli.{_name}").register(app)


@app.callback()
def _main() -> None:
    """gcs-planner: plan, export and fly UAV formation missions over MAVLink."""


if __name__ == "__main__":  # pragma: no cover
    app()
