"""``gcs-planner key new`` / ``key install``: MAVLink 2 signing keys.

``key new FILE [--force]`` writes a new random 32-byte key (64 hex digits, mode 0600, atomically).
``key install FILE --connect URL [--connect URL ...] [--sysid N ...]`` sends SETUP_SIGNING (the key
in clear, and the signing clock as the initial timestamp) to every vehicle heard on every link
given (or only to the ``--sysid`` ones), over links the user trusts, then listens with the new key
until a HEARTBEAT signed with it arrives from each; one line per vehicle says what happened, and
the exit code is 5 when any vehicle does not sign with the key.  A vehicle that signs already takes
the new key only from a message signed with its current one: pass that as ``--signing-key``.

What the real autopilots do (the shipped SITL rigs, tests/conformance probe ``signing.links``):
ArduCopter refuses SETUP_SIGNING while armed ("ERROR: Won't setup signing when armed": this
command says so, and does not send it to an armed vehicle); once keyed it signs on every link but
still acts on unsigned and wrongly signed messages on its first serial port (SERIAL0: USB on a
flight controller, SITL's TCP 5760 + 10 i), so the key protects SERIAL1 and above only; PX4 v1.16
has no MAVLink signing and ignores SETUP_SIGNING.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional

import typer

from gcs_planner.cli.common import allow_unsigned_option, signing_key_option, signing_options, user_errors

key_app = typer.Typer(help="MAVLink 2 signing keys: make one, install one on a vehicle.", no_args_is_help=True)

_SENDS = 3  # SETUP_SIGNING has no acknowledgement: send it a few times (UDP may drop one)
_LISTEN_S = 1.0  # after sending, read what the vehicle says (its refusal comes as a STATUSTEXT) [s]
_MORE_S = 1.0  # after the first heartbeat on a link, wait this long for the other vehicles on it [s]
SERIAL0_WARNING = ("ArduCopter still acts on unsigned and wrongly signed messages on its first serial port "
                   "(SERIAL0: USB, SITL's TCP 5760 + 10 i); the key protects SERIAL1 and above")
_PX4_HINT = "PX4 (v1.16) has no MAVLink signing: it ignores SETUP_SIGNING"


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
    connect: List[str] = typer.Option(..., "--connect", "-c", metavar="URL",
                                      help="A link you trust (the key travels in clear); repeatable: every "
                                           "vehicle heard on every link gets the key."),
    sysid: Optional[List[int]] = typer.Option(None, "--sysid", help="Only this vehicle (repeatable; default: "
                                                                     "every vehicle heard)."),
    timeout: float = typer.Option(10.0, "--timeout", help="Wait this long for each heartbeat [s]."),
    signing_key: Optional[Path] = signing_key_option(),
    allow_unsigned: bool = allow_unsigned_option(),
) -> None:
    """Send SETUP_SIGNING with FILE's key to every vehicle on the links; check each then signs with it.

    ``--signing-key`` is the key the vehicles use now (if they sign already)."""
    with user_errors():
        _install(path, list(connect), list(sysid or []), timeout, signing_options(signing_key, allow_unsigned))


@dataclass
class _Outcome:
    sysid: int
    url: str
    ok: bool
    text: str
    ardupilot: bool = False
    autopilot: int = 0  # MAV_AUTOPILOT from its heartbeat


def _install(path: Path, urls: list[str], sysids: list[int], timeout_s: float, current) -> None:
    from gcs_planner.errors import ConfigError, LinkError
    from gcs_planner.link.signing import SigningConfig

    if timeout_s <= 0:
        raise ConfigError("--timeout > 0 please", field="timeout")
    if len(set(urls)) != len(urls):
        raise ConfigError("the same --connect given twice", field="connect")
    new = SigningConfig.from_file(path)
    outcomes: list[_Outcome] = []
    done: set[int] = set()
    for url in urls:
        outcomes += _install_on_link(url, path, new, current, [s for s in sysids if s not in done] or None,
                                     timeout_s, skip=done)
        done |= {o.sysid for o in outcomes}
    missing = [s for s in sysids if s not in done]
    for o in outcomes:
        typer.echo(f"vehicle {o.sysid} {o.text}" + ("" if o.ok else f" ({o.url})"))
        if o.ok and o.ardupilot:
            typer.echo(f"warning: vehicle {o.sysid}: {SERIAL0_WARNING}")
    bad = [o for o in outcomes if not o.ok]
    if missing:
        bad_text = f"vehicle(s) {missing}: no heartbeat on any link ({', '.join(urls)})"
        raise LinkError(bad_text + (f"; and {len(bad)} more failed" if bad else ""))
    if bad:
        ok = len(outcomes) - len(bad)
        raise LinkError(f"the key is installed on {ok} of {len(outcomes)} vehicles; not on "
                        f"{', '.join(str(o.sysid) for o in bad)} (see above)")


def _install_on_link(url: str, path: Path, new, current, want: list[int] | None, timeout_s: float,
                     skip: set[int]) -> list[_Outcome]:
    """SETUP_SIGNING to the vehicles on one link (``want``: only those; None: all heard), then the
    check with the new key.  A link where nothing is heard is a LinkError (exit 5)."""
    from gcs_planner.errors import LinkError
    from gcs_planner.link.signing import signing_timestamp
    from mission_io.mavconn import MavConn

    sent: dict[int, _Outcome] = {}
    out: list[_Outcome] = []
    with MavConn(url, signing=current) as link:
        if want and len(want) == 1:
            link.wait_autopilot(want[0], timeout_s=timeout_s)
        else:
            link.wait_autopilot(None, timeout_s=timeout_s)
            time.sleep(_MORE_S)
        heard = link.autopilots()
        targets = [s for s in sorted(heard) if s not in skip and (want is None or s in want)]
        for s in targets:
            info = heard[s]
            ap = info.is_ardupilot
            if info.armed:
                why = ("ArduPilot refuses SETUP_SIGNING while armed; disarm first" if ap
                       else "disarm first (SETUP_SIGNING while armed is refused by ArduPilot)")
                out.append(_Outcome(s, url, False, f"is armed: {why}", ap))
                continue
            with link.mailbox(s) as box:
                for _ in range(_SENDS):
                    link.send(link.mav.setup_signing_encode(s, info.compid, list(new.key), signing_timestamp()))
                    time.sleep(0.2)
                texts = []
                end = time.monotonic() + _LISTEN_S
                while (left := end - time.monotonic()) > 0:
                    m = box.get(timeout_s=left)
                    if m is not None and m.get_type() == "STATUSTEXT":
                        texts.append(str(m.text).strip())
            refused = [t for t in texts if "sign" in t.lower()]
            if refused:
                out.append(_Outcome(s, url, False, f"refused the key: {refused[0]!r}", ap))
                continue
            sent[s] = _Outcome(s, url, True, f"signs with {path} now (a HEARTBEAT signed with it was verified)", ap,
                               info.autopilot)
    if not sent:
        return out
    with MavConn(url, signing=new) as link:  # listen with the new key only
        for s, o in sent.items():
            try:
                link.wait_autopilot(s, timeout_s=timeout_s)
            except LinkError as exc:
                hint = f" ({_PX4_HINT})" if o.autopilot == 12 else ""
                o.ok, o.text = False, f"does not sign with {path} after SETUP_SIGNING: {exc}{hint}"
            out.append(o)
    return sorted(out, key=lambda o: o.sysid)


def register(app: typer.Typer) -> None:
    """Add the ``key`` command group to ``app``."""
    app.add_typer(key_app, name="key")
