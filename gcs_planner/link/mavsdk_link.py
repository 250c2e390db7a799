"""mavsdk 4 (native binding) implementation of :class:`~gcs_planner.link.base.Link`.

One ``Mavsdk`` instance (ground-station component) per link; every system MAVSDK makes on it
(``get_systems()``, polled) has its ADSB_VEHICLE read (Transponder), and every autopilot gets its
plugins (Telemetry, Action, Offboard, Param, MavlinkDirect).  Subscriptions use MAVSDK's sync
plugins: their callbacks run on MAVSDK's callback thread (one per ``Mavsdk``) and only store into the
vehicle's record, so that thread never waits on the event loop (MAVSDK drops callbacks it cannot
deliver: counted, :func:`dropped_callbacks`).  The streams asked of each autopilot are those of
:mod:`gcs_planner.link.streams` (SET_MESSAGE_INTERVAL through MavlinkDirect; put back on close).
Calls into MAVSDK that block run in its executor; every one of them is bounded by ``asyncio.wait_for``.

Mapping: OFFBOARD = ``offboard.start()`` (MAVSDK maps it to ArduCopter GUIDED), HOLD =
``action.hold()`` (PX4 AUTO.LOITER, ArduCopter LOITER), LAND = ``action.land()``; MISSION = a plain
DO_SET_MODE (PX4 AUTO.MISSION / ArduCopter AUTO) through MavlinkDirect, awaited in the telemetry
(PX4 can refuse mission mode right after an upload without an error from the Mission plugin's
``start_mission``), as are MISSION_SET_CURRENT and DO_CHANGE_SPEED; MISSION_CURRENT and
MISSION_ITEM_REACHED are read from MavlinkDirect.  Before arming an
ArduCopter (GUIDED needed for a take-off, no setpoint stream yet) GUIDED is set with a plain
DO_SET_MODE through MavlinkDirect.  HEARTBEAT receive times come from MavlinkDirect as well (for
the link-lost failsafe), velocity setpoints from ``offboard.set_velocity_ned(VelocityNedYaw)`` with
the course as yaw (MAVSDK then resends the last one at 20 Hz by itself).

Raw tap (a flight record's .tlog): MAVSDK 4 gives no raw bytes of a UDP/TCP/serial connection (raw
bytes only with a ``raw://`` connection, where the caller runs the transport itself).  So the tap
subscribes MavlinkDirect to every message (``subscribe_message("")``) of each system MAVSDK makes on
the link and hands over a callable that re-encodes the message with pymavlink from
MavlinkDirect's JSON fields: every message received from those systems, decoded content equal,
but not the bytes on the wire (sequence numbers, signature and MAVLink 1 framing are not kept; the
time stamp is when MAVSDK's callback ran); nothing this ground station sent.
"""

from __future__ import annotations

import asyncio
import json
import threading
import logging
import math
import re
import time
import weakref
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from gcs_planner.clock import REAL_CLOCK, Clock
from gcs_planner.errors import FlightError, LinkError, LinkTimeout
from gcs_planner.link import streams
from gcs_planner.link.base import (
    Flavour,
    FlightMode,
    LandedState,
    Link,
    TrafficTrack,
    VehicleRecord,
    VehicleTelemetry,
    adsb_velocity_ned,
    bounded,
)
from gcs_planner.link.url import ConnectionUrl

log = logging.getLogger(__name__)
_mavsdk_log = logging.getLogger(__name__ + ".mavsdk")
_routed = False
#: how long close() waits for MAVSDK calls still running in the executor before destroying MAVSDK [s]
CLOSE_DRAIN_S = 10.0


class _CountingExecutor(ThreadPoolExecutor):
    """The loop's default executor for MAVSDK's blocking calls, counting the calls in flight."""

    def __init__(self, *args: Any, **kw: Any):
        super().__init__(*args, **kw)
        self._busy = 0
        self._busy_lock = threading.Lock()

    @property
    def busy(self) -> int:
        return self._busy

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[override]
        with self._busy_lock:
            self._busy += 1
        try:
            fut = super().submit(fn, *args, **kwargs)
        except BaseException:
            with self._busy_lock:
                self._busy -= 1
            raise
        fut.add_done_callback(self._done)
        return fut

    def _done(self, _fut: Any) -> None:
        with self._busy_lock:
            self._busy -= 1


_EXECUTORS: "weakref.WeakKeyDictionary[asyncio.AbstractEventLoop, Any]" = weakref.WeakKeyDictionary()


_DROPPED_RE = re.compile(r"Dropping subscription callbacks \((\d+) so far\)")
_dropped: dict[int, int] = {}  # MAVSDK callback thread id -> callbacks it dropped so far


def dropped_callbacks() -> int:
    """Subscription callbacks MAVSDK dropped in this process so far, over every ``Mavsdk`` instance
    (its "Dropping subscription callbacks (N so far): a subscriber is not keeping up"; each instance
    has its own callback thread and count).  Telemetry lost on our side: 0 is the only good value."""
    return sum(_dropped.values())


def _route_mavsdk_logging() -> None:
    """Send MAVSDK's own log lines into Python logging (instead of its coloured stdout lines), and
    count the callbacks it says it dropped (:func:`dropped_callbacks`)."""
    global _routed
    if _routed:
        return
    from mavsdk.logging import LogLevel, log_subscribe

    levels = {LogLevel.DEBUG: logging.DEBUG, LogLevel.INFO: logging.DEBUG, LogLevel.WARN: logging.INFO,
              LogLevel.ERROR: logging.WARNING}

    def handler(level, message, file, line) -> bool:
        m = _DROPPED_RE.search(message)
        if m:  # the count is per instance (thread) and grows: keep the largest
            tid = threading.get_ident()
            _dropped[tid] = max(_dropped.get(tid, 0), int(m.group(1)))
            _mavsdk_log.warning("MAVSDK dropped subscription callbacks (%s so far on one link): telemetry lost",
                                m.group(1))
            return True
        _mavsdk_log.log(levels.get(level, logging.INFO), "%s (%s:%s)", message, file, line)
        return True

    log_subscribe(handler)
    _routed = True


def _modes() -> dict[int, FlightMode]:
    from mavsdk.asyncio.plugins.telemetry import FlightMode as M

    return {M.UNKNOWN: FlightMode.UNKNOWN, M.READY: FlightMode.OTHER, M.TAKEOFF: FlightMode.TAKEOFF,
            M.HOLD: FlightMode.HOLD, M.MISSION: FlightMode.MISSION, M.RETURN_TO_LAUNCH: FlightMode.RTL,
            M.LAND: FlightMode.LAND, M.OFFBOARD: FlightMode.OFFBOARD, M.FOLLOW_ME: FlightMode.OTHER,
            M.MANUAL: FlightMode.MANUAL, M.ALTCTL: FlightMode.MANUAL, M.POSCTL: FlightMode.MANUAL,
            M.ACRO: FlightMode.MANUAL, M.STABILIZED: FlightMode.MANUAL, M.RATTITUDE: FlightMode.MANUAL}


def _landed() -> dict[int, LandedState]:
    from mavsdk.asyncio.plugins.telemetry import LandedState as L

    return {L.UNKNOWN: LandedState.UNKNOWN, L.ON_GROUND: LandedState.ON_GROUND, L.IN_AIR: LandedState.IN_AIR,
            L.TAKING_OFF: LandedState.TAKING_OFF, L.LANDING: LandedState.LANDING}


@dataclass(slots=True, kw_only=True)
class _Sys(VehicleRecord):
    """Per-sysid state inside the link: the shared record plus the MAVSDK system, its plugins and
    what MAVSDK's telemetry reports directly."""

    system: Any
    tel: Any
    act: Any
    off: Any
    par: Any
    direct: Any
    mode: FlightMode = FlightMode.UNKNOWN
    pos_ok: bool = False
    home_ok: bool = False
    autopilot_hb: bool = False  # an autopilot HEARTBEAT (component 1, autopilot type) was heard on this link
    streams_asked: bool = False  # the stream requests of link/streams.py were sent (restored on close)
    tasks: list = field(default_factory=list)


class MavsdkLink(Link):
    """A :class:`Link` over one MAVSDK connection (any number of autopilots on it)."""

    def __init__(self, url: ConnectionUrl, *, gcs_sysid: int = 255, clock: Clock = REAL_CLOCK):
        self.url = url.mavsdk()
        self.clock = clock  # receive stamps; waits are bounded in wall seconds
        self._gcs_sysid = gcs_sysid  # ArduPilot's GCS failsafe listens to SYSID_MYGCS (255), not MAVSDK's 245
        self._url = url
        self._m: Any = None
        self._records: dict[int, _Sys] = {}
        self._traffic: dict[int, TrafficTrack] = {}
        self._traffic_sources: dict[int, Any] = {}  # sysid -> Transponder plugin of a system with no autopilot
        self._tasks: list[asyncio.Task] = []
        self._candidates: dict[int, asyncio.Task] = {}  # sysid -> HEARTBEAT watch of a system not yet known as an autopilot
        self.n_setpoints_sent = 0
        self._subs: list[tuple[Any, Any]] = []  # (unsubscribe function, handle) of every MAVSDK subscription
        self._heard: set[int] = set()  # every sysid MAVSDK made a system of on this link
        self._tap_plugins: list[Any] = []  # the raw tap's MavlinkDirect plugins, kept alive
        self._encoder: _DirectEncoder | None = None

    # ----------------------------------------------------------------- lifecycle
    async def open(self, timeout_s: float = 5.0) -> None:
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

        _route_mavsdk_logging()
        # MAVSDK's blocking calls go to the loop's default executor (min(32, cpus + 4) threads): give it
        # room so that slow calls (a parameter read timing out, an arm waiting for its ACK) of many
        # vehicles never queue the setpoint calls behind them.  Once per event loop.
        loop = asyncio.get_running_loop()
        if loop not in _EXECUTORS:
            _EXECUTORS[loop] = _CountingExecutor(max_workers=64, thread_name_prefix="mavsdk")
            loop.set_default_executor(_EXECUTORS[loop])
        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        config.system_id = self._gcs_sysid
        self._m = Mavsdk(config)
        try:
            await bounded(self._m.add_any_connection(self.url), timeout_s, f"{self.url}: opening")
        except LinkTimeout:
            raise
        except Exception as exc:  # MavsdkConnectionError
            self._m.destroy()
            self._m = None
            raise LinkError(f"{self.url}: cannot open ({exc})") from exc
        self._tasks.append(asyncio.create_task(self._discover(), name=f"discover {self.url}"))

    async def close(self) -> None:
        if self._m is None:
            return
        tasks = list(self._tasks) + list(self._candidates.values()) + [t for s in self._records.values() for t in s.tasks]
        for t in tasks:
            t.cancel()
        for t in tasks:
            try:
                await asyncio.wait_for(t, timeout=1.0)
            except (asyncio.CancelledError, Exception):
                pass
        self._tasks.clear()
        self._candidates.clear()
        for s in self._records.values():  # leave each vehicle streaming as it was found (link/streams.py)
            if s.streams_asked:
                try:
                    await asyncio.wait_for(self._ask_streams(s, restore=True), timeout=2.0)
                except (asyncio.TimeoutError, TimeoutError):
                    log.debug("%s: sysid %d: restoring the streams took too long", self.url, s.sysid)
        for unsubscribe, handle in self._subs:
            try:
                unsubscribe(handle)
            except Exception as exc:  # pragma: no cover - MAVSDK tearing down
                log.debug("%s: unsubscribe failed: %s", self.url, exc)
        self._subs.clear()
        self._tap_plugins.clear()
        for s in self._records.values():
            s.tasks.clear()
        self._records.clear()
        self._traffic_sources.clear()
        # MAVSDK's blocking calls still running in the executor (a stream-rate request the vehicle
        # never answered: its task was cancelled, the thread was not) return by MAVSDK's own command
        # timeout while the instance lives; destroyed under them they never return, and the event
        # loop's shutdown then waits on those threads forever.  So: wait for them (bounded), then destroy.
        ex = _EXECUTORS.get(asyncio.get_running_loop())
        if isinstance(ex, _CountingExecutor):
            deadline = time.monotonic() + CLOSE_DRAIN_S
            while ex.busy and time.monotonic() < deadline:
                await asyncio.sleep(0.05)
            if ex.busy:
                log.warning("%s: %d MAVSDK calls still running after %.0f s; closing anyway", self.url, ex.busy,
                            CLOSE_DRAIN_S)
        m, self._m = self._m, None
        m.destroy()

    # ----------------------------------------------------------------- discovery and subscriptions
    async def _discover(self) -> None:
        """Poll MAVSDK's systems; a new one becomes a vehicle once its autopilot HEARTBEAT is heard.

        MAVSDK makes a system for every sysid it hears anything from (no HEARTBEAT needed), a sysid
        seen only in relayed messages (a router or the mock forwarding another vehicle's
        GLOBAL_POSITION_INT) included.  Every such system's ADSB_VEHICLE is read at once
        (:meth:`_watch_traffic`), whatever it claims to be: a traffic source that sends no
        HEARTBEAT from component 1 looks like an autopilot to MAVSDK (``has_autopilot`` goes by the
        component id), and was never read while it waited to be one.  A system that may be an
        autopilot gets a HEARTBEAT watch (no plugins, no stream requests that would wait on a
        vehicle that is not there) until component 1 of that sysid sends a HEARTBEAT with an
        autopilot type on this link; then it becomes a vehicle (:meth:`_attach`).
        """
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync

        while True:
            try:
                systems = await asyncio.wait_for(self._m.get_systems(), timeout=2.0)
            except (asyncio.TimeoutError, TimeoutError):
                systems = []
            for system in systems:
                try:
                    sysid = int(await system.get_system_id())
                    if sysid == 0:
                        continue
                    if sysid not in self._traffic_sources:
                        self._watch_traffic(system, sysid)
                    if sysid in self._records or sysid in self._candidates:
                        continue
                    if not await system.has_autopilot():
                        continue  # a ground ADS-B receiver, another GCS, ...: its traffic is read
                except Exception as exc:  # pragma: no cover - a system vanishing mid-call
                    log.debug("%s: system query failed: %s", self.url, exc)
                    continue
                direct = MavlinkDirectAsync(system)
                self._candidates[sysid] = asyncio.create_task(
                    self._guarded(lambda sid=sysid, sy=system, d=direct: self._await_autopilot(sid, sy, d), sysid),
                    name=f"mavsdk candidate sysid {sysid}")
            await asyncio.sleep(0.2)

    async def _await_autopilot(self, sysid: int, system: Any, direct: Any) -> None:
        async for m in direct.subscribe_message("HEARTBEAT"):
            if int(getattr(m, "system_id", sysid)) != sysid or int(getattr(m, "component_id", 1)) != 1:
                continue
            is_autopilot, flavour = _autopilot_heartbeat(m)
            if is_autopilot:
                self._attach(sysid, system, flavour)
                self._records[sysid].autopilot_hb = True
                return

    def _subscribe(self, plugin: Any, topic: str, fn: Any, label: str) -> None:
        """``fn(data)`` on every ``topic`` update of a sync MAVSDK plugin, run on MAVSDK's callback
        thread.  Each callback only stores what it got (no event-loop hop, no queue, no I/O), so
        MAVSDK's one callback thread per link never waits on the loop; the loop reads the records.
        An exception in ``fn`` is logged (debug) and dropped."""

        def cb(data: Any, _ud: Any) -> None:
            try:
                fn(data)
            except Exception as exc:  # pragma: no cover - a malformed update must not kill the thread
                log.debug("%s: %s update failed: %s", self.url, label, exc)

        handle = getattr(plugin, f"subscribe_{topic}")(cb)
        self._subs.append((getattr(plugin, f"unsubscribe_{topic}"), handle))

    def _attach(self, sysid: int, system: Any, flavour: Flavour) -> None:
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
        from mavsdk.asyncio.plugins.offboard import OffboardAsync
        from mavsdk.asyncio.plugins.param import ParamAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        s = _Sys(sysid=sysid, system=system, flavour=flavour, tel=TelemetryAsync(system), act=ActionAsync(system),
                 off=OffboardAsync(system), par=ParamAsync(system),
                 direct=MavlinkDirectAsync(system))
        s.t_hb = self.clock.now_s()
        self._records[sysid] = s
        modes, landed = _modes(), _landed()
        tel, direct = s.tel._plugin, s.direct._plugin  # the sync plugins: callbacks on MAVSDK's thread

        def position(p: Any) -> None:
            s.lat_deg, s.lon_deg = p.latitude_deg, p.longitude_deg
            s.alt_amsl_m, s.rel_alt_m = p.absolute_altitude_m, p.relative_altitude_m
            s.t_pos = self.clock.now_s()

        def velocity(v: Any) -> None:
            s.vel_ned = (v.north_m_s, v.east_m_s, v.down_m_s)

        def pos_vel_ned(pv: Any) -> None:
            s.local_ned = (pv.position.north_m, pv.position.east_m, pv.position.down_m)

        def mode(fm: Any) -> None:
            s.mode = modes.get(fm, FlightMode.OTHER)

        def armed(a: Any) -> None:
            s.armed = bool(a)

        def landed_state(ls: Any) -> None:
            s.landed = landed.get(ls, LandedState.UNKNOWN)

        def health(h: Any) -> None:
            s.pos_ok = bool(h.is_global_position_ok)
            s.home_ok = bool(h.is_home_position_ok)

        def home(hp: Any) -> None:
            s.home = (hp.latitude_deg, hp.longitude_deg, hp.absolute_altitude_m)

        def text(st: Any) -> None:
            s.texts.append(st.text)
            s.n_texts += 1
            log.info("sysid %d: %s", sysid, st.text)

        def heartbeat(m: Any) -> None:
            if int(getattr(m, "system_id", sysid)) == sysid and int(getattr(m, "component_id", 1)) == 1:
                s.t_hb = self.clock.now_s()

        def fields(m: Any) -> dict | None:
            if int(getattr(m, "system_id", sysid)) != sysid:
                return None
            return json.loads(m.fields_json)

        def mission_current(m: Any) -> None:
            f = fields(m)
            if f is not None:
                s.on_mission_current(int(f["seq"]), int(f.get("total", -1)), self.clock.now_s())

        def item_reached(m: Any) -> None:
            f = fields(m)
            if f is not None:
                s.on_item_reached(int(f["seq"]), self.clock.now_s())

        for topic, fn in (("position", position), ("velocity_ned", velocity), ("position_velocity_ned", pos_vel_ned),
                          ("flight_mode", mode), ("armed", armed), ("landed_state", landed_state),
                          ("health", health), ("home", home), ("status_text", text)):
            self._subscribe(tel, topic, fn, f"sysid {sysid} {topic}")
        for name, fn in (("HEARTBEAT", heartbeat), ("MISSION_CURRENT", mission_current),
                         ("MISSION_ITEM_REACHED", item_reached)):
            handle = direct.subscribe_message(name, lambda m, _ud, f=fn, n=name: self._safe(f, m, n))
            self._subs.append((direct.unsubscribe_message, handle))

        async def rates() -> None:
            """link/streams.py: the streams read at their rates, the unread fast ones off; again later."""
            for attempt in range(2):
                await self._ask_streams(s)
                if attempt == 0:
                    await asyncio.sleep(streams.REPEAT_AFTER_S)

        s.tasks.append(asyncio.create_task(self._guarded(rates, sysid), name=f"mavsdk rates sysid {sysid}"))

    def _safe(self, fn: Any, m: Any, label: str) -> None:
        try:
            fn(m)
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            log.debug("%s: unreadable %s: %s", self.url, label, exc)

    async def _ask_streams(self, s: "_Sys", restore: bool = False) -> None:
        """SET_MESSAGE_INTERVAL for every stream of link/streams.py (``restore``: back to the default
        rate, interval 0) through MavlinkDirect, fire and forget (PX4 and ArduPilot ACK each; nothing
        waits for it, a lost one is covered by the second round)."""
        s.streams_asked = True
        for st in streams.requests():
            interval = 0.0 if restore else st.interval_us
            try:
                await self._direct_command(s, streams.MAV_CMD_SET_MESSAGE_INTERVAL, (float(st.msg_id), interval),
                                           1.0, f"{st.name} interval")
            except Exception as exc:  # no answer or MAVSDK tearing down: telemetry may still flow
                log.debug("%s: sysid %d: %s interval failed: %s", self.url, s.sysid, st.name, exc)
                return

    def _watch_traffic(self, system: Any, sysid: int) -> None:
        """Read ADSB_VEHICLE from one system, once per sysid, whatever the system is.

        MAVSDK 4 makes a system for every sysid it hears (a HEARTBEAT is not needed); its
        Transponder plugin delivers that system's ADSB_VEHICLE whether the system is an autopilot,
        a ground receiver (HEARTBEAT type MAV_TYPE_ADSB, autopilot MAV_AUTOPILOT_INVALID, component
        156) or a bridge that sends no HEARTBEAT at all (checked for components 0, 1, 156, 190, MAVLink
        1 and 2), so a receiver on its own link, relayed onto a vehicle's link or forwarded by the
        vehicle's autopilot is read the same way.  The raw tap (when set) taps the same system."""
        from mavsdk.asyncio.plugins.transponder import TransponderAsync

        tra = TransponderAsync(system)
        self._traffic_sources[sysid] = tra
        self._heard.add(sysid)

        def on_adsb(a: Any) -> None:
            vn, ve, vd = adsb_velocity_ned(a.horizontal_velocity_m_s * 100.0, a.heading_deg * 100.0,
                                           a.vertical_velocity_m_s * 100.0)
            self._traffic[int(a.icao_address)] = TrafficTrack(
                icao=int(a.icao_address), lat_deg=a.latitude_deg, lon_deg=a.longitude_deg,
                alt_amsl_m=a.absolute_altitude_m, vel_ned_mps=(vn, ve, vd), tslc_s=float(a.tslc_s),
                t_s=self.clock.now_s(), callsign=a.callsign)

        self._subscribe(tra._plugin, "transponder", on_adsb, f"sysid {sysid} transponder")
        if self._raw_tap is not None:
            from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync

            self._tap_system(MavlinkDirectAsync(system))

    def _tap_system(self, direct: Any) -> None:
        """Every message MAVSDK receives from this system -> the raw tap (re-encoded on its caller's
        thread: the callable handed over does it)."""
        tap = self._raw_tap
        if tap is None:
            return
        if self._encoder is None:
            self._encoder = _DirectEncoder()
        enc, clock = self._encoder, self.clock

        def on_message(m: Any, _ud: Any) -> None:  # on MAVSDK's thread: hand over, do not encode here
            tap(clock.unix_s(), lambda: enc(m))

        plugin = direct._plugin  # the sync plugin: its callback runs on MAVSDK's thread, no event-loop hop
        self._tap_plugins.append(direct)  # kept: a plugin collected unsubscribes
        self._subs.append((plugin.unsubscribe_message, plugin.subscribe_message("", on_message)))

    async def _guarded(self, fn: Any, sysid: int) -> None:
        try:
            await fn()
        except asyncio.CancelledError:
            raise
        except Exception as exc:  # a subscription dying must not kill the link
            log.warning("%s: sysid %d: %s subscription ended: %s", self.url, sysid, fn.__name__, exc)

    def _get(self, sysid: int) -> _Sys:
        if self._m is None:
            raise LinkError(f"{self.url}: link is not open")
        s = self._records.get(sysid)
        if s is None:
            raise LinkError(f"{self.url}: vehicle sysid {sysid} not discovered on this link")
        return s

    # ----------------------------------------------------------------- Link API
    async def wait_heartbeat(self, sysid: int, timeout_s: float) -> Flavour:
        if self._m is None:
            raise LinkError(f"{self.url}: link is not open")
        deadline = time.monotonic() + timeout_s
        from mavsdk.asyncio import Autopilot

        while True:
            s = self._records.get(sysid)
            if s is not None and not s.autopilot_hb:  # a system MAVSDK made from relayed messages only
                s = None
            if s is not None and s.flavour is Flavour.UNKNOWN:  # the type arrives with a heartbeat
                ap = await s.system.autopilot_type()
                s.flavour = {Autopilot.PX4: Flavour.PX4, Autopilot.ARDUPILOT: Flavour.ARDUPILOT}.get(ap, Flavour.UNKNOWN)
            if s is not None and (s.flavour is not Flavour.UNKNOWN or time.monotonic() >= deadline):
                return s.flavour
            if time.monotonic() >= deadline:
                raise LinkTimeout(f"{self.url}: no autopilot with sysid {sysid} discovered within {timeout_s:.1f} s")
            await asyncio.sleep(0.05)

    def stats(self) -> dict[str, int]:
        return {"dropped_callbacks": dropped_callbacks()}

    def vehicles(self) -> tuple[int, ...]:
        """Sysids whose autopilot HEARTBEAT (component 1, an autopilot type) was heard on this link.

        MAVSDK also makes a system for a sysid it only saw relayed messages of (a router, or the
        mock's relay, forwarding another vehicle's GLOBAL_POSITION_INT): such a system is never
        listed, so no vehicle is bound to a link that does not carry its autopilot."""
        return tuple(sorted(s for s, r in self._records.items() if r.autopilot_hb))

    def telemetry(self, sysid: int) -> VehicleTelemetry | None:
        s = self._records.get(sysid)
        if s is None:
            return None
        return s.snapshot(mode=s.mode, landed=s.landed, position_ok=s.pos_ok and s.t_pos > 0,
                          home_ok=s.home_ok or s.home is not None)

    def _reason(self, s: _Sys, n_before: int) -> str:
        k = min(s.n_texts - n_before, len(s.texts))
        new = list(s.texts)[len(s.texts) - k:] if k > 0 else []
        return f" ({'; '.join(new[-2:])})" if new else ""

    async def get_param(self, sysid: int, name: str, timeout_s: float) -> float | None:
        from mavsdk.asyncio.plugins.param import ParamError, ParamResult

        s = self._get(sysid)
        what = f"vehicle sysid {sysid}: reading parameter {name}"
        try:
            return float(await bounded(s.par.get_param_int(name), timeout_s, what))
        except ParamError as exc:
            if exc.result in (ParamResult.WRONG_TYPE, ParamResult.TYPE_MISMATCH):
                try:
                    return float(await bounded(s.par.get_param_float(name), timeout_s, what))
                except ParamError as exc2:
                    exc = exc2
            if exc.result is ParamResult.DOES_NOT_EXIST:
                return None
            if exc.result is ParamResult.TIMEOUT:
                raise LinkTimeout(f"{what}: {exc.result.name}") from None
            raise FlightError(f"{what}: {exc.result.name}") from None

    async def set_param(self, sysid: int, name: str, value: float, timeout_s: float) -> None:
        from mavsdk.asyncio.plugins.param import ParamError, ParamResult

        s = self._get(sysid)
        what = f"vehicle sysid {sysid}: setting parameter {name}"
        try:
            await bounded(s.par.set_param_int(name, int(round(value))), timeout_s, what)
        except ParamError as exc:
            if exc.result in (ParamResult.WRONG_TYPE, ParamResult.TYPE_MISMATCH):
                try:
                    await bounded(s.par.set_param_float(name, float(value)), timeout_s, what)
                    return
                except ParamError as exc2:
                    exc = exc2
            if exc.result is ParamResult.TIMEOUT:
                raise LinkTimeout(f"{what}: {exc.result.name}") from None
            raise FlightError(f"{what}: {exc.result.name}") from None

    async def _action(self, s: _Sys, coro: Any, timeout_s: float, what: str) -> None:
        from mavsdk.asyncio.plugins.action import ActionError, ActionResult

        n = s.n_texts
        try:
            await bounded(coro, timeout_s, f"vehicle sysid {s.sysid}: {what}")
        except ActionError as exc:
            if exc.result in (ActionResult.TIMEOUT, ActionResult.CONNECTION_ERROR):
                raise LinkTimeout(f"vehicle sysid {s.sysid}: {what}: {exc.result.name}") from None
            await asyncio.sleep(0.05)
            raise FlightError(f"vehicle sysid {s.sysid}: {what} refused: {exc.result.name}{self._reason(s, n)}") from None

    async def arm(self, sysid: int, timeout_s: float) -> None:
        s = self._get(sysid)
        await self._action(s, s.act.arm(), timeout_s, "arm")

    async def takeoff(self, sysid: int, alt_rel_m: float, timeout_s: float) -> None:
        s = self._get(sysid)
        await self._action(s, s.act.set_takeoff_altitude(float(alt_rel_m)), timeout_s, "set take-off altitude")
        await self._action(s, s.act.takeoff(), timeout_s, f"takeoff to {alt_rel_m:.1f} m")

    async def _direct_command(self, s: _Sys, command: int, params: tuple[float, ...], timeout_s: float,
                              what: str) -> None:
        """One COMMAND_LONG through MavlinkDirect.send_message (fire and forget: MavlinkDirect's
        ``send_command`` can block its thread past any timeout, which would hang the loop's shutdown)."""
        p = tuple(params) + (0.0,) * (7 - len(params))
        fields = {"command": command, "confirmation": 0}
        fields.update({f"param{i + 1}": float(v) for i, v in enumerate(p)})
        await self._direct_message(s, "COMMAND_LONG", fields, timeout_s, what)

    async def _direct_message(self, s: _Sys, name: str, fields: dict, timeout_s: float, what: str) -> None:
        """One message ``name`` to vehicle ``s`` through MavlinkDirect (target system / component added)."""
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkMessage

        fields = {"target_system": s.sysid, "target_component": 1, **fields}
        msg = MavlinkMessage(message_name=name, system_id=self._gcs_sysid, component_id=190,
                             target_system_id=s.sysid, target_component_id=1, fields_json=json.dumps(fields))
        await bounded(s.direct.send_message(msg), timeout_s, f"vehicle sysid {s.sysid}: {what}")

    async def _direct_set_mode(self, s: _Sys, custom_mode: int, mode: FlightMode, timeout_s: float, what: str,
                               sub_mode: int = 0) -> None:
        """DO_SET_MODE (param2 ``custom_mode``: ArduPilot's mode number or PX4's main mode; param3 PX4's
        ``sub_mode``), resent every 0.5 s until the telemetry shows ``mode`` (bounded)."""
        deadline = time.monotonic() + timeout_s
        n = s.n_texts
        while s.mode is not mode:
            await self._direct_command(s, 176, (1.0 + (128.0 if s.armed else 0.0), float(custom_mode), float(sub_mode)),
                                       timeout_s, what)
            for _ in range(25):
                if s.mode is mode:
                    return
                if time.monotonic() >= deadline:
                    raise FlightError(f"vehicle sysid {s.sysid}: {what}: not shown within {timeout_s:.1f} s"
                                      f"{self._reason(s, n)}")
                await asyncio.sleep(0.02)

    async def set_mode(self, sysid: int, mode: FlightMode, timeout_s: float) -> None:
        from mavsdk.asyncio.plugins.offboard import OffboardError, VelocityNedYaw

        s = self._get(sysid)
        deadline = time.monotonic() + timeout_s
        what = f"switch to {mode.value}"
        if mode is FlightMode.OFFBOARD:
            if s.flavour is Flavour.ARDUPILOT and not s.armed:  # GUIDED before arming: no stream yet
                await self._direct_set_mode(s, 4, FlightMode.OFFBOARD, timeout_s, what)
            else:
                try:
                    await bounded(s.off.start(), timeout_s, f"vehicle sysid {sysid}: {what}")
                except OffboardError as exc:
                    if exc.result.name == "NO_SETPOINT_SET":
                        await bounded(s.off.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0)), timeout_s, what)
                        await bounded(s.off.start(), timeout_s, f"vehicle sysid {sysid}: {what}")
                    else:
                        raise FlightError(f"vehicle sysid {sysid}: {what} refused: {exc.result.name}") from None
        elif mode is FlightMode.HOLD:
            await self._action(s, s.act.hold(), timeout_s, what)
        elif mode is FlightMode.LAND:
            await self._action(s, s.act.land(), timeout_s, what)
        elif mode is FlightMode.RTL:
            await self._action(s, s.act.return_to_launch(), timeout_s, what)
        elif mode is FlightMode.MISSION:  # PX4 AUTO.MISSION (main 4, sub 4) / ArduCopter AUTO (3), from the current item
            if s.flavour is Flavour.PX4:
                await self._direct_set_mode(s, 4, mode, timeout_s, what, sub_mode=4)
            else:
                await self._direct_set_mode(s, 3, mode, timeout_s, what)
        else:
            raise FlightError(f"vehicle sysid {sysid}: mode {mode.value} not supported by the mavsdk backend")
        while s.mode is not mode:
            if time.monotonic() >= deadline:
                raise LinkTimeout(f"vehicle sysid {sysid}: telemetry does not show {mode.value} within {timeout_s:.1f} s")
            await asyncio.sleep(0.02)

    async def set_mission_current(self, sysid: int, seq: int, timeout_s: float) -> None:
        s = self._get(sysid)
        deadline = time.monotonic() + timeout_s
        what = f"setting the current mission item to {seq}"
        while True:
            t_sent, stamp_sent = time.monotonic(), self.clock.now_s()  # resend after 0.5 wall s; stamps: the clock
            await self._direct_message(s, "MISSION_SET_CURRENT", {"seq": int(seq)}, timeout_s, what)
            while time.monotonic() - t_sent < 0.5:
                if s.mission_seq == seq and s.t_mission_current >= stamp_sent:
                    return
                if time.monotonic() >= deadline:
                    raise LinkTimeout(f"vehicle sysid {sysid}: {what}: no MISSION_CURRENT showing it "
                                      f"within {timeout_s:.1f} s")
                await asyncio.sleep(0.02)

    async def change_speed(self, sysid: int, ground_speed_mps: float, timeout_s: float) -> None:
        """DO_CHANGE_SPEED through MavlinkDirect (fire and forget, as DO_SET_MODE here)."""
        s = self._get(sysid)
        await self._direct_command(s, 178, (1.0, float(ground_speed_mps), -1.0), timeout_s,
                                   f"change speed to {ground_speed_mps:.2f} m/s")

    async def send_velocity_ned(self, sysid: int, vel_ned_mps: tuple[float, float, float], yaw_rad: float) -> None:
        from mavsdk.asyncio.plugins.offboard import OffboardError, VelocityNedYaw

        s = self._get(sysid)
        vn, ve, vd = (float(c) for c in vel_ned_mps)
        try:
            await bounded(s.off.set_velocity_ned(VelocityNedYaw(vn, ve, vd, math.degrees(float(yaw_rad)))), 1.0,
                          f"vehicle sysid {sysid}: velocity setpoint")
        except OffboardError as exc:
            raise LinkError(f"vehicle sysid {sysid}: velocity setpoint refused: {exc.result.name}") from None
        self.n_setpoints_sent += 1


_MAV_TYPE_GCS = 6
_MAV_AUTOPILOT_INVALID = 8
_FLAVOUR_OF_AUTOPILOT = {12: Flavour.PX4, 3: Flavour.ARDUPILOT}  # MAV_AUTOPILOT_PX4, _ARDUPILOTMEGA


def _autopilot_heartbeat(msg: Any) -> tuple[bool, Flavour]:
    """(is an autopilot's HEARTBEAT, its flavour) of a MavlinkDirect HEARTBEAT message: not a ground
    station (type 6), not MAV_AUTOPILOT_INVALID (8: a peripheral such as an ADS-B receiver)."""
    try:
        fields = json.loads(msg.fields_json)
        autopilot, mav_type = int(fields["autopilot"]), int(fields["type"])
    except (AttributeError, KeyError, TypeError, ValueError):
        return False, Flavour.UNKNOWN
    if mav_type == _MAV_TYPE_GCS or autopilot == _MAV_AUTOPILOT_INVALID:
        return False, Flavour.UNKNOWN
    return True, _FLAVOUR_OF_AUTOPILOT.get(autopilot, Flavour.UNKNOWN)


class _DirectEncoder:
    """A MavlinkDirect message (name, sender ids, JSON fields) -> MAVLink 2 bytes by pymavlink's
    current dialect; None for a message the dialect does not know.  Fields missing from the JSON
    (extensions MAVSDK left out) are 0, float fields written as null (MavlinkDirect's NaN: PX4's
    ODOMETRY covariances) are NaN; one sequence counter per sender.  Not thread-safe: one caller
    (the flight record's writer thread)."""

    def __init__(self) -> None:
        import os

        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil

        self._mod = mavutil.mavlink
        self._packers: dict[tuple[int, int], Any] = {}

    def __call__(self, m: Any) -> bytes | None:
        cls = getattr(self._mod, f"MAVLink_{m.message_name.lower()}_message", None)
        if cls is None:
            return None
        fields = json.loads(m.fields_json)
        args = []
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))  # both in wire order
        for name, ftype in zip(cls.fieldnames, cls.fieldtypes):  # the constructor's (XML) order
            v, n = fields.get(name), lengths.get(name, 0)
            gap = math.nan if ftype in ("float", "double") else 0  # MavlinkDirect writes NaN as null
            if ftype == "char":
                args.append((v or "").encode("utf-8", errors="replace"))
            elif n:
                vals = [gap if x is None else x for x in list(v or [])[:n]]
                args.append(vals + [0] * (n - len(vals)))
            else:
                args.append(gap if v is None else v)
        key = (int(m.system_id), int(m.component_id))
        mav = self._packers.get(key)
        if mav is None:
            mav = self._packers[key] = self._mod.MAVLink(None, srcSystem=key[0], srcComponent=key[1])
        buf = cls(*args).pack(mav)
        mav.seq = (mav.seq + 1) % 256
        return bytes(buf)
