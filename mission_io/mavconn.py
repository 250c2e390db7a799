"""A small pymavlink connection for the mission protocol: MAVLink 2, our own GCS heartbeat,
autopilots learned from their heartbeats, and per-vehicle mailboxes.

One :class:`MavConn` wraps one pymavlink ``mavlink_connection``.  A receiver thread reads every
packet and

* records each autopilot heartbeat (source sysid, compid, MAV_AUTOPILOT, MAV_TYPE), and
* posts the mission-protocol messages (``MISSION_*``, ``COMMAND_ACK``, ``AUTOPILOT_VERSION``)
  that come from a vehicle and are addressed to us (``target_system`` is our sysid or 0,
  ``target_component`` our compid or 0) to that vehicle's mailbox.

So one link can carry several vehicles (one UDP port shared by several sysids, as PX4 SITL
instances do on 14550) and transfers to different vehicles can run at the same time from
different threads.  A heartbeat thread sends our GCS HEARTBEAT at 1 Hz (ArduPilot sends nothing
but heartbeats to a GCS that stays silent).  Every wait takes a timeout.
"""

from __future__ import annotations

import logging
import os
import queue
import threading
import time
from dataclasses import dataclass
from typing import Any, Iterator
from contextlib import contextmanager

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402

from gcs_planner.errors import LinkError, LinkTimeout  # noqa: E402
from gcs_planner.link import signing as sg  # noqa: E402
from gcs_planner.link.url import ConnectionUrl, Transport, parse_url  # noqa: E402

if mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":  # pymavlink imported before MAVLINK20 was set
    os.environ["MAVLINK20"] = "1"
    mavutil.set_dialect("common")

log = logging.getLogger(__name__)

mavlink = mavutil.mavlink

GCS_SYSID = 255  # our source system id (the usual GCS value)
GCS_COMPID = mavlink.MAV_COMP_ID_MISSIONPLANNER  # 190, our source component id

_MAILBOX_TYPES = frozenset({
    "MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK", "MISSION_COUNT", "MISSION_ITEM_INT",
    "MISSION_ITEM", "COMMAND_ACK", "AUTOPILOT_VERSION", "HOME_POSITION", "STATUSTEXT",
})


@dataclass(frozen=True, slots=True, kw_only=True)
class AutopilotInfo:
    """What a vehicle's HEARTBEAT told us."""

    sysid: int  # source system id
    compid: int  # source component id (1 for an autopilot)
    autopilot: int  # MAV_AUTOPILOT (3 ArduPilot, 12 PX4, 0 generic)
    vehicle_type: int  # MAV_TYPE
    last_seen_s: float  # time.monotonic() of the latest heartbeat [s]
    base_mode: int = 0  # HEARTBEAT base_mode (128: armed)

    @property
    def is_ardupilot(self) -> bool:
        return self.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


class MavConn:
    """One MAVLink link (pymavlink) shared by any number of vehicles.

    Use as a context manager::

        with MavConn("udpin://127.0.0.1:14550") as link:
            info = link.wait_autopilot(2, timeout_s=5)
            with link.mailbox(2) as box:
                link.send(link.mav.mission_request_list_encode(2, info.compid, 0))
                msg = box.get(timeout_s=1.5)   # None on timeout
    """

    def __init__(self, url: ConnectionUrl | str, *, gcs_sysid: int = GCS_SYSID,
                 gcs_compid: int = GCS_COMPID, heartbeat_period_s: float = 1.0,
                 signing: sg.SigningConfig | None = None):
        self.url = parse_url(url) if isinstance(url, str) else url
        self.gcs_sysid = gcs_sysid
        self.gcs_compid = gcs_compid
        self.heartbeat_period_s = heartbeat_period_s
        self._conn: Any = None
        self._send_lock = threading.Lock()
        self._state_lock = threading.Lock()
        self._hb_cond = threading.Condition(self._state_lock)
        self._autopilots: dict[int, AutopilotInfo] = {}
        self._boxes: dict[int, queue.Queue] = {}
        self._box_locks: dict[int, threading.Lock] = {}
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.rx_count = 0  # packets parsed [count]
        self.dead_reason: str | None = None  # set when the link is known to be gone
        self.cache: dict[str, Any] = {}  # per-link memo for callers (e.g. vehicle capabilities)
        self.signing = signing  # MAVLink 2 signing (gcs_planner.link.signing); None: unsigned
        self.verifier: sg.Verifier | None = None  # set on open when signing
        self._signed_by: set[int] = set()  # without a key: autopilots heard signing their HEARTBEAT

    # ----------------------------------------------------------------------------- lifecycle
    def open(self) -> "MavConn":
        """Open the socket and start the receiver and heartbeat threads; LinkError on failure."""
        u = self.url
        kwargs: dict[str, Any] = dict(source_system=self.gcs_sysid, source_component=self.gcs_compid,
                                      autoreconnect=False)
        if u.transport is Transport.SERIAL:
            kwargs["baud"] = u.baud
        try:
            self._conn = mavutil.mavlink_connection(u.pymavlink(), **kwargs)
        except (OSError, ValueError) as exc:
            raise LinkError(f"cannot open {u}: {exc}") from None
        except ImportError as exc:  # pymavlink's serial ports need pyserial (a dependency of ours)
            raise LinkError(f"cannot open {u}: {exc} (pip install pyserial)") from None
        if self.signing is not None:
            self.verifier = sg.install(self._conn.mav, self.signing)
        _guard_udp_clients(self._conn)
        if hasattr(self._conn, "handle_eof"):  # TCP: pymavlink would print "EOF on TCP socket" forever
            self._conn.handle_eof = lambda: self._peer_gone("the peer closed the TCP connection")
            self._conn.handle_disconnect = lambda: self._peer_gone("the TCP connection was reset")
        self.dead_reason = None
        self._stop.clear()
        for target, name in ((self._rx_loop, "rx"), (self._hb_loop, "hb")):
            t = threading.Thread(target=target, name=f"mavconn-{name}-{u.port}", daemon=True)
            t.start()
            self._threads.append(t)
        return self

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        self._threads.clear()
        if self._conn is not None:
            try:
                self._conn.close()
            except OSError:  # pragma: no cover - closing a dead socket
                pass
            self._conn = None

    def __enter__(self) -> "MavConn":
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ----------------------------------------------------------------------------- sending
    @property
    def mav(self) -> Any:
        """The pymavlink ``MAVLink`` object: use its ``*_encode`` methods to build messages."""
        if self._conn is None:
            raise LinkError(f"{self.url}: link is not open")
        return self._conn.mav

    def send(self, msg: Any) -> None:
        """Pack and send one message (thread-safe)."""
        if self._conn is None:
            raise LinkError(f"{self.url}: link is not open")
        with self._send_lock:
            try:
                self._conn.mav.send(msg)
            except OSError as exc:
                raise LinkError(f"{self.url}: send failed: {exc}") from None

    # ----------------------------------------------------------------------------- vehicles
    def autopilots(self) -> dict[int, AutopilotInfo]:
        """Autopilots heard so far, by sysid."""
        with self._state_lock:
            return dict(self._autopilots)

    def wait_autopilot(self, sysid: int | None = None, *, timeout_s: float = 5.0) -> AutopilotInfo:
        """Wait for a heartbeat from autopilot ``sysid`` (any autopilot if None); LinkTimeout."""
        deadline = time.monotonic() + timeout_s
        with self._hb_cond:
            while True:
                self.check_alive()
                problem = self.signing_problem(sysid)
                if problem:
                    raise LinkError(problem)
                if sysid is None and self._autopilots:
                    return min(self._autopilots.values(), key=lambda a: a.sysid)
                if sysid is not None and sysid in self._autopilots:
                    return self._autopilots[sysid]
                left = deadline - time.monotonic()
                if left <= 0:
                    heard = sorted(self._autopilots) or "none"
                    who = f"sysid {sysid}" if sysid is not None else "any autopilot"
                    raise LinkTimeout(f"{self.url}: no heartbeat from {who} within {timeout_s:.1f} s "
                                      f"(autopilots heard: {heard})")
                self._hb_cond.wait(timeout=min(left, 0.2))

    def wait_autopilots(self, n: int, *, timeout_s: float = 5.0) -> dict[int, AutopilotInfo]:
        """Wait until at least ``n`` distinct autopilots were heard; LinkTimeout."""
        deadline = time.monotonic() + timeout_s
        with self._hb_cond:
            while len(self._autopilots) < n:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise LinkTimeout(f"{self.url}: heard {len(self._autopilots)} autopilot(s) "
                                      f"{sorted(self._autopilots)} within {timeout_s:.1f} s, expected {n}")
                self._hb_cond.wait(timeout=min(left, 0.2))
            return dict(self._autopilots)

    @contextmanager
    def mailbox(self, sysid: int) -> Iterator["Mailbox"]:
        """Exclusive access to the messages vehicle ``sysid`` addresses to us (one transfer at a
        time per vehicle; a second caller waits).  The box starts empty."""
        with self._state_lock:
            lock = self._box_locks.setdefault(sysid, threading.Lock())
        with lock:
            q: queue.Queue = queue.Queue()
            with self._state_lock:
                self._boxes[sysid] = q
            try:
                yield Mailbox(q, self)
            finally:
                with self._state_lock:
                    self._boxes.pop(sysid, None)

    def signing_problem(self, sysid: int | None = None) -> str | None:
        """Why vehicle ``sysid`` (None: any) cannot be talked to: it signs and we have no key, or
        the signing check dropped everything it sent (another key, unsigned)."""
        if self.verifier is None:
            signed = sorted(self._signed_by) if sysid is None else [sysid] if sysid in self._signed_by else []
            return sg.unsigned_problem(signed[0]) if signed else None
        ver = self.verifier
        for s in ([sysid] if sysid is not None else ver.sysids()):
            problem = ver.problem(s)
            if problem:
                return problem
        return None

    def signing_counts(self) -> sg.SigningCounts | None:
        """Incoming messages by signing verdict (None without a key)."""
        return None if self.verifier is None else self.verifier.counts()

    def check_alive(self) -> None:
        """LinkError if the link is known to be gone (TCP peer closed)."""
        if self.dead_reason is not None:
            raise LinkError(f"{self.url}: {self.dead_reason}")

    # ----------------------------------------------------------------------------- threads
    def _peer_gone(self, reason: str) -> None:
        self.dead_reason = reason
        raise _PeerGone(reason)

    def _rx_loop(self) -> None:
        conn = self._conn
        while not self._stop.is_set():
            try:
                msg = conn.recv_match(blocking=True, timeout=0.1)
            except _PeerGone:
                log.warning("%s: %s", self.url, self.dead_reason)
                with self._hb_cond:
                    self._hb_cond.notify_all()
                return
            except mavlink.MAVError as exc:  # dropped by the signing check (counted) or malformed
                log.debug("%s: %s", self.url, exc)
                continue
            except (OSError, ValueError) as exc:  # a dead socket: log once per second at most
                log.debug("%s: receive error: %s", self.url, exc)
                time.sleep(0.1)
                continue
            if msg is None:
                continue
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                continue
            self.rx_count += 1
            src = msg.get_srcSystem()
            if mtype == "HEARTBEAT":
                if msg.type != mavlink.MAV_TYPE_GCS and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
                    if self.verifier is None and sg.is_signed_frame(msg):
                        self._signed_by.add(src)
                    info = AutopilotInfo(sysid=src, compid=msg.get_srcComponent(), autopilot=msg.autopilot,
                                         vehicle_type=msg.type, last_seen_s=time.monotonic(),
                                         base_mode=int(msg.base_mode))
                    with self._hb_cond:
                        self._autopilots[src] = info
                        self._hb_cond.notify_all()
                continue
            if mtype not in _MAILBOX_TYPES:
                continue
            tsys = getattr(msg, "target_system", 0)
            tcomp = getattr(msg, "target_component", 0)
            if tsys not in (0, self.gcs_sysid) or tcomp not in (0, self.gcs_compid):
                continue
            with self._state_lock:
                box = self._boxes.get(src)
            if box is not None:
                box.put(msg)

    def _hb_loop(self) -> None:
        while not self._stop.is_set():
            try:
                with self._send_lock:
                    sg.refresh_timestamp(self._conn.mav)
                self.send(self._conn.mav.heartbeat_encode(
                    mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE))
            except LinkError as exc:
                log.debug("%s: heartbeat not sent: %s", self.url, exc)
            self._stop.wait(self.heartbeat_period_s)


class _PeerGone(Exception):
    """Raised inside pymavlink's receive path when a TCP peer went away."""


class Mailbox:
    """The messages one vehicle sent to us during one transfer, oldest first."""

    def __init__(self, q: queue.Queue, link: MavConn):
        self._q = q
        self._link = link

    def get(self, *, timeout_s: float) -> Any | None:
        """The next message, or None after ``timeout_s``; LinkError if the link is gone."""
        self._link.check_alive()
        try:
            return self._q.get(timeout=max(timeout_s, 0.0))
        except queue.Empty:
            self._link.check_alive()
            return None

    def drain(self) -> int:
        """Drop everything queued; returns how many messages were dropped."""
        n = 0
        while True:
            try:
                self._q.get_nowait()
                n += 1
            except queue.Empty:
                return n


class _SnapshotSet(set):
    """A set whose iteration walks a copy (taken atomically, in C, under the GIL)."""

    def __iter__(self):
        return iter(set.copy(self))


def _guard_udp_clients(conn: Any) -> None:
    """pymavlink's ``udpin`` socket (``mavudp``, 2.4.4x and later) remembers every address it hears
    from in ``conn.clients`` (added by ``recv``) and ``write`` iterates over that set: with our
    receiver thread reading while another thread sends, a new sender's first packet raised
    "Set changed size during iteration" in the sending thread (seen under hostile frames from a
    second address).  Iterating a snapshot makes the send side safe; nothing else changes."""
    clients = getattr(conn, "clients", None)
    if isinstance(clients, set) and not isinstance(clients, _SnapshotSet):
        conn.clients = _SnapshotSet(clients)
