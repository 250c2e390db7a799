"""pymavlink implementation of :class:`~gcs_planner.link.base.Link`.

One ``mavutil.mavlink_connection`` per link, read without a thread: the socket is registered with
the asyncio loop (``add_reader``) and drained with the non-blocking ``recv_msg`` (serial ports
are polled every 5 ms).  All sysids on the link are tracked; commands go to one sysid and are
retried every 0.5 s until their COMMAND_ACK (or the bound).  The link sends its own GCS
HEARTBEAT at 1 Hz and asks every autopilot for its telemetry streams (ArduPilot sends nothing
but HEARTBEAT until asked).

Mode encodings: PX4 custom_mode = main << 16 | sub << 24 (OFFBOARD main 6, AUTO.LOITER 4/3,
AUTO.LAND 4/6, AUTO.TAKEOFF 4/2); AUTO.MISSION 4/4; ArduCopter custom_mode AUTO 3, GUIDED 4, LOITER 5, LAND 9, BRAKE 17
(HOLD is BRAKE: LOITER without RC throttle descends and lands).
"""

from __future__ import annotations

import asyncio
import logging
import math
import os
import struct
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402

from gcs_planner.clock import REAL_CLOCK, Clock  # noqa: E402
from gcs_planner.errors import FlightError, LinkError, LinkTimeout  # noqa: E402
from gcs_planner.link.base import (  # noqa: E402
    Flavour,
    FlightMode,
    LandedState,
    Link,
    TrafficTrack,
    VehicleRecord,
    VehicleTelemetry,
    adsb_velocity_ned,
)
from gcs_planner.link import signing as sg  # noqa: E402
from gcs_planner.link import streams  # noqa: E402
from gcs_planner.link.url import ConnectionUrl, Transport  # noqa: E402

log = logging.getLogger(__name__)

#: how long wait_heartbeat waits for a PX4 / ArduPilot heartbeat after one of no supported type [s]
UNKNOWN_AUTOPILOT_GRACE_S = 3.0
mav = mavutil.mavlink

TYPE_MASK_VEL_YAW = 2503  # ignore position, acceleration, force, yaw rate
FRAME_LOCAL_NED = 1
_RETRY_S = 0.5

# PX4 main / sub modes
_PX4_MAIN_AUTO, _PX4_MAIN_OFFBOARD = 4, 6
_PX4_SUB = {2: FlightMode.TAKEOFF, 3: FlightMode.HOLD, 4: FlightMode.MISSION, 5: FlightMode.RTL, 6: FlightMode.LAND}
_PX4_SET = {FlightMode.OFFBOARD: (6, 0), FlightMode.HOLD: (4, 3), FlightMode.LAND: (4, 6), FlightMode.RTL: (4, 5),
            FlightMode.MISSION: (4, 4)}
_APM_DECODE = {0: FlightMode.MANUAL, 2: FlightMode.MANUAL, 3: FlightMode.MISSION, 4: FlightMode.OFFBOARD,
               5: FlightMode.HOLD, 6: FlightMode.RTL, 9: FlightMode.LAND, 16: FlightMode.HOLD, 17: FlightMode.HOLD}
# HOLD on ArduCopter is BRAKE (17), as MAVSDK's action.hold(): LOITER is a pilot's mode, and with no
# RC throttle (a ground station alone) an ArduCopter in LOITER descends at 2.5 m/s and lands (measured)
_APM_SET = {FlightMode.OFFBOARD: 4, FlightMode.HOLD: 17, FlightMode.LAND: 9, FlightMode.RTL: 6, FlightMode.MISSION: 3}
_LANDED = {1: LandedState.ON_GROUND, 2: LandedState.IN_AIR, 3: LandedState.TAKING_OFF, 4: LandedState.LANDING}
_RESULT_NAMES = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED",
                 5: "IN_PROGRESS", 6: "CANCELLED"}
_INT_PARAM_TYPES = {1, 2, 3, 4, 5, 6}  # MAV_PARAM_TYPE_UINT8 .. INT32


def decode_mode(flavour: Flavour, custom_mode: int) -> FlightMode:
    """HEARTBEAT custom_mode -> :class:`FlightMode` for the flavour."""
    if flavour is Flavour.PX4:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        if main == _PX4_MAIN_OFFBOARD:
            return FlightMode.OFFBOARD
        if main == _PX4_MAIN_AUTO:
            return _PX4_SUB.get(sub, FlightMode.OTHER)
        return FlightMode.MANUAL if main in (1, 2, 3, 5, 7, 8) else FlightMode.OTHER
    if flavour is Flavour.ARDUPILOT:
        return _APM_DECODE.get(custom_mode, FlightMode.OTHER)
    return FlightMode.UNKNOWN


def _flavour_of(autopilot: int) -> Flavour:
    if autopilot == mav.MAV_AUTOPILOT_PX4:
        return Flavour.PX4
    if autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return Flavour.ARDUPILOT
    return Flavour.UNKNOWN


@dataclass(slots=True, kw_only=True)
class _Vehicle(VehicleRecord):
    """Per-sysid state inside the link: the shared record plus what pymavlink decodes itself."""

    custom_mode: int = 0  # HEARTBEAT custom_mode (decoded per flavour in snapshots)
    t_first_unknown_s: float = 0.0  # when wait_heartbeat first saw this sysid with no supported autopilot type
    gps_fix: int = -1  # GPS_RAW_INT fix_type; -1 = never heard
    t_landed: float = 0.0  # time (the link's clock) of the last EXTENDED_SYS_STATE [s]
    param_types: dict[str, int] = field(default_factory=dict)
    t_streams_s: float = 0.0  # monotonic time the streams were first asked for [s]; 0: not yet
    streams_repeated: bool = False  # asked a second time (REPEAT_AFTER_S later)


class PymavlinkLink(Link):
    """A :class:`Link` over one pymavlink connection (any number of sysids on it)."""

    def __init__(self, url: ConnectionUrl, *, gcs_sysid: int = 255, gcs_compid: int = 190,
                 signing: sg.SigningConfig | None = None, clock: Clock = REAL_CLOCK):
        self.url = url.mavsdk()
        self.clock = clock  # receive stamps and the setpoints' time_boot_ms; waits are bounded in wall seconds
        self._url = url
        self._gcs_sysid = gcs_sysid
        self._gcs_compid = gcs_compid
        self._conn: Any = None
        self._records: dict[int, _Vehicle] = {}
        self._traffic: dict[int, TrafficTrack] = {}
        self._waiters: list[tuple[Callable[[Any], bool], asyncio.Future]] = []
        self._tasks: list[asyncio.Task] = []
        self._loop: asyncio.AbstractEventLoop | None = None
        self._fd: int | None = None
        self._t0 = clock.now_s()
        self.n_setpoints_sent = 0  # counter for diagnostics
        self.n_heartbeats_ignored = 0  # heartbeats claiming another autopilot type for a known sysid
        self._signing = signing  # MAVLink 2 signing (gcs_planner.link.signing); None: unsigned
        self.verifier: sg.Verifier | None = None  # set on open when signing
        self._signed_by: set[int] = set()  # without a key: autopilots heard signing their HEARTBEAT
        self._last_stats: dict[str, int] = {}  # stats() as of the close
        self._heard: set[int] = set()  # every source sysid heard

    # ----------------------------------------------------------------- lifecycle
    async def open(self, timeout_s: float = 5.0) -> None:
        u = self._url
        try:
            if u.transport is Transport.SERIAL:
                conn = mavutil.mavlink_connection(u.pymavlink(), baud=u.baud, source_system=self._gcs_sysid,
                                                  source_component=self._gcs_compid, autoreconnect=False)
            else:
                conn = mavutil.mavlink_connection(u.pymavlink(), source_system=self._gcs_sysid,
                                                  source_component=self._gcs_compid, autoreconnect=False)
        except OSError as exc:
            raise LinkError(f"{self.url}: cannot open ({exc})") from exc
        except ImportError as exc:  # pymavlink's serial ports need pyserial (a dependency of ours)
            raise LinkError(f"{self.url}: cannot open ({exc}; pip install pyserial)") from None
        self._conn = conn
        # the raw tap sees every packet as parsed (received: its bytes as they came, signature included)
        # and as packed for sending; mavutil keeps both callbacks across its MAVLink 1 -> 2 switch
        conn.mav.set_callback(self._tap_rx)
        conn.mav.set_send_callback(self._tap_rx)
        if self._signing is not None:
            self.verifier = sg.install(conn.mav, self._signing)
        self._loop = asyncio.get_running_loop()
        fd = getattr(conn, "fd", None)
        if isinstance(fd, int) and fd >= 0 and u.transport is not Transport.SERIAL:
            self._fd = fd
            self._loop.add_reader(fd, self._drain)
        else:
            self._tasks.append(asyncio.create_task(self._poll(), name=f"poll {self.url}"))
        self._tasks.append(asyncio.create_task(self._heartbeat_task(), name=f"gcs heartbeat {self.url}"))

    async def close(self) -> None:
        if self._conn is None:
            return
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            try:
                await t
            except (asyncio.CancelledError, Exception):
                pass
        self._tasks.clear()
        if self._fd is not None and self._loop is not None:
            self._loop.remove_reader(self._fd)
            self._fd = None
        for _, fut in self._waiters:
            if not fut.done():
                fut.cancel()
        self._waiters.clear()
        self.stats()
        self._restore_streams()
        try:
            self._conn.close()
        except OSError:
            pass
        self._conn = None

    # ----------------------------------------------------------------- receive
    def _tap_rx(self, msg: Any) -> None:
        tap = self._raw_tap
        if tap is not None and msg.get_type() != "BAD_DATA":
            buf = msg.get_msgbuf()
            if buf:
                tap(self.clock.unix_s(), bytes(buf))

    def _drain(self) -> None:
        conn = self._conn
        if conn is None:
            return
        for _ in range(500):  # bounded: give the loop back now and then
            try:
                msg = conn.recv_msg()
            except (OSError, struct.error, mav.MAVError) as exc:  # malformed input is not fatal
                log.debug("%s: receive error %s", self.url, exc)
                continue
            if msg is None:
                return
            self._handle(msg)

    async def _poll(self) -> None:
        while True:
            self._drain()
            await asyncio.sleep(0.005)

    def _handle(self, msg: Any) -> None:
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            return
        now = self.clock.now_s()
        src = msg.get_srcSystem()
        self._heard.add(src)
        if mtype == "ADSB_VEHICLE":
            vn, ve, vd = adsb_velocity_ned(msg.hor_velocity, msg.heading, msg.ver_velocity)
            cs = msg.callsign if isinstance(msg.callsign, str) else msg.callsign.decode(errors="replace")
            self._traffic[int(msg.ICAO_address)] = TrafficTrack(
                icao=int(msg.ICAO_address), lat_deg=msg.lat / 1e7, lon_deg=msg.lon / 1e7,
                alt_amsl_m=msg.altitude / 1000.0, vel_ned_mps=(vn, ve, vd), tslc_s=float(msg.tslc), t_s=now,
                callsign=cs.rstrip("\x00 "))
        elif mtype == "HEARTBEAT":
            if msg.get_srcComponent() == 1 and msg.type != mav.MAV_TYPE_GCS and msg.autopilot != mav.MAV_AUTOPILOT_INVALID:
                if self.verifier is None and sg.is_signed_frame(msg):
                    self._signed_by.add(src)
                if src == 0:
                    return  # sysid 0 is a broadcast address, never a vehicle
                v = self._records.get(src)
                flavour = _flavour_of(msg.autopilot)
                if v is not None and v.flavour is not Flavour.UNKNOWN and flavour is not v.flavour:
                    # an autopilot does not change its type: a heartbeat claiming another one for this
                    # sysid is spoofed or corrupt (a second vehicle with the same sysid, fuzzed input);
                    # it must not re-flavour the vehicle mid-flight (its modes would read wrong)
                    self.n_heartbeats_ignored += 1
                    log.debug("%s: sysid %d: heartbeat of another autopilot type (%d) ignored", self.url, src,
                              msg.autopilot)
                    return
                if v is None:
                    v = self._records[src] = _Vehicle(sysid=src)
                v.flavour = flavour
                v.custom_mode = int(msg.custom_mode)
                v.armed = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
                v.t_hb = now
                if self._conn is not None and not v.streams_repeated:
                    if v.t_streams_s == 0.0:
                        v.t_streams_s = now
                        self._request_streams(src)
                    elif now - v.t_streams_s >= streams.REPEAT_AFTER_S:
                        v.streams_repeated = True
                        self._request_streams(src)
        else:
            v = self._records.get(src)
            if v is not None:
                self._update(v, mtype, msg, now)
        if self._waiters:
            for pred, fut in list(self._waiters):
                if not fut.done() and pred(msg):
                    fut.set_result(msg)
            self._waiters = [(p, f) for p, f in self._waiters if not f.done()]

    def _update(self, v: _Vehicle, mtype: str, msg: Any, now: float) -> None:
        if mtype == "GLOBAL_POSITION_INT":
            v.lat_deg, v.lon_deg = msg.lat / 1e7, msg.lon / 1e7
            v.alt_amsl_m, v.rel_alt_m = msg.alt / 1000.0, msg.relative_alt / 1000.0
            v.vel_ned = (msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0)
            v.t_pos = now
        elif mtype == "LOCAL_POSITION_NED":
            v.local_ned = (float(msg.x), float(msg.y), float(msg.z))
        elif mtype == "EXTENDED_SYS_STATE":
            v.landed = _LANDED.get(int(msg.landed_state), LandedState.UNKNOWN)
            v.t_landed = now
        elif mtype == "HOME_POSITION":
            v.home = (msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
        elif mtype == "GPS_RAW_INT":
            v.gps_fix = int(msg.fix_type)
        elif mtype == "MISSION_CURRENT":
            v.on_mission_current(msg.seq, getattr(msg, "total", -1), now)
        elif mtype == "MISSION_ITEM_REACHED":
            v.on_item_reached(msg.seq, now)
        elif mtype == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
            v.texts.append(text.rstrip("\x00"))
            v.n_texts += 1
            log.info("sysid %d: %s", v.sysid, text.rstrip("\x00"))

    # ----------------------------------------------------------------- send helpers
    def _require(self) -> Any:
        if self._conn is None:
            raise LinkError(f"{self.url}: link is not open")
        return self._conn

    async def _heartbeat_task(self) -> None:
        while True:
            try:
                sg.refresh_timestamp(self._require().mav)
                self._require().mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)
            except (OSError, LinkError) as exc:
                log.debug("%s: heartbeat send failed: %s", self.url, exc)
            await asyncio.sleep(1.0)

    def _request_streams(self, sysid: int) -> None:
        """The streams the flows read at their rates, the unread fast ones off (link/streams.py)."""
        conn = self._require()
        for st in streams.requests():
            conn.mav.command_long_send(sysid, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0, st.msg_id, st.interval_us,
                                       0, 0, 0, 0, 0)
        conn.mav.command_long_send(sysid, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 242, 0, 0, 0, 0, 0, 0)

    def _restore_streams(self) -> None:
        """Every stream asked for back to the autopilot's default rate (interval 0); no wait."""
        conn = self._conn
        for sysid, v in self._records.items():
            if v.t_streams_s == 0.0:
                continue
            for msg_id in streams.restores():
                try:
                    conn.mav.command_long_send(sysid, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 0, 0, 0, 0, 0, 0)
                except (OSError, ValueError) as exc:
                    log.debug("%s: restoring the streams of sysid %d failed: %s", self.url, sysid, exc)
                    return

    def _future(self, pred: Callable[[Any], bool]) -> asyncio.Future:
        fut = asyncio.get_running_loop().create_future()
        self._waiters.append((pred, fut))
        return fut

    async def _command(self, sysid: int, command: int, params: tuple[float, ...], timeout_s: float, what: str) -> None:
        """COMMAND_LONG with retries until an ACK; FlightError with STATUSTEXT if refused."""
        conn = self._require()
        v = self._vehicle(sysid)
        n_texts = v.n_texts
        deadline = time.monotonic() + timeout_s
        p = tuple(params) + (0.0,) * (7 - len(params))
        confirmation = 0
        while True:
            fut = self._future(lambda m: m.get_type() == "COMMAND_ACK" and m.get_srcSystem() == sysid
                               and m.command == command)
            conn.mav.command_long_send(sysid, 1, command, confirmation, *p)
            confirmation = min(confirmation + 1, 255)
            remaining = deadline - time.monotonic()
            try:
                ack = await asyncio.wait_for(fut, timeout=max(0.0, min(_RETRY_S, remaining)))
            except (asyncio.TimeoutError, TimeoutError):
                if time.monotonic() >= deadline:
                    raise LinkTimeout(f"vehicle sysid {sysid}: {what}: no COMMAND_ACK within {timeout_s:.1f} s") from None
                continue
            if ack.result == mav.MAV_RESULT_IN_PROGRESS:
                continue
            if ack.result == mav.MAV_RESULT_ACCEPTED:
                if command == mav.MAV_CMD_DO_SET_MODE:
                    v.t_mode_accepted = self.clock.now_s()
                return
            await asyncio.sleep(0.05)  # the STATUSTEXT explaining a refusal follows the ACK
            k = min(v.n_texts - n_texts, len(v.texts))
            new = list(v.texts)[len(v.texts) - k:] if k > 0 else []
            reason = f" ({'; '.join(new[-2:])})" if new else ""
            raise FlightError(f"vehicle sysid {sysid}: {what} refused: "
                              f"{_RESULT_NAMES.get(int(ack.result), ack.result)}{reason}")

    def _vehicle(self, sysid: int) -> _Vehicle:
        v = self._records.get(sysid)
        if v is None:
            raise LinkError(f"{self.url}: vehicle sysid {sysid} not heard on this link")
        return v

    # ----------------------------------------------------------------- Link API
    def vehicles(self) -> tuple[int, ...]:
        """Sysids heard so far, also those whose every message the signing check dropped (so
        :meth:`wait_heartbeat` can say why)."""
        bad = set(self.verifier.sysids()) if self.verifier is not None else set()
        return tuple(sorted(set(self._records) | {s for s in bad if self.signing_problem(s)}))

    def stats(self) -> dict[str, int]:
        conn = self._conn
        if conn is None:
            return dict(self._last_stats)
        self._last_stats = {"received": int(getattr(conn, "mav_count", 0)), "lost": int(getattr(conn, "mav_loss", 0))}
        return dict(self._last_stats)

    def signing_problem(self, sysid: int) -> str | None:
        """Why vehicle ``sysid`` cannot be talked to: it signs and we have no key, or the signing
        check dropped everything it sent (other key, unsigned)."""
        if self.verifier is None:
            return sg.unsigned_problem(sysid) if sysid in self._signed_by else None
        return self.verifier.problem(sysid)

    def signing_counts(self) -> sg.SigningCounts | None:
        """Incoming messages by signing verdict (None without a key)."""
        return None if self.verifier is None else self.verifier.counts()

    async def wait_heartbeat(self, sysid: int, timeout_s: float) -> Flavour:
        self._require()
        deadline = time.monotonic() + timeout_s
        while True:
            problem = self.signing_problem(sysid)
            if problem:
                raise LinkError(problem)
            v = self._records.get(sysid)
            if v is not None and v.t_hb > 0:
                if v.flavour is not Flavour.UNKNOWN:
                    return v.flavour
                # a heartbeat of no supported autopilot: wait a few heartbeat periods for one of
                # PX4 / ArduPilot (a spoofed or corrupt first heartbeat must not decide the type)
                if v.t_first_unknown_s == 0.0:
                    v.t_first_unknown_s = time.monotonic()
                if time.monotonic() - v.t_first_unknown_s >= UNKNOWN_AUTOPILOT_GRACE_S:
                    return v.flavour
            if time.monotonic() >= deadline:
                if v is not None and v.t_hb > 0:
                    return v.flavour
                raise LinkTimeout(f"{self.url}: no HEARTBEAT from vehicle sysid {sysid} within {timeout_s:.1f} s")
            await asyncio.sleep(0.02)

    def telemetry(self, sysid: int) -> VehicleTelemetry | None:
        v = self._records.get(sysid)
        if v is None:
            return None
        landed = v.landed
        if v.t_landed == 0.0 and math.isfinite(v.rel_alt_m):  # no EXTENDED_SYS_STATE: infer
            landed = LandedState.IN_AIR if v.rel_alt_m > 0.5 else LandedState.ON_GROUND
        pos_ok = (v.gps_fix >= 3 or v.gps_fix < 0) and v.t_pos > 0 and not (v.lat_deg == 0.0 and v.lon_deg == 0.0)
        return v.snapshot(mode=decode_mode(v.flavour, v.custom_mode), landed=landed, position_ok=pos_ok,
                          home_ok=v.home is not None)

    async def request_home(self, sysid: int) -> None:
        """Ask for HOME_POSITION again (no wait)."""
        self._require().mav.command_long_send(sysid, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 242, 0, 0, 0, 0, 0, 0)

    async def _param_exchange(self, pred: Callable[[Any], bool], send: Callable[[], None], what: str,
                              timeout_s: float) -> Any:
        """Send, wait for a message matching ``pred``, resend every ``_RETRY_S`` until ``timeout_s``
        (then LinkTimeout naming ``what``); returns the message."""
        deadline = time.monotonic() + timeout_s
        while True:
            fut = self._future(pred)
            send()
            try:
                return await asyncio.wait_for(fut, timeout=max(0.0, min(_RETRY_S, deadline - time.monotonic())))
            except (asyncio.TimeoutError, TimeoutError):
                if time.monotonic() >= deadline:
                    raise LinkTimeout(f"{what}: no PARAM_VALUE within {timeout_s:.1f} s") from None

    async def get_param(self, sysid: int, name: str, timeout_s: float) -> float | None:
        conn = self._require()
        v = self._vehicle(sysid)
        m = await self._param_exchange(
            lambda m: m.get_srcSystem() == sysid and m.get_type() in ("PARAM_VALUE", "PARAM_ERROR")
            and _pid(m.param_id) == name,
            lambda: conn.mav.param_request_read_send(sysid, 1, name.encode(), -1),
            f"vehicle sysid {sysid}: reading parameter {name}", timeout_s)
        if m.get_type() == "PARAM_ERROR":
            return None
        v.param_types[name] = int(m.param_type)
        return _decode_param(v.flavour, m.param_value, int(m.param_type))

    async def set_param(self, sysid: int, name: str, value: float, timeout_s: float) -> None:
        conn = self._require()
        v = self._vehicle(sysid)
        deadline = time.monotonic() + timeout_s
        if name not in v.param_types:
            await self.get_param(sysid, name, timeout_s)
        ptype = v.param_types.get(name, mav.MAV_PARAM_TYPE_REAL32)
        wire = _encode_param(v.flavour, value, ptype)
        m = await self._param_exchange(
            lambda m: m.get_type() == "PARAM_VALUE" and m.get_srcSystem() == sysid and _pid(m.param_id) == name,
            lambda: conn.mav.param_set_send(sysid, 1, name.encode(), wire, ptype),
            f"vehicle sysid {sysid}: setting parameter {name}", max(0.0, deadline - time.monotonic()))
        got = _decode_param(v.flavour, m.param_value, int(m.param_type))
        if abs(got - value) > 1e-6 * max(1.0, abs(value)):
            raise FlightError(f"vehicle sysid {sysid}: parameter {name} reads {got} after setting {value}")

    async def arm(self, sysid: int, timeout_s: float) -> None:
        await self._command(sysid, mav.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), timeout_s, "arm")

    async def takeoff(self, sysid: int, alt_rel_m: float, timeout_s: float) -> None:
        v = self._vehicle(sysid)
        if v.flavour is Flavour.PX4:  # PX4 takes param7 as AMSL
            base = v.home[2] if v.home else (v.alt_amsl_m - (v.rel_alt_m if math.isfinite(v.rel_alt_m) else 0.0))
            alt = base + alt_rel_m
            params = (0.0, 0.0, 0.0, math.nan, math.nan, math.nan, alt)
        else:
            params = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, alt_rel_m)
        await self._command(sysid, mav.MAV_CMD_NAV_TAKEOFF, params, timeout_s, f"takeoff to {alt_rel_m:.1f} m")

    async def set_mode(self, sysid: int, mode: FlightMode, timeout_s: float) -> None:
        v = self._vehicle(sysid)
        deadline = time.monotonic() + timeout_s
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if v.armed else 0)
        if v.flavour is Flavour.PX4:
            if mode not in _PX4_SET:
                raise FlightError(f"vehicle sysid {sysid}: mode {mode.value} not supported on PX4")
            main, sub = _PX4_SET[mode]
            params: tuple[float, ...] = (float(base), float(main), float(sub))
        elif v.flavour is Flavour.ARDUPILOT:
            if mode not in _APM_SET:
                raise FlightError(f"vehicle sysid {sysid}: mode {mode.value} not supported on ArduPilot")
            params = (float(base), float(_APM_SET[mode]))
        else:
            raise FlightError(f"vehicle sysid {sysid}: unknown autopilot, cannot set mode {mode.value}")
        await self._command(sysid, mav.MAV_CMD_DO_SET_MODE, params, timeout_s, f"switch to {mode.value}")
        while decode_mode(v.flavour, v.custom_mode) is not mode:  # state comes from the heartbeat
            if time.monotonic() >= deadline:
                raise LinkTimeout(f"vehicle sysid {sysid}: heartbeat does not show {mode.value} "
                                  f"within {timeout_s:.1f} s")
            await asyncio.sleep(0.02)

    async def set_mission_current(self, sysid: int, seq: int, timeout_s: float) -> None:
        conn = self._require()
        self._vehicle(sysid)
        deadline = time.monotonic() + timeout_s
        while True:
            fut = self._future(lambda m: m.get_type() == "MISSION_CURRENT" and m.get_srcSystem() == sysid
                               and int(m.seq) == seq)
            conn.mav.mission_set_current_send(sysid, 1, seq)
            try:
                await asyncio.wait_for(fut, timeout=max(0.0, min(_RETRY_S, deadline - time.monotonic())))
                return
            except (asyncio.TimeoutError, TimeoutError):
                if time.monotonic() >= deadline:
                    raise LinkTimeout(f"vehicle sysid {sysid}: setting the current mission item to {seq}: "
                                      f"no MISSION_CURRENT showing it within {timeout_s:.1f} s") from None

    async def change_speed(self, sysid: int, ground_speed_mps: float, timeout_s: float) -> None:
        await self._command(sysid, mav.MAV_CMD_DO_CHANGE_SPEED, (1.0, float(ground_speed_mps), -1.0), timeout_s,
                            f"change speed to {ground_speed_mps:.2f} m/s")

    async def send_velocity_ned(self, sysid: int, vel_ned_mps: tuple[float, float, float], yaw_rad: float) -> None:
        conn = self._require()
        t_ms = int((self.clock.now_s() - self._t0) * 1000) & 0xFFFFFFFF
        vn, ve, vd = (float(c) for c in vel_ned_mps)
        conn.mav.set_position_target_local_ned_send(t_ms, sysid, 1, FRAME_LOCAL_NED, TYPE_MASK_VEL_YAW,
                                                    0.0, 0.0, 0.0, vn, ve, vd, 0.0, 0.0, 0.0, float(yaw_rad), 0.0)
        self.n_setpoints_sent += 1

    def snapshot_vehicle(self, sysid: int) -> _Vehicle | None:  # pragma: no cover - debugging aid
        v = self._records.get(sysid)
        return replace(v) if v else None


def _pid(raw: Any) -> str:
    s = raw if isinstance(raw, str) else raw.decode(errors="replace")
    return s.rstrip("\x00")


def _decode_param(flavour: Flavour, value: float, ptype: int) -> float:
    """PX4 sends integer parameters as the int's raw bytes in the float field; ArduPilot casts."""
    if flavour is Flavour.PX4 and ptype in _INT_PARAM_TYPES:
        return float(struct.unpack("<i", struct.pack("<f", value))[0])
    return float(value)


def _encode_param(flavour: Flavour, value: float, ptype: int) -> float:
    if flavour is Flavour.PX4 and ptype in _INT_PARAM_TYPES:
        return struct.unpack("<f", struct.pack("<i", int(round(value))))[0]
    return float(value)
