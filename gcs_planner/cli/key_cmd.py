"""``gcs-planner key new`` / ``key install``: MAVLink 2 signing keys.

``key new FILE [--force]`` writes a new random 32-byte key (64 hex digits, mode 0600, atomically).
``key install FILE --connect URL [--sysid N]`` sends SETUP_SIGNING (the key in clear, and the
signing clock as the initial timestamp) to a vehicle over a link the user trusts, then listens
with the new key until a HEARTBEAT signed with it arrives.  A vehicle that signs already takes the
new key only from a message signed with its current one: pass that as ``--signing-key``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from gcs_planner.cli.common import allow_unsigned_option, signing_key_option, signing_options, user_errors

key_app = typer.Typer(help="MAVLink 2 signing keys: make one, install one on a vehicle.", no_args_is_help=True)

_SENDS = 3  # SETUP_SIGNING has no acknowledgement: send it a few times (UDP may drop one)


@key_app.command("new")
def key_new(
    path: Path = typer.Argument(..., help="Key file to write (mode 0600)."),
    force: bool = typer.Option(False, "--force", help="Replace an existing file."),
) -> None:
    """Write a new random signing key (32 bytes from the OS's secure generator) to FILE."""
    with user_errors():
        from gcs_planner.link.signing import write_new_key

        write_new_key(path, force=force)
        typer.echo(f"wrote a new signing key to {path} (mode 0600); keep it secret. Install it on a vehicle "
                   f"with `gcs-planner key install {path} --connect URL`")


@key_app.command("install")
def key_install(
    path: Path = typer.Argument(..., help="Key file to install (`gcs-planner key new`)."),
    connect: str = typer.Option(..., "--connect", "-c", help="A link you trust (the key travels in clear)."),
    sysid: Optional[int] = typer.Option(None, "--sysid", help="Vehicle system id (default: the first heard)."),
    timeout: float = typer.Option(10.0, "--timeout", help="Wait this long for each heartbeat [s]."),
    signing_key: Optional[Path] = signing_key_option(),
    allow_unsigned: bool = allow_unsigned_option(),
) -> None:
    """Send SETUP_SIGNING with FILE's key to a vehicle; check that it then signs with it.

    ``--signing-key`` is the key the vehicle uses now (if it signs already)."""
    with user_errors():
        _install(path, connect, sysid, timeout, signing_options(signing_key, allow_unsigned))


def _install(path: Path, connect: str, sysid: int | None, timeout_s: float, current) -> None:
    from gcs_planner.errors import ConfigError, LinkError
    from gcs_planner.link.signing import SigningConfig, signing_timestamp
    from mission_io.mavconn import MavConn

    if timeout_s <= 0:
        raise ConfigError("--timeout > 0 please", field="timeout")
    new = SigningConfig.from_file(path)
    with MavConn(connect, signing=current) as link:
        info = link.wait_autopilot(sysid, timeout_s=timeout_s)
        for _ in range(_SENDS):
            link.send(link.mav.setup_signing_encode(info.sysid, info.compid, list(new.key), signing_timestamp()))
            time.sleep(0.2)
    with MavConn(connect, signing=new) as link:  # listen with the new key only
        try:
            link.wait_autopilot(info.sysid, timeout_s=timeout_s)
        except LinkError as exc:
            raise LinkError(f"sent SETUP_SIGNING to vehicle {info.sysid}, but it does not sign with {path}: {exc}") from None
    typer.echo(f"vehicle {info.sysid} signs with {path} now (a HEARTBEAT signed with it was verified)")


def register(app: typer.Typer) -> None:
    """Add the ``key`` command group to ``app``."""
    app.add_typer(key_app, name="key")
