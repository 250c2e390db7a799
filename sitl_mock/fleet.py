"""`MockFleet`: N mock autopilots on 127.0.0.1, driven by one selector loop in one thread.

Networking as PX4 SITL: vehicle i owns a UDP socket (ephemeral port) and sends to
127.0.0.1:(base_port + i), where the client listens (``udpin``); it answers to the address
packets come from.  An optional shared GCS link (one socket, all sysids, like PX4's 14550)
sends to 127.0.0.1:gcs_port and dispatches received packets by ``target_system`` (0 = all).
An optional ground ADS-B receiver (``adsb_port``: its own socket and sysid, HEARTBEAT as
MAV_TYPE_ADSB / MAV_AUTOPILOT_INVALID) sends the traffic to 127.0.0.1:adsb_port; without it the
vehicles forward the traffic on their own links, as an autopilot with a receiver does.

Each loop tick (``physics_hz``) asks every vehicle for its velocity command, advances all of
them at once with :func:`gcs_planner.dwa.vehicle_model.step` ((N, 3) arrays), then sends what is due
(heartbeats, telemetry streams, traffic).  Faults (loss, duplication, reordering, latency, outage) are
applied per vehicle in :meth:`MockFleet.send` and on receive.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
import os
import selectors
import socket
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402
from pymavlink.generator.mavcrc import x25crc  # noqa: E402

from gcs_planner import geo  # noqa: E402
from gcs_planner.clock import REAL_CLOCK, Clock  # noqa: E402
from gcs_planner.errors import ConfigError, LinkError, LinkTimeout  # noqa: E402
from gcs_planner.plan import GeoOrigin  # noqa: E402
from gcs_planner.dwa.vehicle_model import MultirotorLimits, step  # noqa: E402
from gcs_planner.link.signing import SigningCounts, Verifier, next_link_id, sign_outgoing  # noqa: E402
from sitl_mock.modes import Flavour  # noqa: E402
from sitl_mock.signing import checks  # noqa: E402
from sitl_mock.traffic_feed import (RECEIVER_AUTOPILOT, RECEIVER_COMPID, RECEIVER_SYSID,  # noqa: E402
                                    RECEIVER_TYPE, AdsbReporter, ReceiverModel)
from sitl_mock.vehicle import MockVehicle  # noqa: E402

log = logging.getLogger(__name__)

DEFAULT_HOME = (47.397742, 8.545594, 488.0)  # PX4 SITL's default home (Zurich)
HOME_SPACING_M = 3.0  # default homes: a row to the east, this far apart [m]
HOST = "127.0.0.1"


def _mav_factory(sysid: int) -> mavlink2.MAVLink:
    return mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=1)


class Link:
    """One UDP socket of the fleet: a vehicle's own link or the shared GCS link."""

    def __init__(self, name: str, sock: socket.socket, default_dest: tuple[str, int],
                 vehicles: dict[int, MockVehicle], kind: str = "vehicle"):
        self.name = name
        self.kind = kind  # "vehicle" (a vehicle's own link: PX4's API link), "gcs" (the shared link), "adsb"
        self.sock = sock
        self.default_dest = default_dest
        self.peer: tuple[str, int] | None = None
        self.vehicles = vehicles
        self.shared = len(vehicles) != 1
        self.parser = mavlink2.MAVLink(None)
        self.parser.robust_parsing = True
        self.packers = {sid: _mav_factory(sid) for sid in vehicles}
        self.rx_packets = 0
        self.tx_packets = 0
        self.link_id = next_link_id()  # MAVLink 2 signing link id of this socket
        self._frames: dict[tuple[int, int], tuple[Any, bytes]] = {}  # (sysid, msg id) -> (message, last frame)

    @property
    def local_port(self) -> int:
        return self.sock.getsockname()[1]

    def dest(self) -> tuple[str, int]:
        return self.peer or self.default_dest

    def frame(self, sysid: int, msg, p: mavlink2.MAVLink) -> bytes:
        """``msg`` packed (unsigned) by ``p``: the same message object sent again on this link
        (telemetry.FILLER, re-sent between rebuilds) only gets its sequence number and CRC redone."""
        key = (sysid, msg.get_msgId())
        got = self._frames.get(key)
        if got is not None and got[0] is msg and got[1][0] == 0xFD:
            buf = bytearray(got[1])
            buf[4] = p.seq
            crc = x25crc(bytes(buf[1:-2]))
            crc.accumulate(bytes((msg.crc_extra,)))
            buf[-2:] = crc.crc.to_bytes(2, "little")
            return bytes(buf)
        buf = msg.pack(p)
        self._frames[key] = (msg, buf)
        return buf

    def packer(self, sysid: int) -> mavlink2.MAVLink:
        p = self.packers.get(sysid)
        if p is None:
            p = self.packers[sysid] = _mav_factory(sysid)
        return p


def default_homes(n: int) -> list[tuple[float, float, float]]:
    """``n`` homes in a row to the east of PX4's default home, HOME_SPACING_M apart."""
    o = GeoOrigin(lat_deg=DEFAULT_HOME[0], lon_deg=DEFAULT_HOME[1], alt_m=DEFAULT_HOME[2])
    enu = np.zeros((n, 3))
    enu[:, 0] = np.arange(n) * HOME_SPACING_M
    g = geo.enu_to_geodetic(enu, o).reshape(n, 3)
    return [(float(a), float(b), float(c)) for a, b, c in g]


TRAFFIC_CLOCKS = ("start", "motion")
MOTION_SPEED_MPS = 0.5  # horizontal speed that starts a "motion" traffic clock [m/s]


class MockFleet:
    """A fleet of mock autopilots.  Use as a context manager (or :meth:`start` / :meth:`close`).

    Parameters: ``n_vehicles``; ``flavour`` ("px4" / "ardupilot" / :class:`Flavour`);
    ``base_port`` (vehicle i sends to 127.0.0.1:base_port + i); ``gcs_port`` (optional shared
    link); ``homes`` (list of (lat_deg, lon_deg, alt_amsl_m), default a row near PX4's home);
    ``sysid_base`` (vehicle i has sysid sysid_base + i); ``arm_delay_s`` (arming refused this
    long after boot; default 0 for PX4, 3 s for ArduPilot); ``clock`` (a :class:`gcs_planner.clock.Clock`,
    default real time: the fleet's time base - physics, ``physics_hz``, telemetry rates, heartbeats,
    arm delays, setpoint timeouts, link faults, the time stamps it keeps; a ``ScaledClock`` shared
    with the links and the live loop flies a test faster than real time; the mission protocol's
    retries stay on the wall clock, as a ground station's timeouts are); ``speedup`` (motion
    only: simulated seconds of motion per clock second, everything else on the clock); ``traffic`` (a
    :class:`gcs_planner.dwa.traffic.Traffic` or a TOML path: broadcast as ADSB_VEHICLE);
    ``rate_hz`` (GLOBAL_POSITION_INT, LOCAL_POSITION_NED and ATTITUDE at this rate on every link;
    default: PX4's measured rates per link, :mod:`sitl_mock.telemetry`); ``limits`` (MultirotorLimits);
    ``relay_peers`` (forward each vehicle's GLOBAL_POSITION_INT on the other vehicles' links);
    ``seed`` (fault and report-loss randomness); ``physics_hz`` (loop rate); the traffic as a real
    receiver delivers it (:mod:`sitl_mock.traffic_feed`): ``adsb_rate_hz`` (reports per aircraft
    and second, default 1), ``adsb_tslc_s`` (each report this old, default 1 s), ``adsb_loss``
    (fraction of reports dropped at random), ``adsb_port`` (a separate ground receiver sending to
    127.0.0.1:adsb_port as system ``adsb_sysid``, component ``adsb_compid`` (156), with a HEARTBEAT
    at 1 Hz unless ``adsb_heartbeat`` is False (a hand-made bridge may send none); the vehicles then
    forward no traffic);
    ``traffic_clock``: when traffic time 0 is, ``"start"`` (the fleet's start, default) or
    ``"motion"`` (the first moment any vehicle flies horizontally faster than
    :data:`MOTION_SPEED_MPS`: the synchronized start of a mission, after the vertical take-off;
    until then the obstacles are broadcast at their t = 0 state).  :attr:`traffic_time_s`.
    ``signing_key`` (32 bytes: every vehicle signs what it sends and drops unsigned, wrongly
    signed and replayed messages, :mod:`sitl_mock.signing`; counted, :meth:`signing_counts`),
    ``allow_unsigned`` (with a key: act on unsigned messages too, counted).  ``airborne_m``: every
    vehicle starts flying, armed, that high above its home, holding (PX4 HOLD, ArduCopter BRAKE:
    as after a flight that ended in a hold; :meth:`MockVehicle.place_airborne` per vehicle).
    """

    def __init__(self, n_vehicles: int = 3, flavour: Flavour | str = Flavour.PX4, *,
                 base_port: int = 14540, gcs_port: int | None = None,
                 homes: Sequence[tuple[float, float, float]] | None = None, sysid_base: int = 1,
                 arm_delay_s: float | None = None, speedup: float = 1.0, traffic: Any = None,
                 rate_hz: float | None = None, limits: MultirotorLimits | None = None,
                 relay_peers: bool = True, seed: int = 0, physics_hz: float = 50.0,
                 adsb_rate_hz: float = 1.0, traffic_clock: str = "start", adsb_tslc_s: float = 1.0,
                 adsb_loss: float = 0.0, adsb_port: int | None = None,
                 adsb_sysid: int = RECEIVER_SYSID, adsb_heartbeat: bool = True,
                 adsb_compid: int = RECEIVER_COMPID, signing_key: bytes | None = None,
                 allow_unsigned: bool = False, airborne_m: float | None = None, clock: Clock = REAL_CLOCK):
        try:
            self.flavour = Flavour.parse(flavour)
        except ValueError as exc:
            raise ConfigError(str(exc), field="flavour") from None
        if not 1 <= n_vehicles <= 250:
            raise ConfigError(f"n_vehicles must be 1..250, got {n_vehicles}", field="vehicles")
        if not (1 <= sysid_base and sysid_base + n_vehicles - 1 <= 254):
            raise ConfigError("sysids must stay within 1..254", field="sysid_base")
        if not (1024 <= base_port and base_port + n_vehicles - 1 <= 65535):
            raise ConfigError(f"base_port {base_port} out of range", field="base_port")
        if gcs_port is not None and not 1024 <= gcs_port <= 65535:
            raise ConfigError(f"gcs_port {gcs_port} out of range", field="gcs_port")
        if adsb_port is not None and not 1024 <= adsb_port <= 65535:
            raise ConfigError(f"adsb_port {adsb_port} out of range", field="adsb_port")
        if not 1 <= adsb_sysid <= 254 or sysid_base <= adsb_sysid < sysid_base + n_vehicles:
            raise ConfigError(f"adsb_sysid {adsb_sysid} must be 1..254 and no vehicle's sysid", field="adsb_sysid")
        self.adsb_model = ReceiverModel(rate_hz=adsb_rate_hz, tslc_s=adsb_tslc_s, loss=adsb_loss)
        if not 0 <= adsb_compid <= 255:
            raise ConfigError(f"adsb_compid {adsb_compid} must be 0..255", field="adsb_compid")
        self.adsb_port = adsb_port
        self.adsb_sysid = adsb_sysid
        self.adsb_heartbeat = bool(adsb_heartbeat)
        self.adsb_compid = int(adsb_compid)
        if speedup <= 0:
            raise ConfigError("speedup must be > 0", field="speedup")
        if homes is not None and len(homes) != n_vehicles:
            raise ConfigError(f"{len(homes)} homes for {n_vehicles} vehicles", field="homes")
        if traffic_clock not in TRAFFIC_CLOCKS:
            raise ConfigError(f"traffic_clock must be one of {', '.join(TRAFFIC_CLOCKS)}, got {traffic_clock!r}",
                              field="traffic_clock")
        self.traffic_clock = traffic_clock
        self.clock = clock
        self.traffic_t0_s: float | None = 0.0 if traffic_clock == "start" else None  # sim time of traffic t = 0
        self.n = n_vehicles
        self.base_port = base_port
        self.gcs_port = gcs_port
        self.sysid_base = sysid_base
        self.speedup = float(speedup)
        self.rate_hz = float(rate_hz) if rate_hz else None  # None: PX4's measured rates per link
        self.limits = limits or MultirotorLimits()
        self.relay_peers = relay_peers
        self.physics_hz = float(physics_hz)
        self.adsb_rate_hz = float(adsb_rate_hz)
        self.adsb_link: Link | None = None  # the ground receiver's socket (adsb_port)
        if arm_delay_s is None:
            arm_delay_s = 0.0 if self.flavour is Flavour.PX4 else 3.0
        homes = list(homes) if homes is not None else default_homes(n_vehicles)
        self._rng = np.random.default_rng(seed)
        rngs = self._rng.spawn(n_vehicles)
        self.adsb = AdsbReporter(self.adsb_model, self._rng.spawn(1)[0])
        self._next_receiver_hb = 0.0
        self._lock = threading.RLock()
        self.sim_time = 0.0  # simulated seconds since start
        self.vehicles: list[MockVehicle] = [
            MockVehicle(fleet=self, sysid=sysid_base + i, flavour=self.flavour, home=homes[i],
                        limits=self.limits, arm_delay_s=arm_delay_s, rate_hz=self.rate_hz,
                        rng=rngs[i], mav_factory=_mav_factory)
            for i in range(n_vehicles)
        ]
        self._by_sysid = {v.sysid: v for v in self.vehicles}
        if signing_key is not None and len(signing_key) != 32:
            raise ConfigError(f"signing_key must have 32 bytes, got {len(signing_key)}", field="signing_key")
        self.signing_key = signing_key
        self.allow_unsigned = allow_unsigned
        for v in self.vehicles:
            v.signing = Verifier(signing_key, allow_unsigned=allow_unsigned) if signing_key else None
        self.traffic = self._load_traffic(traffic)
        if airborne_m is not None:
            if not (math.isfinite(airborne_m) and airborne_m > 0.5):
                raise ConfigError(f"must be > 0.5 m, got {airborne_m:g}", field="airborne")
            for v in self.vehicles:
                v.place_airborne(float(airborne_m))
        self.links: list[Link] = []
        self.gcs_link: Link | None = None
        self._sel: selectors.BaseSelector | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._delayed: list[tuple[float, int, Callable[[], None]]] = []
        self._seq = itertools.count()
        self.loop_error: BaseException | None = None
        self.errors: list[BaseException] = []  # exceptions raised while handling messages
        self.ticks = 0

    @property
    def traffic_time_s(self) -> float:
        """The traffic clock [s]: simulated seconds since its start (see ``traffic_clock``); 0
        until it has started."""
        t0 = self.traffic_t0_s
        return 0.0 if t0 is None else self.sim_time - t0

    # ------------------------------------------------------------------ lifecycle
    def _load_traffic(self, traffic: Any):
        if traffic is None:
            return None
        if isinstance(traffic, (str, Path)):
            from gcs_planner.dwa.traffic import load_traffic
            return load_traffic(traffic, origin=self.vehicles[0].origin)
        return traffic

    def start(self) -> "MockFleet":
        if self._thread is not None:
            return self
        self._sel = selectors.DefaultSelector()
        try:
            for i, v in enumerate(self.vehicles):
                link = Link(f"vehicle{v.sysid}", self._socket(), (HOST, self.base_port + i),
                            {v.sysid: v})
                v.links.append(link)
                self.links.append(link)
            if self.gcs_port is not None:
                link = Link("gcs", self._socket(), (HOST, self.gcs_port), dict(self._by_sysid), kind="gcs")
                for v in self.vehicles:
                    v.links.append(link)
                self.links.append(link)
                self.gcs_link = link
            if self.adsb_port is not None:
                self.adsb_link = Link("adsb receiver", self._socket(), (HOST, self.adsb_port), {}, kind="adsb")
                self.adsb_link.packers[self.adsb_sysid] = mavlink2.MAVLink(None, srcSystem=self.adsb_sysid,
                                                                           srcComponent=self.adsb_compid)
        except OSError as exc:
            self._close_sockets()
            raise LinkError(f"mock fleet: cannot open UDP sockets: {exc}") from exc
        for link in self.links + ([self.adsb_link] if self.adsb_link is not None else []):
            self._sel.register(link.sock, selectors.EVENT_READ, link)  # the receiver's: drained, ignored
        now = self.clock.now_s()
        for v in self.vehicles:
            v.boot_s = now
            v.mode_history[0] = (now, v.mode)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="sitl_mock", daemon=True)
        self._thread.start()
        return self

    def _socket(self) -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        s.bind((HOST, 0))
        s.setblocking(False)
        return s

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self._close_sockets()

    def _close_sockets(self) -> None:
        if self._sel is not None:
            self._sel.close()
            self._sel = None
        for link in self.links:
            link.sock.close()
        self.links.clear()
        if self.adsb_link is not None:
            self.adsb_link.sock.close()
            self.adsb_link = None
        for v in self.vehicles:
            v.links.clear()
        self.gcs_link = None

    def __enter__(self) -> "MockFleet":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ public accessors
    @property
    def sysids(self) -> list[int]:
        return [v.sysid for v in self.vehicles]

    def vehicle(self, sysid: int) -> MockVehicle:
        try:
            return self._by_sysid[sysid]
        except KeyError:
            raise KeyError(f"no mock vehicle with sysid {sysid} (have {self.sysids})") from None

    def port(self, sysid: int) -> int:
        """The UDP port the client of vehicle ``sysid`` listens on."""
        self.vehicle(sysid)
        return self.base_port + (sysid - self.sysid_base)

    def url(self, sysid: int) -> str:
        """Connection string for a client of vehicle ``sysid`` (MAVSDK style, ``udpin``)."""
        return f"udpin://{HOST}:{self.port(sysid)}"

    def gcs_url(self) -> str | None:
        return None if self.gcs_port is None else f"udpin://{HOST}:{self.gcs_port}"

    def adsb_url(self) -> str | None:
        """Connection string for a client of the ground ADS-B receiver (None without ``adsb_port``)."""
        return None if self.adsb_port is None else f"udpin://{HOST}:{self.adsb_port}"

    def signing_counts(self, sysid: int) -> SigningCounts | None:
        """What vehicle ``sysid``'s signing check let through and dropped (None: it has no key)."""
        v = self.vehicle(sysid)
        with self._lock:
            return None if v.signing is None else v.signing.counts()

    def describe(self) -> list[str]:
        """One line per link: where each vehicle sends and listens."""
        out = []
        for v in self.vehicles:
            own = v.links[0] if v.links else None
            src = f" from {HOST}:{own.local_port}" if own else ""
            lat, lon, alt = v.home
            out.append(f"sysid {v.sysid} ({self.flavour.value}): {self.url(v.sysid)}{src}  "
                       f"home {lat:.7f},{lon:.7f},{alt:.1f}")
        if self.gcs_port is not None:
            src = f" from {HOST}:{self.gcs_link.local_port}" if self.gcs_link else ""
            out.append(f"shared GCS link (all sysids): {self.gcs_url()}{src}")
        if self.adsb_port is not None:
            src = f" from {HOST}:{self.adsb_link.local_port}" if self.adsb_link else ""
            hb = "" if self.adsb_heartbeat else ", no HEARTBEAT"
            out.append(f"ADS-B ground receiver (sysid {self.adsb_sysid} component {self.adsb_compid}{hb}, traffic only): "
                       f"{self.adsb_url()}{src}")
        return out

    def wait_until(self, pred: Callable[[], Any], timeout_s: float, *, poll_s: float = 0.02,
                   what: str = "condition") -> Any:
        """Poll ``pred`` until it returns a truthy value (returned); LinkTimeout after ``timeout_s``
        (wall seconds, as ``poll_s``: a bound on the caller's wait, whatever the fleet's clock)."""
        deadline = time.monotonic() + timeout_s
        while True:
            if self.loop_error is not None:
                raise LinkError(f"mock fleet loop died: {self.loop_error!r}")
            got = pred()
            if got:
                return got
            if time.monotonic() >= deadline:
                raise LinkTimeout(f"mock fleet: {what} not met within {timeout_s:.1f} s")
            time.sleep(poll_s)

    # ------------------------------------------------------------------ sending
    def send(self, vehicle: MockVehicle, link: Link, msg) -> None:
        """Pack ``msg`` as ``vehicle`` on ``link`` and send it through the vehicle's faults."""
        f = vehicle.faults
        now = self.clock.now_s()
        if f.in_outage(now) or (f.loss_out > 0 and vehicle.rng.random() < f.loss_out):
            buf = None
        else:
            p = link.packer(vehicle.sysid)
            if vehicle.signing is not None or p.signing.sign_outgoing:  # follow SETUP_SIGNING
                sign_outgoing(p, vehicle.signing.key if vehicle.signing else None, link.link_id,
                              vehicle.signing.timestamp if vehicle.signing else 0)
                buf = msg.pack(p)
            else:
                buf = link.frame(vehicle.sysid, msg, p)
            p.seq = (p.seq + 1) % 256  # as MAVLink.send: every sender's sequence number counts up
        if buf is None:
            return
        self._send_bytes(vehicle, link, buf, now)

    def _send_bytes(self, vehicle: MockVehicle, link: Link, buf: bytes, now: float) -> None:
        f = vehicle.faults
        n = 2 if f.dup_out > 0 and vehicle.rng.random() < f.dup_out else 1
        for _ in range(n):
            delay = f.latency_s + f.hold_s(f.reorder_out, vehicle.rng)
            if delay > 0:
                self._later(now + delay, lambda: self._sendto(link, buf))
            else:
                self._sendto(link, buf)

    def _sendto(self, link: Link, buf: bytes) -> None:
        try:
            link.sock.sendto(buf, link.dest())
            link.tx_packets += 1
        except (BlockingIOError, ConnectionRefusedError, OSError):
            pass  # nobody listening yet / buffer full: UDP drops it, as a real link would

    def relay_position(self, vehicle: MockVehicle, msg) -> None:
        """Forward ``vehicle``'s GLOBAL_POSITION_INT to the other vehicles' own links."""
        if not self.relay_peers or self.n < 2:
            return
        buf = msg.get_msgbuf()
        now = self.clock.now_s()
        for other in self.vehicles:
            if other is vehicle or not other.links:
                continue
            f = other.faults
            if f.in_outage(now) or (f.loss_out > 0 and other.rng.random() < f.loss_out):
                continue
            self._send_bytes(other, other.links[0], buf, now)

    def _later(self, due: float, fn: Callable[[], None]) -> None:
        heapq.heappush(self._delayed, (due, next(self._seq), fn))

    # ------------------------------------------------------------------ loop
    def _run(self) -> None:
        clock = self.clock
        period = 1.0 / self.physics_hz  # [clock s]
        max_dt = 0.2 * clock.rate  # a stall longer than 0.2 wall seconds is not integrated in one go
        last = clock.now_s()
        next_tick = last
        try:
            while not self._stop.is_set():
                now = clock.now_s()
                timeout = next_tick - now
                if self._delayed:
                    timeout = min(timeout, self._delayed[0][0] - now)
                sel = self._sel
                if sel is None:
                    break
                events = sel.select(clock.wall_s(max(0.0, min(timeout, period))))
                with self._lock:
                    for key, _ in events:
                        self._read(key.data)
                    now = clock.now_s()
                    while self._delayed and self._delayed[0][0] <= now:
                        _, _, fn = heapq.heappop(self._delayed)
                        fn()
                    if now >= next_tick:
                        try:
                            self._tick(now, min(now - last, max_dt))
                        except Exception as exc:  # keep flying the others; record the bug once
                            if not any(type(e) is type(exc) for e in self.errors):
                                log.exception("mock fleet tick failed")
                            if len(self.errors) < 100:
                                self.errors.append(exc)
                        last = now
                        next_tick += period
                        if next_tick < now:
                            next_tick = now + period
        except BaseException as exc:  # pragma: no cover - surfaced through wait_until
            log.exception("mock fleet loop failed")
            self.loop_error = exc

    def _read(self, link: Link) -> None:
        for _ in range(256):
            try:
                data, addr = link.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:
                continue  # ICMP port unreachable for an earlier send: ignore
            except OSError:
                return
            link.peer = addr
            link.rx_packets += 1
            try:
                msgs = link.parser.parse_buffer(data) or []
            except Exception:  # pymavlink raises on some malformed input even when robust
                log.debug("unparseable packet on %s", link.name)
                continue
            now = self.clock.now_s()
            for msg in msgs:
                if msg.get_type() == "BAD_DATA":
                    continue
                for v in self._targets(link, msg):
                    self._deliver(v, link, msg, now)

    def _targets(self, link: Link, msg) -> Iterable[MockVehicle]:
        tgt = getattr(msg, "target_system", 0)
        if not link.shared:
            v = next(iter(link.vehicles.values()))
            return (v,) if tgt in (0, v.sysid) else ()
        if tgt == 0:
            return tuple(link.vehicles.values())
        v = link.vehicles.get(tgt)
        return (v,) if v is not None else ()

    def _deliver(self, v: MockVehicle, link: Link, msg, now: float) -> None:
        f = v.faults
        if f.in_outage(now) or (f.loss_in > 0 and v.rng.random() < f.loss_in):
            return
        n = 2 if f.dup_in > 0 and v.rng.random() < f.dup_in else 1
        for _ in range(n):
            delay = f.latency_s + f.hold_s(f.reorder_in, v.rng)
            if delay > 0:
                self._later(now + delay, lambda: self._handle(v, msg, link, self.clock.now_s()))
            else:
                self._handle(v, msg, link, now)

    def _handle(self, v: MockVehicle, msg, link: Link, now: float) -> None:
        if checks(v, link) and not v.signing.accept(msg):
            return  # unsigned / wrongly signed / replayed: dropped, counted (sitl_mock.signing)
        try:
            v.handle(msg, link, now)
            v.flush_heartbeat()
        except Exception as exc:  # a bug in the mock must not kill the fleet: record it
            log.exception("sysid %d: handling %s failed", v.sysid, msg.get_type())
            if len(self.errors) < 100:
                self.errors.append(exc)

    def _tick(self, now: float, dt_clock: float) -> None:
        self.ticks += 1
        dt = dt_clock * self.speedup
        n_sub = max(1, math.ceil(dt / 0.05))
        h = dt / n_sub
        vs = self.vehicles
        for _ in range(n_sub):
            cmds = np.stack([v.control(now, h) for v in vs])
            pos = np.stack([v.pos for v in vs])
            vel = np.stack([v.vel for v in vs])
            new_pos, new_vel = step(pos, vel, cmds, h, self.limits)
            self.sim_time += h
            for i, v in enumerate(vs):
                v.post_step(new_pos[i].copy(), new_vel[i].copy(), h, now)
            if self.traffic_t0_s is None and np.any(np.hypot(new_vel[:, 0], new_vel[:, 1]) > MOTION_SPEED_MPS):
                self.traffic_t0_s = self.sim_time
        for v in vs:
            v.periodic(now)
        self._feed_traffic(now)

    def _receiver_packer(self, rx: Link) -> mavlink2.MAVLink:
        p = rx.packer(self.adsb_sysid)
        if self.signing_key is not None:
            sign_outgoing(p, self.signing_key, rx.link_id)
        return p

    def _receiver_send(self, rx: Link, msg) -> None:
        p = self._receiver_packer(rx)
        buf = msg.pack(p)
        p.seq = (p.seq + 1) % 256
        self._sendto(rx, buf)

    def _feed_traffic(self, now: float) -> None:
        """The receiver's HEARTBEAT (1 Hz) and the traffic reports that are due (AdsbReporter)."""
        rx = self.adsb_link
        if rx is not None and self.adsb_heartbeat and now >= self._next_receiver_hb:
            self._next_receiver_hb = now + 1.0
            hb = self.vehicles[0].mav.heartbeat_encode(RECEIVER_TYPE, RECEIVER_AUTOPILOT, 0, 0, 4)  # MAV_STATE_ACTIVE
            self._receiver_send(rx, hb)
        if self.traffic is not None and self.adsb.due(now):
            vs = self.vehicles
            origin = self.traffic.origin or vs[0].origin
            msgs = self.adsb.reports(self.traffic, self.traffic_time_s, origin, vs[0].mav)
            if rx is not None:  # a ground receiver: the vehicles have none
                for m in msgs:
                    self._receiver_send(rx, m)
                return
            for v in vs:
                for link in v.links:
                    if link.shared and v is not vs[0]:
                        continue  # the shared link gets the traffic once
                    for m in msgs:
                        self.send(v, link, m)
