"""The ``gcs-planner`` typer application.  Each command group lives in its own module with a
``register(app)`` function; this file only wires them together.

The command modules are imported when typer first looks at the commands: all of them for
``app`` used as a library (``CliRunner().invoke(app, ...)``, ``--help``), only the one named on
the command line for the ``gcs-planner`` entry point (:func:`main`), so ``gcs-planner plan``
imports neither the flight commands' asyncio and signing nor the others' modules.
"""

from __future__ import annotations

import importlib
import sys

import typer

# one module per command group (gcs_planner/cli/<name>.py, each with register(app)) -> its commands
_COMMAND_MODULES = {
    "plan_cmd": ("plan",),
    "scenarios_cmd": ("scenarios",),
    "scenario_cmd": ("scenario",),  # build one from zone files and lat/lon
    "export_cmd": ("export", "show"),
    "transfer_cmd": ("upload", "download"),
    "simulate_cmd": ("simulate",),
    "fly_cmd": ("fly",),
    "start_cmd": ("start",),
    "mock_cmd": ("mock",),
    "bench_cmd": ("bench",),
    "view_cmd": ("view",),
    "key_cmd": ("key",),  # key new, key install
}


class _LazyTyper(typer.Typer):
    """A Typer whose command modules register on first access to its commands (see the module
    docstring); ``only`` restricts that to the module of one command name."""

    only: str | None = None

    def _load(self) -> None:
        self.__dict__["_loading"] = True
        try:
            for module, names in _COMMAND_MODULES.items():
                if self.only is None or self.only in names:
                    importlib.import_module(f"gcs_planner.cli.{module}").register(self)
        finally:
            self.__dict__["_loaded"] = True

    def _lazy(self, key: str) -> list:
        if not self.__dict__.get("_loaded") and not self.__dict__.get("_loading"):
            self._load()
        return self.__dict__[key]

    registered_commands = property(lambda self: self._lazy("_commands"),
                                   lambda self, v: self.__dict__.__setitem__("_commands", v))
    registered_groups = property(lambda self: self._lazy("_groups"),
                                 lambda self, v: self.__dict__.__setitem__("_groups", v))


app = _LazyTyper(
    name="gcs-planner",
    help="Plan synchronized UAV formation paths (NI-GWO), export MAVLink missions, fly them.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _main() -> None:
    """gcs-planner: plan, export and fly UAV formation missions over MAVLink."""


def main() -> None:
    """The ``gcs-planner`` entry point: registers only the command named first on the command
    line (all of them for ``--help``, no command or an unknown one) and runs it."""
    from gcs_planner.cli import common

    common.STARTED_AS_PROCESS = True
    name = next((a for a in sys.argv[1:] if not a.startswith("-")), None)
    if any(name in names for names in _COMMAND_MODULES.values()):
        app.only = name
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
