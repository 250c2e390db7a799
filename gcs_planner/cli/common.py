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
