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


#: set by the ``gcs-planner`` entry point (``app.main``): the command is the whole process
STARTED_AS_PROCESS = False


def process_age_s() -> float | None:
    """Seconds since this process started (interpreter start-up and imports included), from
    ``/proc/self/stat``'s start time and ``/proc/uptime`` (10 ms resolution); None where there is
    no /proc."""
    import os

    try:
        with open("/proc/self/stat", "rb") as f:
            stat = f.read()
        with open("/proc/uptime", "rb") as f:
            uptime = float(f.read().split()[0])
        start_ticks = int(stat[stat.rindex(b")") + 2:].split()[19])  # field 22: starttime
        return max(0.0, uptime - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return None


def command_time_s(t0: float) -> tuple[float, str]:
    """(seconds, what they count) of a command that began at ``perf_counter()`` ``t0``: the
    whole process's age when run as ``gcs-planner`` (what a user waits for), else (in-process,
    e.g. CliRunner) the time since ``t0``."""
    import time

    age = process_age_s() if STARTED_AS_PROCESS else None
    if age is not None:
        return age, "since the process started"
    return time.perf_counter() - t0, "in this process"


def progress_enabled() -> bool:
    """Progress bars go to stderr, only when it is a terminal (or GCS_PROGRESS=1)."""
    import os

    return os.environ.get("GCS_PROGRESS") == "1" or sys.stderr.isatty()


# ------------------------------------------------------------------ MAVLink 2 signing options
# Every command that opens a link takes the same two options; declare them with the two
# factories below and turn them into a SigningConfig with signing_options():
#
#     def start(..., signing_key: Optional[Path] = signing_key_option(),
#               allow_unsigned: bool = allow_unsigned_option()) -> None:
#         with user_errors():
#             signing = signing_options(signing_key, allow_unsigned)   # None: no key
#             link = open_link(url, backend, signing=signing)          # or MavConn(url, signing=...)
#
# print_signing_counts(...) prints the drop counters in a command's summary.

def clock_rate_option():
    """``--clock-rate R`` (hidden): the flight's clock runs R clock seconds per wall second
    (:mod:`gcs_planner.clock`); for a mock on the same clock only (``gcs-planner mock --clock-rate R``,
    or a test's ``MockFleet(clock=ScaledClock(R))``).  1 (real time) is the only rate for a vehicle."""
    return typer.Option(1.0, "--clock-rate", hidden=True,
                        help="Clock seconds per wall second, for a mock on the same clock only (1: real time).")


def clock_of_rate(rate: float):
    """The clock of ``--clock-rate``: real time at 1, else a ScaledClock (ConfigError if not > 0)."""
    from gcs_planner.clock import REAL_CLOCK, ScaledClock

    return REAL_CLOCK if rate == 1.0 else ScaledClock(rate)


def signing_key_option():
    """``--signing-key FILE`` (or the file named by $GCS_SIGNING_KEY): a fresh typer option."""
    from gcs_planner.link.signing import SIGNING_KEY_ENV

    return typer.Option(None, "--signing-key", envvar=SIGNING_KEY_ENV, metavar="FILE",
                        help=f"MAVLink 2 signing key file (32 bytes; `gcs-planner key new`); also ${SIGNING_KEY_ENV}. "
                             "Signs every message sent, drops unsigned and wrongly signed ones received.")


def allow_unsigned_option():
    """``--allow-unsigned``: a fresh typer option."""
    return typer.Option(False, "--allow-unsigned", help="With --signing-key: also accept unsigned messages (counted).")


def signing_options(signing_key, allow_unsigned: bool, *, backend: str = "pymavlink"):
    """The two options -> a :class:`gcs_planner.link.signing.SigningConfig`, or None without a key.

    ConfigError (exit 3, one line) for an unreadable / open-to-others / malformed key file,
    ``--allow-unsigned`` without a key, and a key with the mavsdk backend (it cannot sign).
    """
    from gcs_planner.errors import ConfigError
    from gcs_planner.link.base import MAVSDK_NO_SIGNING
    from gcs_planner.link.signing import SigningConfig

    if signing_key is None or str(signing_key) == "":
        if allow_unsigned:
            raise ConfigError("--allow-unsigned needs --signing-key", field="allow-unsigned")
        return None
    if backend == "mavsdk":
        raise ConfigError(MAVSDK_NO_SIGNING, field="signing-key")
    return SigningConfig.from_file(signing_key, allow_unsigned=allow_unsigned)


def print_signing_counts(links, label=lambda link: str(link.url)) -> None:
    """One stderr line per link whose signing check dropped (or let through unsigned) messages."""
    for link in links:
        counts = link.signing_counts() if hasattr(link, "signing_counts") else None
        if counts is not None and counts.describe():
            typer.echo(f"signing: {label(link)}: {counts.describe()}", err=True)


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
    for w in getattr(report, "warnings", ()):  # the fleet's (fly: a silent traffic link, telemetry lost)
        typer.echo(f"warning: {w}", err=True)
    if report.interrupted:
        typer.echo("interrupted: vehicles told to " + on_stop, err=True)
        raise typer.Exit(130)
    if not report.all_arrived:
        from gcs_planner.errors import FlightError

        raise FlightError(f"not every vehicle reached its {what}")
