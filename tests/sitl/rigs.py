"""The real autopilots in the loop: start, check and stop the shipped SITL rigs (``../shared/sitl``).

``GCS_SITL_RIGS=/path/to/sitl`` (a folder holding ``ardupilot/`` and/or ``px4/``, each with
``start.sh`` / ``stop.sh``, as ``/work/shared/sitl/README.md`` describes) makes the test session
start 3 ArduCopter + 3 PX4 the first time a test asks for them (:class:`Rigs`, used by the
``sitl_rigs`` fixture in ``tests/conftest.py``), with the embedded ``copter-3uav-v`` plan's start
slots as homes (:func:`plan_homes`), wait until they can arm, export ``GCS_SITL_ARDUPILOT`` /
``GCS_SITL_PX4`` to the tests (and to the commands they run) and stop everything at the end of the
session, whatever happens (a failed test, Ctrl-C, SIGTERM: the session finalizer, an ``atexit``
hook and a SIGTERM handler all call :meth:`Rigs.stop_all`; a session killed with SIGKILL leaves
them running, and the next session stops them first, since the run folders are fixed per user).

* **ArduCopter** runs as shipped: ``start.sh 3 --wipe`` (TCP 5760 + 10 i), then this module waits
  until every instance reports a 3-D GPS fix and an EKF with attitude, horizontal and vertical
  velocity and position (``EKF_STATUS_REPORT.flags & 0x3f``, no constant-position mode) and a
  home: measured, arming is accepted from then on (about 40 s after the start).  The streams it
  asked for are set back to their defaults before it lets go of the port.
* **PX4** as shipped cannot boot (its ``bin/px4-*`` command links were flattened into 3-byte files
  naming their target): :func:`fixed_rig` copies a rig whose tree holds such files into a temp
  folder and turns every small one-line file naming an existing relative path back into a
  symlink (generic: no list of names).  Then ``start.sh 3 --armable --wipe`` (UDP 14540 + i).

A rig that is missing, refuses (ports in use, an earlier start still alive) or does not become
ready within its deadline is a :class:`RigError` with one line saying which, the tail of the
rig's output, and what was stopped: the fixtures turn it into a failure of the tests that need
that rig (never a hang: every wait has a deadline).  Naming autopilots by URL
(``GCS_SITL_ARDUPILOT=tcp://...,...`` / ``GCS_SITL_PX4=udpin://...,...``) still works for your own
SITL; the rigs are then not touched.

Tests leave the vehicles as they found them (:meth:`Rig.reset`: disarmed on the ground, not
signing, no mission, fence or rally) or the rig is restarted with ``--wipe``; vehicles landed away
from their homes after a flight are used where they are by the tests that do not fly from the
plan's start slots, and the next test that does (``sitl_fleet(flavour, at_home=True)``) restarts
the rig first.

By hand (the same code; Ctrl-C stops them)::

    python -m tests.sitl.rigs /work/shared/sitl            # start both, print the URLs, wait
    python -m tests.sitl.rigs /work/shared/sitl --only ardupilot
"""

from __future__ import annotations

import atexit
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

RIGS_ENV = "GCS_SITL_RIGS"
URL_ENV = {"ardupilot": "GCS_SITL_ARDUPILOT", "px4": "GCS_SITL_PX4"}
FLAVOURS = ("ardupilot", "px4")
N_VEHICLES = 3
PLAN_SCENARIO = "copter-3uav-v"
ARDUPILOT_READY_S = 120.0  # deadline for GPS fix + EKF + home after the start [s] (measured ~40 s)
START_TIMEOUT_S = 120  # the rigs' own deadline for heartbeats / armable [s]
_FLAT_MAX_BYTES = 256  # a flattened symlink is a small file [bytes]
EKF_NEEDED = 0x01 | 0x02 | 0x04 | 0x08 | 0x10 | 0x20  # attitude, vel h/v, pos h rel/abs, pos v abs
EKF_CONST_POS_MODE = 0x80
HOME_TOL_M = 2.0  # a vehicle further than this from its home has moved [m]
GROUND_TOL_M = 1.0  # ... or higher than this above it [m]


class RigError(RuntimeError):
    """A rig could not be started, readied, reset or stopped (one line, then the output tail)."""


# ------------------------------------------------------------------------------ homes
def plan_homes(n: int = N_VEHICLES) -> list[tuple[float, float, float]]:
    """(lat_deg, lon_deg, alt_amsl_m) of the embedded ``copter-3uav-v`` plan's start slots: the
    formation's start slots on the scenario terrain (what ``export`` writes as each vehicle's
    home, and ``gcs-planner mock --plan`` uses).  Vehicle i (sysid i + 1) is slot i."""
    import numpy as np

    from gcs_planner.geo import enu_to_geodetic
    from gcs_planner.scenario import load_scenario

    sc = load_scenario(PLAN_SCENARIO)
    enu = sc.starts_m()[:n].copy()
    enu[:, 2] = np.asarray(sc.terrain.height_m(enu[:, 0], enu[:, 1]), dtype=float).reshape(-1)
    geo = enu_to_geodetic(enu, sc.origin).reshape(-1, 3)
    return [(float(a), float(b), float(c)) for a, b, c in geo]


def _home_env(flavour: str, homes: list[tuple[float, float, float]]) -> dict[str, str]:
    if flavour == "ardupilot":
        return {"HOME_LOCS": " ".join(f"{la:.8f},{lo:.8f},{al:.3f},0" for la, lo, al in homes)}
    return {"PX4_HOMES": " ".join(f"{la:.8f},{lo:.8f},{al:.3f}" for la, lo, al in homes)}


# ------------------------------------------------------------------------------ fix-up
def flattened_links(root: Path) -> list[tuple[Path, str]]:
    """Regular files under ``root`` that are a flattened symlink: small, one line, naming an
    existing path relative to their own folder (not themselves, not absolute).  (path, target)."""
    out = []
    for dirpath, _dirs, files in os.walk(root):
        for name in files:
            p = Path(dirpath) / name
            try:
                if p.is_symlink() or p.stat().st_size == 0 or p.stat().st_size > _FLAT_MAX_BYTES:
                    continue
                text = p.read_bytes().decode("utf-8")
            except (OSError, UnicodeDecodeError):
                continue
            target = text.rstrip("\n")
            if not target or "\n" in target or "\0" in target or target.startswith("/") or target != target.strip():
                continue
            dest = (p.parent / target)
            if dest.exists() and os.path.normpath(dest) != os.path.normpath(p):
                out.append((p, target))
    return sorted(out)


def fixed_rig(rig: Path, scratch: Path) -> tuple[Path, int]:
    """``rig`` itself if it holds no flattened symlink, else a copy under ``scratch`` with each one
    restored (:func:`flattened_links`); (folder to run, number restored)."""
    flat = flattened_links(rig)
    if not flat:
        return rig, 0
    dest = scratch / rig.name
    if dest.exists():
        _rmtree(dest)
    shutil.copytree(rig, dest, symlinks=True)
    for dirpath, _dirs, _files in os.walk(dest):
        os.chmod(dirpath, os.stat(dirpath).st_mode | 0o700)  # the shipped tree may be read-only
    for p, target in flat:
        q = dest / p.relative_to(rig)
        q.unlink()
        q.symlink_to(target)
    return dest, len(flat)


def _rmtree(p: Path) -> None:
    for dirpath, _dirs, _files in os.walk(p):
        try:
            os.chmod(dirpath, os.stat(dirpath).st_mode | 0o700)
        except OSError:
            pass
    shutil.rmtree(p, ignore_errors=True)


# ------------------------------------------------------------------------------ one rig
def _tail(text: str, n: int = 15) -> str:
    lines = [ln for ln in (text or "").splitlines() if ln.strip()]
    return "\n".join(lines[-n:])


@dataclass
class Rig:
    """One rig (``ardupilot`` or ``px4``) of N instances: vehicle i is sysid i + 1."""

    flavour: str
    root: Path  # the folder with start.sh (for PX4 the fixed copy)
    run_dir: Path  # SITL_RUN_DIR
    homes: list[tuple[float, float, float]]
    python: str = sys.executable
    started: bool = False
    displaced: bool = False  # landed away from their homes (a restart puts them back)
    starts: int = 0  # how many times it was (re)started this session
    start_s: list[float] = field(default_factory=list)  # wall time of each start until ready [s]
    log: list[str] = field(default_factory=list)

    @property
    def n(self) -> int:
        return len(self.homes)

    def urls(self) -> list[str]:
        """One link per vehicle: ArduCopter's SERIAL0 (TCP 5760 + 10 i), PX4's API link (UDP 14540 + i)."""
        if self.flavour == "ardupilot":
            return [f"tcp://127.0.0.1:{5760 + 10 * i}" for i in range(self.n)]
        return [f"udpin://127.0.0.1:{14540 + i}" for i in range(self.n)]

    def serial_urls(self, i: int) -> dict[str, str]:
        """ArduCopter instance ``i``'s three MAVLink serial ports (SERIAL0/1/2 = TCP 5760/5762/5763 + 10 i)."""
        if self.flavour != "ardupilot":
            raise ValueError("only ArduCopter has serial ports")
        return {f"SERIAL{k}": f"tcp://127.0.0.1:{p + 10 * i}" for k, p in enumerate((5760, 5762, 5763))}

    def _env(self) -> dict[str, str]:
        env = dict(os.environ, SITL_RUN_DIR=str(self.run_dir), SITL_PYTHON=self.python,
                   PX4_START_TIMEOUT=str(START_TIMEOUT_S), SITL_HB_TIMEOUT=str(START_TIMEOUT_S))
        env.update(_home_env(self.flavour, self.homes))
        return env

    def start(self) -> None:
        """``start.sh N --wipe`` (PX4: ``--armable``), then (ArduCopter) wait until armable; RigError."""
        t0 = time.monotonic()
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.stop()  # leftovers of a session that was killed (only what this run dir lists)
        cmd = ["bash", str(self.root / "start.sh"), str(self.n), "--wipe"] + (["--armable"] if self.flavour == "px4" else [])
        try:
            proc = subprocess.run(cmd, env=self._env(), capture_output=True, text=True, timeout=START_TIMEOUT_S + 60,
                                  stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired as exc:
            self.stop()
            raise RigError(f"{self.flavour} rig: start.sh did not return within {START_TIMEOUT_S + 60} s; stopped it\n"
                           + _tail(str(exc.stdout or "") + str(exc.stderr or ""))) from None
        self.log.append(proc.stdout + proc.stderr)
        if proc.returncode != 0:
            self.stop()
            raise RigError(f"{self.flavour} rig ({self.root}): start.sh exited {proc.returncode}\n"
                           + _tail(proc.stdout + "\n" + proc.stderr))
        self.started, self.displaced = True, False
        self.starts += 1
        if self.flavour == "ardupilot":
            try:
                wait_ardupilot_ready(self.urls(), ARDUPILOT_READY_S)
            except RigError:
                self.stop()
                raise
        self.start_s.append(time.monotonic() - t0)

    def stop(self) -> None:
        """``stop.sh`` on this rig's run folder (stops only what its pid file lists); never raises."""
        if not (self.run_dir / ({"ardupilot": "sitl.pids", "px4": "px4.pids"}[self.flavour])).exists():
            self.started = False
            return
        try:
            subprocess.run(["bash", str(self.root / "stop.sh")], env=self._env(), capture_output=True, text=True,
                           timeout=60, stdin=subprocess.DEVNULL)
        except (OSError, subprocess.TimeoutExpired):
            pass
        self.started = False

    def restart(self) -> None:
        self.stop()
        self.start()

    def reset(self) -> str:
        """Leave the vehicles as a test found them: disarmed on the ground with nothing stored, or
        restart the rig with ``--wipe``.  Vehicles landed away from their homes (after a flight)
        are only marked :attr:`displaced`: the next test that needs them on their start slots
        restarts the rig (:meth:`at_home`), the others use them where they are.  Returns what it
        did ("cleared" / "displaced: ..." / "restarted: why")."""
        if not self.started:
            self.start()
            return "started"
        why, away = inspect_vehicles(self.flavour, self.urls(), self.homes)
        if why:
            self.restart()
            return f"restarted: {why}"
        if away:
            self.displaced = True
            return "displaced: " + "; ".join(away)
        return "cleared"

    def at_home(self) -> None:
        """Restart the rig if its vehicles were left away from their homes (their start slots)."""
        if self.displaced or not self.started:
            self.restart()


# ------------------------------------------------------------------------------ checks over MAVLink
def _connect(url: str):
    """A pymavlink connection (this harness does not use the code under test)."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    u = url.replace("://", ":", 1)
    return mavutil.mavlink_connection(u, source_system=254, source_component=190, autoreconnect=False,
                                      dialect="ardupilotmega")


def _set_interval(m, mid: int, interval_us: float) -> None:
    m.mav.command_long_send(0, 0, 511, 0, mid, interval_us, 0, 0, 0, 0, 0)


def wait_ardupilot_ready(urls: list[str], timeout_s: float) -> None:
    """Every ArduCopter on ``urls`` has a 3-D fix, a converged EKF and a home (RigError after
    ``timeout_s``, naming the instance and what it lacked)."""
    errors: dict[str, str] = {}

    def one(url: str) -> None:
        try:
            _wait_one_ready(url, time.monotonic() + timeout_s)
        except Exception as exc:  # noqa: BLE001 - reported per instance
            errors[url] = str(exc)

    threads = [threading.Thread(target=one, args=(u,), daemon=True) for u in urls]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout_s + 15)
    if errors or any(t.is_alive() for t in threads):
        raise RigError("ArduCopter not armable: " + "; ".join(f"{u}: {e}" for u, e in errors.items()))


_READY_MSGS = (24, 193, 242)  # GPS_RAW_INT, EKF_STATUS_REPORT, HOME_POSITION


def _wait_one_ready(url: str, deadline: float) -> None:
    m = None
    while m is None:
        try:
            m = _connect(url)
        except OSError as exc:
            if time.monotonic() > deadline:
                raise RigError(f"cannot connect ({exc})") from None
            time.sleep(0.5)
    state = {"fix": 0, "ekf": 0, "home": False}
    try:
        next_ask = 0.0
        while True:
            now = time.monotonic()
            if now > deadline:
                raise RigError(f"not ready: GPS fix {state['fix']} (need 3), EKF flags 0x{state['ekf']:x} "
                               f"(need 0x{EKF_NEEDED:x}), home {'set' if state['home'] else 'not set'}")
            if now >= next_ask:
                m.mav.heartbeat_send(6, 8, 0, 0, 4)
                for mid in _READY_MSGS:
                    _set_interval(m, mid, 500_000)
                next_ask = now + 2.0
            msg = m.recv_match(type=["GPS_RAW_INT", "EKF_STATUS_REPORT", "HOME_POSITION"], blocking=True, timeout=0.5)
            if msg is None:
                continue
            t = msg.get_type()
            if t == "GPS_RAW_INT":
                state["fix"] = msg.fix_type
            elif t == "EKF_STATUS_REPORT":
                state["ekf"] = msg.flags
            else:
                state["home"] = True
            if state["fix"] >= 3 and (state["ekf"] & EKF_NEEDED) == EKF_NEEDED \
                    and not state["ekf"] & EKF_CONST_POS_MODE and state["home"]:
                for mid in _READY_MSGS:
                    _set_interval(m, mid, 0)  # back to the default rate: leave the link as found
                time.sleep(0.2)
                return
    finally:
        m.close()


def _distance_m(a: tuple[float, float], b: tuple[float, float]) -> float:
    dn = (a[0] - b[0]) * 111_195.0
    de = (a[1] - b[1]) * 111_195.0 * math.cos(math.radians(a[0]))
    return math.hypot(dn, de)


def vehicles_dirty(flavour: str, urls: list[str], homes: list[tuple[float, float, float]] | None,
                   timeout_s: float = 15.0) -> str:
    """Why the vehicles are not as a fresh start left them ("" when they are, after clearing their
    mission, fence and rally): armed, in the air, signing (a key is stored), no answer; a vehicle
    on the ground away from its home counts too here (:func:`inspect_vehicles` tells them apart).
    ``homes`` None: positions not checked.  ``timeout_s`` per vehicle."""
    why, displaced = inspect_vehicles(flavour, urls, homes, timeout_s)
    return why or "; ".join(displaced)


def inspect_vehicles(flavour: str, urls: list[str], homes: list[tuple[float, float, float]] | None,
                     timeout_s: float = 15.0) -> tuple[str, list[str]]:
    """(why the vehicles need a restart, or ""; the vehicles that are merely landed elsewhere,
    disarmed: "vehicle 2: 370.1 m from its home"); clears every vehicle's mission, fence and rally."""
    homes = homes or [None] * len(urls)
    displaced = []
    for i, url in enumerate(urls):
        try:
            m = _connect(url)
        except OSError as exc:
            return f"vehicle {i + 1}: cannot connect ({exc})", displaced
        try:
            why, away = _vehicle_dirty(m, i + 1, homes[i], flavour, time.monotonic() + timeout_s)
        finally:
            m.close()
        if why:
            return f"vehicle {i + 1}: {why}", displaced
        if away:
            displaced.append(f"vehicle {i + 1}: {away}")
    return "", displaced


def _signed(msg) -> bool:
    try:
        return bool(msg.get_header().incompat_flags & 0x01)  # MAVLINK_IFLAG_SIGNED
    except AttributeError:
        return False


def _vehicle_dirty(m, sysid: int, home: tuple[float, float, float] | None, flavour: str,
                   deadline: float) -> tuple[str, str]:
    """(why it needs a restart or "", where it stands if not at home or "")."""
    hb = pos = None
    next_ask = 0.0
    while hb is None or pos is None:
        now = time.monotonic()
        if now > deadline:
            return ("no heartbeat" if hb is None else "no position"), ""
        if now >= next_ask:
            m.mav.heartbeat_send(6, 8, 0, 0, 4)
            _set_interval(m, 33, 500_000)  # GLOBAL_POSITION_INT
            next_ask = now + 1.0
        msg = m.recv_match(type=["HEARTBEAT", "GLOBAL_POSITION_INT"], blocking=True, timeout=0.5)
        if msg is None or msg.get_srcComponent() != 1:
            continue
        if msg.get_type() == "HEARTBEAT" and hb is None and msg.autopilot in (3, 12):
            hb, sysid = msg, msg.get_srcSystem()  # the vehicle on this link (the rigs: i + 1)
        elif msg.get_type() == "HEARTBEAT" and msg.get_srcSystem() == sysid:
            hb = msg
        elif msg.get_type() == "GLOBAL_POSITION_INT" and hb is not None and msg.get_srcSystem() == sysid:
            pos = msg
    if _signed(hb):
        return "signs its messages (a signing key is stored)", ""
    if flavour == "ardupilot":
        _set_interval(m, 33, 0)
    if hb.base_mode & 128:
        return "armed", ""
    if abs(pos.relative_alt * 1e-3) > GROUND_TOL_M:
        return f"{pos.relative_alt * 1e-3:.1f} m above its home", ""
    for mt in (0, 1, 2):  # mission, fence, rally
        m.mav.mission_clear_all_send(sysid, 1, mt)
        ack = m.recv_match(type="MISSION_ACK", blocking=True, timeout=3.0)
        if ack is None or ack.type != 0:
            return f"clearing mission type {mt} answered {getattr(ack, 'type', 'nothing')}", ""
    d = _distance_m((pos.lat * 1e-7, pos.lon * 1e-7), home[:2]) if home is not None else 0.0
    return "", (f"{d:.1f} m from its home" if d > HOME_TOL_M else "")


# ------------------------------------------------------------------------------ both rigs
class Rigs:
    """The session's rigs, started lazily per flavour, stopped by :meth:`stop_all`."""

    def __init__(self, folder: str | os.PathLike, *, run_root: str | os.PathLike | None = None,
                 homes: list[tuple[float, float, float]] | None = None, only: tuple[str, ...] = FLAVOURS):
        self.folder = Path(folder).expanduser().resolve()
        uid = os.getuid() if hasattr(os, "getuid") else 0
        self.run_root = Path(run_root) if run_root else Path(tempfile.gettempdir()) / f"gcs-sitl-rigs-{uid}"
        self.scratch = Path(tempfile.mkdtemp(prefix="gcs-sitl-fixed-"))
        self.homes = homes or plan_homes()
        self.only = tuple(only)  # the flavours to start (the others are "not available")
        self._rigs: dict[str, Rig] = {}
        self._threads: dict[str, threading.Thread] = {}
        self._errors: dict[str, str] = {}
        self._lock = threading.Lock()
        self.notes: list[str] = []
        atexit.register(self.stop_all)

    def available(self, flavour: str) -> str:
        """"" if this flavour's rig exists in the folder, else why not."""
        d = self.folder / flavour
        if flavour not in self.only:
            return f"{flavour} rig not asked for"
        if not (d / "start.sh").is_file() or not (d / "stop.sh").is_file():
            return f"no {flavour} rig in {self.folder} (want {d}/start.sh and stop.sh)"
        return ""

    def rig(self, flavour: str) -> Rig:
        """The started rig of ``flavour`` (RigError if it cannot be started, and the same error
        again for later tests without trying again).  The first call starts every available rig at
        once, in the background (ArduCopter takes ~40 s to become armable, PX4 ~5 s)."""
        with self._lock:
            if not self._threads:
                for f in FLAVOURS:
                    if not self.available(f):
                        t = threading.Thread(target=self._start, args=(f,), name=f"start {f} rig", daemon=True)
                        self._threads[f] = t
                        t.start()
            t = self._threads.get(flavour)
        if t is None:
            raise RigError(self.available(flavour))
        t.join(START_TIMEOUT_S + ARDUPILOT_READY_S + 120)
        if flavour in self._errors:
            raise RigError(self._errors[flavour])
        r = self._rigs.get(flavour)
        if r is None or not r.started:
            raise RigError(f"{flavour} rig: not started (start still running after its deadline?)")
        return r

    def _start(self, flavour: str) -> None:
        try:
            root, n_fixed = fixed_rig(self.folder / flavour, self.scratch)
            if n_fixed:
                self.notes.append(f"{flavour} rig: {n_fixed} flattened symlinks restored in a copy at {root}")
            r = Rig(flavour=flavour, root=root, run_dir=self.run_root / flavour, homes=self.homes)
            self._rigs[flavour] = r
            r.start()
            os.environ[URL_ENV[flavour]] = ",".join(r.urls())
        except Exception as exc:  # noqa: BLE001 - every test of that flavour reports it
            self._errors[flavour] = str(exc) if isinstance(exc, RigError) else f"{flavour} rig: {exc!r}"

    def started(self) -> list[Rig]:
        return [r for r in self._rigs.values() if r.started]

    def stop_all(self) -> None:
        for r in list(self._rigs.values()):
            r.stop()
        for flavour in self._rigs:
            os.environ.pop(URL_ENV[flavour], None)
        if self.scratch.exists():
            _rmtree(self.scratch)

    def summary(self) -> str:
        parts = []
        for f, r in self._rigs.items():
            times = ", ".join(f"{s:.0f} s" for s in r.start_s)
            parts.append(f"{f}: {r.starts} start(s) ({times})")
        parts += [f"{f}: {e.splitlines()[0]}" for f, e in self._errors.items()]
        return "; ".join(parts)


def install_signal_stop(rigs: Rigs) -> None:
    """SIGTERM / SIGHUP stop the rigs too (then the default action); Ctrl-C reaches the
    session's finalizers as KeyboardInterrupt."""
    for sig in (signal.SIGTERM, signal.SIGHUP):
        prev = signal.getsignal(sig)

        def handler(signum, frame, _prev=prev):
            rigs.stop_all()
            if callable(_prev):
                _prev(signum, frame)
            else:
                raise SystemExit(128 + signum)

        try:
            signal.signal(sig, handler)
        except ValueError:  # not the main thread
            pass


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m tests.sitl.rigs", description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", help="the rigs' folder (../shared/sitl)")
    ap.add_argument("--only", choices=FLAVOURS, action="append", help="start only this rig (repeatable)")
    args = ap.parse_args(argv)
    rigs = Rigs(args.folder, only=tuple(args.only or FLAVOURS))
    install_signal_stop(rigs)
    try:
        for f in rigs.only:
            t0 = time.monotonic()
            r = rigs.rig(f)
            print(f"{URL_ENV[f]}={','.join(r.urls())}   # ready in {time.monotonic() - t0:.0f} s", flush=True)
        for note in rigs.notes:
            print(note, flush=True)
        print("running; Ctrl-C stops them", flush=True)
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        return 130
    except RigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    finally:
        rigs.stop_all()


if __name__ == "__main__":
    sys.exit(main())
