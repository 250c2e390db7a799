"""Shared CLI plumbing: one-line errors with the error's exit code, no traceback."""

from __future__ import annotations

import contextlib
import sys
from typing import Iterator

import typer

from gcs_planner.errors import GcsPlannerError


@contextlib.contextmanager
def user_errors() -> Iterator[None]:
    """Turn a :class:`GcsPlannerError` into ``error: <message>`` on stderr and ``typer.Exit(code)``.

    KeyboardInterrupt exits 130 quietly.  Any other exception is a bug and keeps its traceback.
    """
    try:
        yield
    except GcsPlannerError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(exc.exit_code) from None
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        raise typer.Exit(130) from None


def progress_enabled() -> bool:
    """Progress bars go to stderr, only when it is a terminal (or GCS_PROGRESS=1)."""
    import os

    return os.environ.get("GCS_PROGRESS") == "1" or sys.stderr.isatty()


async def run_stoppable(flight):
    """``await flight.run()`` with SIGINT / SIGTERM calling ``flight.request_stop()`` (hold or land
    every vehicle, then return) instead of killing the process mid-flight."""
    import asyncio
    import signal

    aio = asyncio.get_running_loop()
    try:
        aio.add_signal_handler(signal.SIGINT, flight.request_stop)
        aio.add_signal_handler(signal.SIGTERM, flight.request_stop)
    except (NotImplementedError, RuntimeError):  # pragma: no cover - not on the main thread / Windows
        pass
    try:
        return await flight.run()
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                aio.remove_signal_handler(sig)
            except (NotImplementedError, RuntimeError):  # pragma: no cover
                pass


def end_of_flight(report, warnings_of, on_stop: str, what: str) -> None:
    """The common end of ``fly`` / ``start``: each vehicle's warnings on stderr, exit 130 when
    interrupted, FlightError (exit 7) ``not every vehicle reached its {what}`` when not all arrived."""
    for v in report.vehicles:
        for w in warnings_of(v):
            typer.echo(f"sysid {v.sysid}: warning: {w}", err=True)
    if report.interrupted:
        typer.echo("interrupted: vehicles told to " + on_stop, err=True)
        raise typer.Exit(130)
    if not report.all_arrived:
        from gcs_planner.errors import FlightError

        raise FlightError(f"not every vehicle reached its {what}")
