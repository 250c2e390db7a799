"""One mock autopilot: state, command handling, modes, setpoints, mission execution, geofence.

The fleet loop (one thread) calls :meth:`MockVehicle.handle` for every received message,
:meth:`MockVehicle.control` for the velocity command of a physics step and
:meth:`MockVehicle.post_step` with the new state (the step itself is
:func:`gcs_planner.dwa.vehicle_model.step`, batched over the fleet).  Frame: local NED [m] about the
vehicle's home (= EKF origin, GPS_GLOBAL_ORIGIN).  Protocol timeouts (offboard loss, GUIDED
timeout, arming delay, mission retries) run on the wall clock; motion runs on simulated time
(wall time x ``speedup``).  Public read accessors take the fleet lock.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from gcs_planner import geo
from gcs_planner.plan import GeoOrigin
from gcs_planner.dwa.vehicle_model import MultirotorLimits
from mission_io.items import MissionItem
from sitl_mock.faults import Faults
from sitl_mock.mission_server import MissionServer
from sitl_mock.modes import (LAND_MODES, MISSION_MODES, RTL_MODES, SETPOINT_MODES, ApMode,
                             Flavour, Px4Mode)
from sitl_mock.params import ParamStore
from sitl_mock import telemetry as tm

if TYPE_CHECKING:  # pragma: no cover
    from sitl_mock.fleet import MockFleet

log = logging.getLogger(__name__)

# MAV_RESULT
ACCEPTED, TEMP_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
# MAV_LANDED_STATE
ON_GROUND, IN_AIR, TAKEOFF, LANDING = 1, 2, 3, 4
FORCE_MAGIC = 21196

GLOBAL_SP_FRAMES = {0, 3, 5, 6, 10, 11}
LOCAL_SP_FRAMES = {1, 7, 8, 9}
FRESH_SETPOINT_S = 0.5  # PX4: a setpoint this recent allows switching to OFFBOARD
YAW_RATE_MAX = 1.5  # [rad/s] yaw slew limit


@dataclass(frozen=True, slots=True, kw_only=True)
class Setpoint:
    """A position/velocity target as the vehicle understood it (local NED about home)."""

    t_s: float  # receive time (time.monotonic) [s]
    msg: str  # SET_POSITION_TARGET_LOCAL_NED or SET_POSITION_TARGET_GLOBAL_INT
    frame: int  # MAV_FRAME as sent
    type_mask: int  # POSITION_TARGET_TYPEMASK as sent
    position_ned_m: tuple[float | None, float | None, float | None]  # per axis, None = ignored
    velocity_ned_mps: tuple[float | None, float | None, float | None]  # per axis, None = ignored
    yaw_rad: float | None  # absolute yaw [rad] or None
    yaw_rate_radps: float | None  # yaw rate [rad/s] or None

    @property
    def is_velocity_only(self) -> bool:
        return all(p is None for p in self.position_ned_m)


class MockVehicle:
    """A simulated PX4 or ArduCopter multirotor.  Create through :class:`MockFleet`."""

    def __init__(self, *, fleet: "MockFleet", sysid: int, flavour: Flavour,
                 home: tuple[float, float, float], limits: MultirotorLimits,
                 arm_delay_s: float, rate_hz: float, rng: np.random.Generator,
                 mav_factory: Any, record_max: int = 4000):
        self.fleet = fleet
        self.sysid = sysid
        self.flavour = flavour
        self.home = (float(home[0]), float(home[1]), float(home[2]))  # lat, lon [deg], AMSL [m]
        self.origin = GeoOrigin(lat_deg=self.home[0], lon_deg=self.home[1], alt_m=self.home[2])
        self.limits = limits
        self.arm_delay_s = float(arm_delay_s)
        self.rng = rng
        self.mav = mav_factory(sysid)  # message factory (encode only; links pack)
        self.faults = Faults()
        self.params = ParamStore(flavour, sysid)
        self.links: list[Any] = []
        self.boot_s = time.monotonic()
        # kinematic state (NED about home)
        self.pos = np.zeros(3)
        self.vel = np.zeros(3)
        self.yaw_rad = 0.0
        self.yaw_rate_radps = 0.0
        self.roll_rad = 0.0
        self.pitch_rad = 0.0
        self._geo: tuple[float, float, float] | None = None
        self.armed = False
        self.on_ground = True
        self._has_flown = False
        self._ground_since: float | None = None
        self.mode: Px4Mode | ApMode = Px4Mode.HOLD if flavour is Flavour.PX4 else ApMode.STABILIZE
        self.mode_history: list[tuple[float, Px4Mode | ApMode]] = [(self.boot_s, self.mode)]
        self.arm_history: list[tuple[float, bool]] = []
        # behaviour sub-state
        self._hold = np.zeros(3)
        self._takeoff_alt: float | None = None  # target altitude above home [m]
        self._rtl_phase = 0
        self._yaw_target: float | None = None
        self._yaw_rate_cmd: float | None = None
        self._rtl_alt = 0.0
        # setpoints
        self.last_setpoint: Setpoint | None = None
        self._sp_times: deque[float] = deque(maxlen=2000)
        self._guided_stopped = False
        # mission
        self.missions = MissionServer(self)
        self.mission_seq = 0
        self._mission_done = False
        self._mission_started = False  # ArduPilot: AUTO runs once started (MISSION_START / airborne)
        self._item_reached_sent = -1
        self._hold_until: float | None = None
        self._jumps: dict[int, int] = {}
        self._cruise_mps: float | None = None
        self._mission_ned: dict[int, np.ndarray] = {}
        self.reached: list[int] = []
        # fence
        self._fence: list[tuple[str, bool, Any]] = []  # (kind, inclusion, geometry)
        self.fence_breached = False
        self.fence_breach_count = 0
        self.fence_breach_time_s = 0.0
        # traffic / recording
        self.telemetry = tm.Telemetry(self, rate_hz)
        self.received: deque[tuple[float, Any]] = deque(maxlen=record_max)
        self.gcs_seen = False
        self.statustexts: deque[tuple[float, int, str]] = deque(maxlen=200)
        self._hb_next = 0.0
        self._hb_pending = False

    # ------------------------------------------------------------------ thread-safe accessors
    def _locked(self):
        return self.fleet._lock

    @property
    def position_ned_m(self) -> np.ndarray:
        """(3,) position [m] NED about home."""
        with self._locked():
            return self.pos.copy()

    @property
    def velocity_ned_mps(self) -> np.ndarray:
        """(3,) velocity [m/s] NED."""
        with self._locked():
            return self.vel.copy()

    @property
    def geodetic(self) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_amsl_m) now."""
        with self._locked():
            return self.geodetic_now()

    @property
    def airborne(self) -> bool:
        with self._locked():
            return not self.on_ground

    def mission(self, mission_type: int = 0) -> list[MissionItem]:
        """The items the vehicle holds (ArduPilot mission: item 0 is home)."""
        with self._locked():
            return self.missions.items(mission_type)

    def setpoint_rate_hz(self, window_s: float = 2.0) -> float:
        """Setpoint messages received per second over the last ``window_s`` seconds."""
        now = time.monotonic()
        with self._locked():
            n = sum(1 for t in self._sp_times if now - t <= window_s)
        return n / window_s

    def received_of(self, msg_type: str) -> list[Any]:
        """Recorded received messages of one type (oldest first)."""
        with self._locked():
            return [m for _, m in self.received if m.get_type() == msg_type]

    def modes_seen(self) -> list[Px4Mode | ApMode]:
        with self._locked():
            return [m for _, m in self.mode_history]

    def set_param(self, name: str, value: float) -> None:
        with self._locked():
            self.params.set(name, value)

    # ------------------------------------------------------------------ helpers
    def uptime_s(self) -> float:
        return time.monotonic() - self.boot_s

    def geodetic_now(self) -> tuple[float, float, float]:
        if self._geo is None:
            g = geo.enu_to_geodetic(geo.ned_to_enu(self.pos), self.origin)
            self._geo = (float(g[0]), float(g[1]), float(g[2]))
        return self._geo

    def ned_of(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> np.ndarray:
        enu = geo.geodetic_to_enu(np.array([lat_deg, lon_deg, alt_amsl_m]), self.origin)
        return geo.enu_to_ned(enu)

    def prearm_ok(self) -> bool:
        # ArduPilot reports the pre-arm bit good while still refusing to arm (see docs)
        return self.flavour is Flavour.ARDUPILOT or self.uptime_s() >= self.arm_delay_s

    def fence_enabled(self) -> bool:
        if self.flavour is Flavour.ARDUPILOT:
            return self.params.get("FENCE_ENABLE") >= 1
        return bool(self._fence)

    def landed_state(self) -> int:
        if self.on_ground:
            return ON_GROUND
        if self.mode in LAND_MODES or (self.mode in RTL_MODES and self._rtl_phase == 3):
            return LANDING
        if self._takeoff_alt is not None:
            return TAKEOFF
        return IN_AIR

    def _p(self, px4: str, ap: str, ap_scale: float = 1.0, default: float = 0.0) -> float:
        if self.flavour is Flavour.PX4:
            return self.params.get(px4, default)
        return self.params.get(ap, default) * ap_scale

    def cruise_mps(self) -> float:
        if self._cruise_mps is not None:
            return self._cruise_mps
        return self._p("MPC_XY_CRUISE", "WPNAV_SPEED", 0.01)

    def acc_radius_m(self) -> float:
        return max(0.3, self._p("NAV_ACC_RAD", "WPNAV_RADIUS", 0.01))

    def speed_up_mps(self) -> float:
        return self._p("MPC_TKO_SPEED", "WPNAV_SPEED_UP", 0.01)

    def speed_dn_mps(self) -> float:
        return self._p("MPC_Z_VEL_MAX_DN", "WPNAV_SPEED_DN", 0.01)

    def land_speed_mps(self) -> float:
        return self._p("MPC_LAND_SPEED", "LAND_SPEED", 0.01)

    # ------------------------------------------------------------------ output
    def emit(self, msg) -> None:
        """Broadcast ``msg`` on every link of this vehicle."""
        for link in self.links:
            self.fleet.send(self, link, msg)

    def reply(self, link, msg) -> None:
        """Send ``msg`` on one link (the one a request came in on)."""
        if link is None:
            self.emit(msg)
        else:
            self.fleet.send(self, link, msg)

    def statustext(self, link, severity: int, text: str) -> None:
        self.statustexts.append((time.monotonic(), severity, text))
        log.debug("sysid %d: %s", self.sysid, text)
        if self.flavour is Flavour.ARDUPILOT and not self.gcs_seen:
            return  # ArduPilot: STATUSTEXT starts once the ground station has spoken
        self.reply(link, self.mav.statustext_encode(severity, text.encode()[:50]))

    def heartbeat(self):
        armed = 128 if self.armed else 0
        if self.flavour is Flavour.PX4:
            base = 1 | 4 | 8 | 16 | armed
        else:
            base = 1 | 8 | 16 | 64 | armed
        state = 4 if self.armed else 3
        return self.mav.heartbeat_encode(2, self.flavour.mav_autopilot, base,
                                         self.mode.custom_mode, state)

    def send_heartbeat_now(self) -> None:
        """Queue an extra HEARTBEAT (state changed); sent after the current ACK / tick."""
        self._hb_pending = True

    def flush_heartbeat(self) -> None:
        if self._hb_pending:
            self._hb_pending = False
            self.emit(self.heartbeat())

    # ------------------------------------------------------------------ modes / arming
    def _set_mode(self, mode: Px4Mode | ApMode, reason: str = "") -> None:
        if mode == self.mode:
            return
        now = time.monotonic()
        leaving = self.mode
        self.mode = mode
        self.mode_history.append((now, mode))
        self._hold = self.pos.copy()
        self._takeoff_alt = None if mode is not Px4Mode.TAKEOFF else self._takeoff_alt
        self._rtl_phase = 0
        self._yaw_target = None
        self._guided_stopped = False
        if mode in MISSION_MODES and leaving not in MISSION_MODES:
            self._hold_until = None
            self._item_reached_sent = -1
            if self._mission_done:
                self._restart_mission()
            if self.flavour is Flavour.ARDUPILOT:
                self._mission_started = not self.on_ground
                if self.mission_seq == 0:
                    self.mission_seq = 1
        log.debug("sysid %d: mode %s -> %s %s", self.sysid, leaving.name, mode.name, reason)
        self.send_heartbeat_now()

    def _restart_mission(self) -> None:
        self.mission_seq = 1 if self.flavour is Flavour.ARDUPILOT else 0
        self._mission_done = False
        self._jumps.clear()
        self._cruise_mps = None
        self._item_reached_sent = -1

    def request_mode(self, mode: Px4Mode | ApMode, link=None) -> int:
        """Apply a mode-change request with the flavour's rules; returns a MAV_RESULT."""
        now = time.monotonic()
        if mode is Px4Mode.OFFBOARD:
            sp = self.last_setpoint
            if sp is None or now - sp.t_s > FRESH_SETPOINT_S:
                self.statustext(link, 6, "Switching to Offboard is currently not available")
                return TEMP_REJECTED
        if mode in MISSION_MODES:
            real = [it for it in self.missions.held[0]
                    if not (self.flavour is Flavour.ARDUPILOT and it.seq == 0)]
            if not real:
                if self.flavour is Flavour.PX4:
                    self.statustext(link, 6, "Switching to Mission is currently not available")
                    return TEMP_REJECTED
                self.statustext(link, 6, "Mode change to AUTO failed: no mission")
                return FAILED
        if mode is Px4Mode.TAKEOFF:
            if not self.armed and self.on_ground:
                self._takeoff_alt = None
            else:
                self._takeoff_alt = max(-self.pos[2], self.params.get("MIS_TAKEOFF_ALT"))
        self._set_mode(mode, "requested")
        return ACCEPTED

    def _arm(self, arm: bool, force: bool, link) -> int:
        now = time.monotonic()
        if arm:
            if self.armed:
                return ACCEPTED
            if self.faults.refuse_arm:
                if self.flavour is Flavour.PX4:
                    self.statustext(link, 2, "Arming denied: preflight checks failed")
                    return TEMP_REJECTED
                self.statustext(link, 2, "PreArm: refused (fault injected)")
                return FAILED
            if not force and now - self.boot_s < self.arm_delay_s:
                if self.flavour is Flavour.ARDUPILOT:
                    self.statustext(link, 2, "Arm: Need Position Estimate")
                    return FAILED
                self.statustext(link, 2, "Arming denied: Preflight Fail: ekf2 not ready")
                return TEMP_REJECTED
            if self.flavour is Flavour.ARDUPILOT and self.mode is ApMode.AUTO and not force:
                self.statustext(link, 2, "Arm: Mode not armable")
                return FAILED
            self.armed = True
            self._has_flown = False
            self._ground_since = None
            self.arm_history.append((now, True))
            self.send_heartbeat_now()
            return ACCEPTED
        if not self.armed:
            return ACCEPTED
        if not self.on_ground and not force:
            self.statustext(link, 4, "Disarming denied: not landed")
            return DENIED if self.flavour is Flavour.PX4 else FAILED
        self._disarm()
        return ACCEPTED

    def _disarm(self) -> None:
        self.armed = False
        self._takeoff_alt = None
        self._has_flown = False
        self.arm_history.append((time.monotonic(), False))
        if self.flavour is Flavour.PX4 and self.mode in (Px4Mode.TAKEOFF, Px4Mode.LAND, Px4Mode.RTL):
            self._set_mode(Px4Mode.HOLD, "disarmed")
        self.send_heartbeat_now()

    # ------------------------------------------------------------------ mission hooks
    def on_mission_changed(self, mission_type: int) -> None:
        if mission_type == 0:
            self._mission_ned.clear()
            self._restart_mission()
            items = self.missions.held[0]
            for it in items:
                if it.current and not (self.flavour is Flavour.ARDUPILOT and it.seq == 0):
                    self.mission_seq = it.seq
                    break
            self.emit(self.telemetry.mission_current())
        elif mission_type == 1:
            self._rebuild_fence()

    def set_mission_current(self, seq: int) -> bool:
        n = len(self.missions.held[0])
        if not 0 <= seq < max(n, 1):
            return False
        self.mission_seq = seq
        self._mission_done = False
        self._hold_until = None
        self._item_reached_sent = -1
        self.emit(self.telemetry.mission_current())
        return True

    def mission_total(self) -> int:
        return len(self.missions.held[0])

    def mission_state(self) -> int:
        n = len(self.missions.held[0]) - (1 if self.flavour is Flavour.ARDUPILOT else 0)
        if n <= 0:
            return 1  # NO_MISSION
        if self._mission_done:
            return 5  # COMPLETE
        if self.mode in MISSION_MODES:
            return 3  # ACTIVE
        return 2 if self.mission_seq <= (1 if self.flavour is Flavour.ARDUPILOT else 0) else 4

    # ------------------------------------------------------------------ input
    def handle(self, msg, link, now: float) -> None:
        """Act on one received message (already filtered by target_system)."""
        t = msg.get_type()
        if t == "BAD_DATA":
            return
        self.received.append((now, msg))
        self.gcs_seen = True
        if t == "HEARTBEAT":
            return
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if t == "COMMAND_LONG":
            self._on_command(msg, link, peer, is_int=False)
        elif t == "COMMAND_INT":
            self._on_command(msg, link, peer, is_int=True)
        elif t in ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT"):
            self._on_setpoint(msg, now)
        elif self.missions.handle(msg, link, now):
            pass
        elif t == "PARAM_REQUEST_LIST":
            for i in range(len(self.params)):
                self._send_param(link, self.params.by_index(i))
        elif t == "PARAM_REQUEST_READ":
            p = self.params.by_index(msg.param_index) if msg.param_index >= 0 else \
                self.params.lookup(_name(msg.param_id))
            if p is not None:
                self._send_param(link, p)
        elif t == "PARAM_SET":
            p = self.params.set_wire(_name(msg.param_id), msg.param_value, msg.param_type)
            if p is not None:
                self._send_param(None, p)
        elif t == "SET_MODE":
            mode = self._decode_custom_mode(msg.custom_mode)
            if mode is not None:
                self.request_mode(mode, link)
        elif t == "REQUEST_DATA_STREAM":
            self._on_request_data_stream(msg)
        elif t == "PING":
            if msg.target_system == 0:
                self.reply(link, self.mav.ping_encode(msg.time_usec, msg.seq, peer[0], peer[1]))
        elif t == "TIMESYNC":
            if msg.tc1 == 0:
                self.reply(link, self.mav.timesync_encode(time.monotonic_ns(), msg.ts1,
                                                          peer[0], peer[1]))

    def _send_param(self, link, p) -> None:
        if p is None:
            return
        m = self.mav.param_value_encode(p.name.encode(), self.params.encode(p), p.param_type,
                                        len(self.params), self.params.index_of(p.name))
        self.reply(link, m)

    def _decode_custom_mode(self, custom_mode: int) -> Px4Mode | ApMode | None:
        if self.flavour is Flavour.PX4:
            return Px4Mode.from_custom_mode(int(custom_mode))
        try:
            return ApMode(int(custom_mode))
        except ValueError:
            return None

    def _on_request_data_stream(self, msg) -> None:
        sid = int(msg.req_stream_id)
        groups = list(tm.DATA_STREAMS) if sid == 0 else [sid]
        rate = float(msg.req_message_rate)
        for g in groups:
            for mid in tm.DATA_STREAMS.get(g, ()):
                if msg.start_stop and rate > 0:
                    self.telemetry.set_interval(mid, 1.0 / rate)
                else:
                    self.telemetry.set_interval(mid, None)

    def _on_command(self, msg, link, peer, *, is_int: bool) -> None:
        cmd = int(msg.command)
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        if is_int:
            frame = int(msg.frame)
            lat = msg.x / 1e7 if frame in GLOBAL_SP_FRAMES else float(msg.x)
            lon = msg.y / 1e7 if frame in GLOBAL_SP_FRAMES else float(msg.y)
            p += [lat, lon, float(msg.z)]
        else:
            frame = 0
            p += [msg.param5, msg.param6, msg.param7]
        result, after = self._command(cmd, p, frame, is_int, link)
        self.reply(link, self.mav.command_ack_encode(cmd, result, 0, 0, peer[0], peer[1]))
        if after is not None:
            self.reply(link, after)

    def _command(self, cmd: int, p: list[float], frame: int, is_int: bool, link):
        """Execute a command; returns (MAV_RESULT, message to send after the ACK or None)."""
        if cmd == 400:  # COMPONENT_ARM_DISARM
            return self._arm(_f(p[0]) >= 0.5, _i(p[1]) == FORCE_MAGIC, link), None
        if cmd == 176:  # DO_SET_MODE
            if self.flavour is Flavour.PX4:
                mode = Px4Mode.from_main_sub(_i(p[1]), _i(p[2]))
            else:
                mode = self._decode_custom_mode(_i(p[1]))
            if mode is None:
                return DENIED, None
            return self.request_mode(mode, link), None
        if cmd == 22:  # NAV_TAKEOFF
            return self._takeoff_cmd(p[6], frame if is_int else None, link), None
        if cmd == 21:  # NAV_LAND
            return self.request_mode(Px4Mode.LAND if self.flavour is Flavour.PX4 else ApMode.LAND,
                                     link), None
        if cmd == 20:  # NAV_RETURN_TO_LAUNCH
            return self.request_mode(Px4Mode.RTL if self.flavour is Flavour.PX4 else ApMode.RTL,
                                     link), None
        if cmd == 300:  # MISSION_START
            first = _i(p[0])
            res = self.request_mode(Px4Mode.MISSION if self.flavour is Flavour.PX4 else ApMode.AUTO,
                                    link)
            if res == ACCEPTED:
                if first > 0:
                    self.set_mission_current(first)
                self._mission_started = True
            return res, None
        if cmd == 224:  # DO_SET_MISSION_CURRENT
            return (ACCEPTED if self.set_mission_current(_i(p[0])) else DENIED), None
        if cmd == 178:  # DO_CHANGE_SPEED
            if _f(p[1]) > 0:
                self._cruise_mps = float(p[1])
            return ACCEPTED, None
        if cmd == 192:  # DO_REPOSITION
            return self._reposition(p, frame if is_int else 0, link), None
        if cmd == 179:  # DO_SET_HOME: accepted, home stays the EKF origin in the mock
            return ACCEPTED, None
        if cmd == 512:  # REQUEST_MESSAGE
            m = self.telemetry.build(_i(p[0])) if _i(p[0]) != 0 else self.heartbeat()
            return (ACCEPTED, m) if m is not None else (UNSUPPORTED, None)
        if cmd == 520:  # REQUEST_AUTOPILOT_CAPABILITIES
            return ACCEPTED, self.telemetry.autopilot_version()
        if cmd == 511:  # SET_MESSAGE_INTERVAL
            mid, us = _i(p[0]), _f(p[1])
            if mid not in self.telemetry.builders or mid == tm.AUTOPILOT_VERSION:
                return UNSUPPORTED, None
            if us < 0:
                self.telemetry.set_interval(mid, None)
            elif us == 0:
                self.telemetry.set_interval(mid, tm.default_interval_for(mid, self.telemetry.rate_hz))
            else:
                self.telemetry.set_interval(mid, us / 1e6)
            return ACCEPTED, None
        if cmd == 510:  # GET_MESSAGE_INTERVAL
            mid = _i(p[0])
            iv = self.telemetry.intervals.get(mid)
            us = int(iv * 1e6) if iv else (0 if mid in self.telemetry.builders else -1)
            return ACCEPTED, self.mav.message_interval_encode(mid, us)
        return UNSUPPORTED, None

    def _takeoff_cmd(self, alt7: float, frame: int | None, link) -> int:
        if not self.armed:
            self.statustext(link, 4, "Takeoff denied: disarmed" if self.flavour is Flavour.PX4
                            else "Takeoff: not armed")
            return DENIED if self.flavour is Flavour.PX4 else FAILED
        if self.flavour is Flavour.ARDUPILOT:
            if self.mode is not ApMode.GUIDED:
                self.statustext(link, 4, "Takeoff: mode not GUIDED")
                return FAILED
            if not self.on_ground:
                return FAILED  # ArduCopter refuses a takeoff while flying
            alt = float(alt7) if math.isfinite(alt7) else 0.0
            if alt <= 0:
                alt = max(1.0, self.params.get("PILOT_TKOFF_ALT") / 100.0)
            self._takeoff_alt = alt
            self._hold = self.pos.copy()
            return ACCEPTED
        # PX4: param7 is AMSL; missing (NaN) or below home: MIS_TAKEOFF_ALT above home
        if frame == 3 or frame == 6:
            rel = float(alt7) if math.isfinite(alt7) else float("nan")
        else:
            rel = float(alt7) - self.home[2] if math.isfinite(alt7) else float("nan")
        if not (math.isfinite(rel) and rel > 0.5):
            rel = self.params.get("MIS_TAKEOFF_ALT")
        self._set_mode(Px4Mode.TAKEOFF, "takeoff command")
        self._takeoff_alt = rel
        self._hold = self.pos.copy()
        return ACCEPTED

    def _reposition(self, p: list[float], frame: int, link) -> int:
        if not self.armed or self.on_ground:
            return DENIED
        lat, lon, alt = p[4], p[5], p[6]
        cur = self.geodetic_now()
        lat = lat if math.isfinite(lat) and lat != 0 else cur[0]
        lon = lon if math.isfinite(lon) and lon != 0 else cur[1]
        if not math.isfinite(alt):
            alt = cur[2]
        elif frame in (3, 6):
            alt = alt + self.home[2]
        target = self.ned_of(lat, lon, alt)
        if self.flavour is Flavour.PX4:
            self._set_mode(Px4Mode.HOLD, "reposition")
        elif self.mode is not ApMode.GUIDED:
            return FAILED
        self._hold = target
        if self.flavour is Flavour.ARDUPILOT:  # GUIDED goes there through a position target
            self.last_setpoint = Setpoint(t_s=time.monotonic(), msg="DO_REPOSITION", frame=frame,
                                          type_mask=0xDF8, position_ned_m=tuple(target.tolist()),
                                          velocity_ned_mps=(None, None, None), yaw_rad=None,
                                          yaw_rate_radps=None)
        return ACCEPTED

    def _on_setpoint(self, msg, now: float) -> None:
        self._sp_times.append(now)
        mask = int(msg.type_mask)
        frame = int(msg.coordinate_frame)
        yaw = self.yaw_rad
        c, s = math.cos(yaw), math.sin(yaw)
        if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
            if frame not in LOCAL_SP_FRAMES:
                return
            pos = [msg.x, msg.y, msg.z]
            if frame in (7, 8, 9):  # offsets from the current position (body: rotated by yaw)
                if frame in (8, 9):
                    pos = [c * pos[0] - s * pos[1], s * pos[0] + c * pos[1], pos[2]]
                pos = [pos[i] + float(self.pos[i]) for i in range(3)]
            vel = [msg.vx, msg.vy, msg.vz]
            if frame in (8, 9):
                vel = [c * vel[0] - s * vel[1], s * vel[0] + c * vel[1], vel[2]]
        else:
            if frame not in GLOBAL_SP_FRAMES:
                return
            alt = float(msg.alt)
            if frame in (3, 6, 10, 11):
                alt += self.home[2]
            ned = self.ned_of(msg.lat_int / 1e7, msg.lon_int / 1e7, alt)
            pos = [float(ned[0]), float(ned[1]), float(ned[2])]
            vel = [msg.vx, msg.vy, msg.vz]
        pmask = [bool(mask & 1), bool(mask & 2), bool(mask & 4)]
        vmask = [bool(mask & 8), bool(mask & 16), bool(mask & 32)]
        sp = Setpoint(t_s=now, msg=msg.get_type(), frame=frame, type_mask=mask,
                      position_ned_m=tuple(None if pmask[i] else float(pos[i]) for i in range(3)),
                      velocity_ned_mps=tuple(None if vmask[i] else float(vel[i]) for i in range(3)),
                      yaw_rad=None if mask & 1024 else float(msg.yaw),
                      yaw_rate_radps=None if mask & 2048 else float(msg.yaw_rate))
        if self.flavour is Flavour.ARDUPILOT and self.mode is not ApMode.GUIDED:
            return  # ArduCopter ignores setpoints outside GUIDED (still counted for the rate)
        self.last_setpoint = sp
        self._guided_stopped = False

    # ------------------------------------------------------------------ flight logic
    def _goto(self, target: np.ndarray, speed_h: float, speed_up: float | None = None,
              speed_dn: float | None = None) -> np.ndarray:
        """Velocity command [m/s] NED flying to ``target`` with a braking profile."""
        lim = self.limits
        d = target - self.pos
        dh = math.hypot(d[0], d[1])
        a = 0.5 * lim.accel_max_mps2
        vmag = min(speed_h, math.sqrt(2 * a * dh), 0.8 * dh)
        cmd = np.zeros(3)
        if dh > 1e-6:
            cmd[0], cmd[1] = d[0] / dh * vmag, d[1] / dh * vmag
        up = self.speed_up_mps() if speed_up is None else speed_up
        dn = self.speed_dn_mps() if speed_dn is None else speed_dn
        az = 0.5 * lim.accel_z_max_mps2
        vz = math.copysign(min(math.sqrt(2 * az * abs(d[2])), 0.8 * abs(d[2])), d[2])
        cmd[2] = min(max(vz, -up), dn)
        if vmag > 1.0:
            self._yaw_target = math.atan2(d[1], d[0])
        return cmd

    def control(self, now: float, dt_s: float) -> np.ndarray:
        """Velocity command (3,) [m/s] NED for the next physics step of ``dt_s`` (sim seconds)."""
        if not self.armed:
            return np.zeros(3)
        mode = self.mode
        if self._takeoff_alt is not None and (mode is Px4Mode.TAKEOFF or mode is ApMode.GUIDED):
            tgt = np.array([self._hold[0], self._hold[1], -self._takeoff_alt])
            if abs(self.pos[2] - tgt[2]) < 0.15:
                self._takeoff_alt = None
                self._hold = tgt
                if mode is Px4Mode.TAKEOFF:
                    self._set_mode(Px4Mode.HOLD, "takeoff complete")
                else:  # ArduCopter GUIDED: hold the takeoff point
                    self.last_setpoint = None
            return self._goto(tgt, self.cruise_mps())
        if mode is Px4Mode.TAKEOFF:  # TAKEOFF mode without a target (armed after the switch)
            self._takeoff_alt = max(-self.pos[2], self.params.get("MIS_TAKEOFF_ALT"))
            return np.zeros(3)
        if mode in LAND_MODES:
            return self._land_cmd()
        if mode in RTL_MODES:
            return self._rtl_cmd()
        if mode in MISSION_MODES:
            return self._mission_cmd(now, dt_s)
        if mode in SETPOINT_MODES:
            return self._setpoint_cmd(now)
        # hold-like modes: stay put in the air, idle on the ground
        if self.on_ground:
            return np.zeros(3)
        return self._goto(self._hold, self.cruise_mps())

    def _land_cmd(self) -> np.ndarray:
        if self.on_ground:
            return np.zeros(3)
        tgt = np.array([self._hold[0], self._hold[1], 0.0])
        cmd = self._goto(tgt, self.cruise_mps())
        cmd[2] = self.land_speed_mps() if -self.pos[2] < 10.0 else max(self.speed_dn_mps(),
                                                                       self.land_speed_mps())
        return cmd

    def _rtl_cmd(self) -> np.ndarray:
        rtl_alt = self._p("RTL_RETURN_ALT", "RTL_ALT", 0.01)
        if self._rtl_phase == 0:
            self._rtl_alt = max(rtl_alt, -self.pos[2])
            self._rtl_phase = 1 if not self.on_ground else 3
        if self._rtl_phase == 1:  # climb
            tgt = np.array([self.pos[0], self.pos[1], -self._rtl_alt])
            if abs(self.pos[2] - tgt[2]) < 0.3:
                self._rtl_phase = 2
            return self._goto(np.array([self._hold[0], self._hold[1], -self._rtl_alt]),
                              self.cruise_mps())
        if self._rtl_phase == 2:  # return
            tgt = np.array([0.0, 0.0, -self._rtl_alt])
            if math.hypot(self.pos[0], self.pos[1]) < 0.5:
                self._rtl_phase = 3
                self._hold = np.array([0.0, 0.0, self.pos[2]])
            return self._goto(tgt, self.cruise_mps())
        self._hold[:2] = 0.0
        return self._land_cmd()

    def _setpoint_cmd(self, now: float) -> np.ndarray:
        sp = self.last_setpoint
        if self.flavour is Flavour.PX4:
            if sp is None or now - sp.t_s > self.params.get("COM_OF_LOSS_T"):
                act = int(self.params.get("COM_OBL_RC_ACT"))
                nxt = {3: Px4Mode.RTL, 4: Px4Mode.LAND}.get(act, Px4Mode.HOLD)
                self.statustext(None, 4, "Failsafe activated: offboard signal lost")
                self._set_mode(nxt, "offboard loss")
                return self._goto(self._hold, self.cruise_mps()) if not self.on_ground else np.zeros(3)
        else:
            if self.on_ground:
                return np.zeros(3)  # ArduCopter needs a takeoff command first
            if sp is None:
                return self._goto(self._hold, self.cruise_mps())
            if sp.is_velocity_only and now - sp.t_s > self.params.get("GUID_TIMEOUT"):
                if not self._guided_stopped:
                    self._guided_stopped = True
                    self._hold = self.pos + self.vel * 0.0
                return self._goto(self._hold, self.cruise_mps())
        assert sp is not None
        cmd = np.zeros(3)
        for i in range(3):
            pi, vi = sp.position_ned_m[i], sp.velocity_ned_mps[i]
            if pi is not None:
                err = pi - float(self.pos[i])
                cmd[i] = (vi or 0.0) + 0.8 * err
            elif vi is not None:
                cmd[i] = vi
            else:
                cmd[i] = 0.8 * (float(self._hold[i]) - float(self.pos[i])) if i == 2 else 0.0
        if any(p is not None for p in sp.position_ned_m[:2]):
            h = math.hypot(cmd[0], cmd[1])
            sp_h = self.limits.speed_max_mps
            if h > sp_h:
                cmd[:2] *= sp_h / h
        if sp.yaw_rad is not None:
            self._yaw_target = sp.yaw_rad
        elif sp.yaw_rate_radps is not None:
            self._yaw_target = None
            self._yaw_rate_cmd = sp.yaw_rate_radps
        if sp.position_ned_m[2] is None and sp.velocity_ned_mps[2] is None:
            pass
        else:
            self._hold[2] = self.pos[2]
        if self.on_ground and cmd[2] >= 0:
            return np.zeros(3)
        return cmd

    def _item_ned(self, it: MissionItem) -> np.ndarray:
        got = self._mission_ned.get(it.seq)
        if got is not None:
            return got
        cur = self.geodetic_now()
        lat = it.lat_deg if it.x != 0 or it.y != 0 else cur[0]
        lon = it.lon_deg if it.x != 0 or it.y != 0 else cur[1]
        if it.frame in (3, 6, 10, 11):
            alt = it.z + self.home[2]
        elif it.frame in (0, 5):
            alt = it.z
        else:
            alt = cur[2]
        ned = self.ned_of(lat, lon, alt)
        if it.x != 0 or it.y != 0:
            self._mission_ned[it.seq] = ned
        return ned

    def _reached(self, seq: int) -> None:
        if self._item_reached_sent != seq:
            self._item_reached_sent = seq
            self.reached.append(seq)
            self.emit(self.mav.mission_item_reached_encode(seq))

    def _advance(self, to: int | None = None) -> None:
        nxt = self.mission_seq + 1 if to is None else to
        n = len(self.missions.held[0])
        if nxt >= n:  # past the last item: done, MISSION_CURRENT stays at the last item
            nxt = max(0, n - 1)
            self._mission_done = True
            if self.flavour is Flavour.PX4:
                self.statustext(None, 6, "Mission finished, loitering")
        self.mission_seq = nxt
        self._hold_until = None
        self._hold = self.pos.copy()
        self.emit(self.telemetry.mission_current())

    def _mission_cmd(self, now: float, dt_s: float) -> np.ndarray:
        items = self.missions.held[0]
        ap = self.flavour is Flavour.ARDUPILOT
        if ap and self.on_ground and not self._mission_started:
            return np.zeros(3)  # ArduCopter: AUTO on the ground waits for MISSION_START
        if ap and self.mission_seq == 0:
            self.mission_seq = 1
        for _ in range(16):  # DO_ items run at once
            if self._mission_done or self.mission_seq >= len(items):
                return np.zeros(3) if self.on_ground else self._goto(self._hold, self.cruise_mps())
            it = items[self.mission_seq]
            c = it.command
            if c == 178:  # DO_CHANGE_SPEED
                if it.param2 > 0:
                    self._cruise_mps = float(it.param2)
                self._advance()
                continue
            if c == 177:  # DO_JUMP: param1 target seq, param2 repeat count (-1 forever)
                n = self._jumps.get(it.seq, 0)
                if it.param2 < 0 or n < int(it.param2):
                    self._jumps[it.seq] = n + 1
                    self._advance(int(it.param1))
                else:
                    self._advance()
                continue
            if c not in (16, 17, 18, 19, 20, 21, 22):
                self._advance()
                continue
            break
        if self._mission_done:
            return np.zeros(3) if self.on_ground else self._goto(self._hold, self.cruise_mps())
        it = items[self.mission_seq]
        c = it.command
        if c == 22:  # TAKEOFF
            alt = it.z if it.frame in (3, 6) else it.z - self.home[2]
            tgt = np.array([self._hold[0], self._hold[1], -max(alt, 1.0)])
            if abs(self.pos[2] - tgt[2]) < 0.3:
                self._reached(it.seq)
                self._advance()
            return self._goto(tgt, self.cruise_mps())
        if c == 20:  # RTL inside a mission
            cmd = self._rtl_cmd()
            if self._rtl_phase == 3 and self.on_ground:
                self._reached(it.seq)
                self._advance()
            return cmd
        tgt = self._item_ned(it)
        if c == 21:  # LAND at the item (or here)
            horiz = math.hypot(tgt[0] - self.pos[0], tgt[1] - self.pos[1])
            if horiz > self.acc_radius_m() and not self.on_ground:
                return self._goto(np.array([tgt[0], tgt[1], self.pos[2]]), self.cruise_mps())
            self._hold = np.array([tgt[0], tgt[1], 0.0])
            if self.on_ground:
                self._reached(it.seq)
                self._advance()
                return np.zeros(3)
            return self._land_cmd()
        cmd = self._goto(tgt, self.cruise_mps())
        if self._hold_until is None and float(np.linalg.norm(tgt - self.pos)) < self.acc_radius_m():
            self._reached(it.seq)
            hold = it.param1 if c in (16, 19) and math.isfinite(it.param1) else 0.0
            self._hold_until = self.fleet.sim_time + max(0.0, hold) if c != 17 else math.inf
        if self._hold_until is not None and self.fleet.sim_time >= self._hold_until:
            self._advance()
        return cmd

    def post_step(self, new_pos: np.ndarray, new_vel: np.ndarray, dt_s: float, now: float) -> None:
        """Take the stepped state (ground contact, yaw, attitude, landing, fence, failsafes)."""
        if new_pos[2] >= 0.0:  # at or below ground
            new_pos[2] = 0.0
            if new_vel[2] >= 0.0:
                new_vel[:] = 0.0
                new_pos[:2] = self.pos[:2]
        acc = (new_vel - self.vel) / max(dt_s, 1e-6)
        self.pos, self.vel = new_pos, new_vel
        self._geo = None
        alt = -new_pos[2]
        was_ground = self.on_ground
        self.on_ground = alt < 0.05 and new_vel[2] >= -0.05
        if not self.on_ground:
            self._has_flown = True
        if self.on_ground and not was_ground:
            self._hold = self.pos.copy()
        # yaw
        yr = 0.0
        if self._yaw_target is not None:
            err = (self._yaw_target - self.yaw_rad + math.pi) % (2 * math.pi) - math.pi
            yr = max(-YAW_RATE_MAX, min(YAW_RATE_MAX, err / max(dt_s, 1e-6), 2.0 * err))
        elif self._yaw_rate_cmd is not None and self.mode in SETPOINT_MODES:
            yr = max(-YAW_RATE_MAX, min(YAW_RATE_MAX, self._yaw_rate_cmd))
        if self.on_ground:
            yr = 0.0
        self.yaw_rate_radps = yr
        self.yaw_rad = (self.yaw_rad + yr * dt_s) % (2 * math.pi)
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        a_fwd, a_right = c * acc[0] + s * acc[1], -s * acc[0] + c * acc[1]
        self.pitch_rad = -math.atan2(a_fwd, 9.81)
        self.roll_rad = math.atan2(a_right, 9.81)
        # auto-disarm after landing
        if self.armed and self.on_ground and self._has_flown:  # (simulated time)
            t_sim = self.fleet.sim_time
            if self._ground_since is None:
                self._ground_since = t_sim
            elif t_sim - self._ground_since >= self._p("COM_DISARM_LAND", "DISARM_DELAY", 0.2):
                self._disarm()
        else:
            self._ground_since = None
        if self.armed and self._fence:
            self._check_fence(now)

    # ------------------------------------------------------------------ geofence
    def _rebuild_fence(self) -> None:
        fence: list[tuple[str, bool, Any]] = []
        items = self.missions.held[1]
        i = 0
        while i < len(items):
            it = items[i]
            if it.command in (5003, 5004):
                ned = self.ned_of(it.lat_deg, it.lon_deg, self.home[2])
                fence.append(("circle", it.command == 5003, (float(ned[0]), float(ned[1]),
                                                              float(it.param1))))
                i += 1
            elif it.command in (5001, 5002):
                n = max(3, int(it.param1))
                pts = items[i:i + n]
                poly = np.array([self.ned_of(p.lat_deg, p.lon_deg, self.home[2])[:2] for p in pts])
                fence.append(("polygon", it.command == 5001, poly))
                i += n
            else:
                i += 1
        self._fence = fence

    def _inside_fence(self) -> bool:
        """True when the current position violates a fence element."""
        n, e = float(self.pos[0]), float(self.pos[1])
        for kind, inclusion, g in self._fence:
            if kind == "circle":
                inside = math.hypot(n - g[0], e - g[1]) <= g[2]
            else:
                inside = _point_in_polygon(n, e, g)
            if inside != inclusion:
                return True
        return False

    def _check_fence(self, now: float) -> None:
        if self.flavour is Flavour.ARDUPILOT and not self.fence_enabled():
            return
        breach = self._inside_fence()
        if breach and not self.fence_breached:
            self.fence_breached = True
            self.fence_breach_count += 1
            self.fence_breach_time_s = self.uptime_s()
            if self.flavour is Flavour.PX4:
                self.statustext(None, 2, "Geofence violation")
                act = int(self.params.get("GF_ACTION"))
                nxt = {2: Px4Mode.HOLD, 3: Px4Mode.RTL, 5: Px4Mode.LAND}.get(act)
            else:
                self.statustext(None, 2, "Fence Breached")
                act = int(self.params.get("FENCE_ACTION"))
                nxt = {1: ApMode.RTL, 2: ApMode.LAND, 3: ApMode.SMART_RTL, 4: ApMode.BRAKE,
                       5: ApMode.SMART_RTL}.get(act)
            self.emit(self.telemetry.sys_status())
            if self.flavour is Flavour.ARDUPILOT:
                self.emit(self.telemetry.fence_status())
            if nxt is not None:
                self._set_mode(nxt, "geofence")
        elif not breach and self.fence_breached:
            self.fence_breached = False
            self.statustext(None, 6, "Geofence: back inside" if self.flavour is Flavour.PX4
                            else "Fence breach cleared")
            self.emit(self.telemetry.sys_status())

    # ------------------------------------------------------------------ periodic
    def periodic(self, now: float) -> None:
        """Heartbeat, telemetry streams and mission retries due at ``now``."""
        if now >= self._hb_next:
            self._hb_next = now + 1.0
            self._hb_pending = True
        self.flush_heartbeat()
        for mid in self.telemetry.due(now):
            m = self.telemetry.build(mid)
            if m is not None:
                self.emit(m)
                if mid == tm.GLOBAL_POSITION_INT:
                    self.fleet.relay_position(self, m)
        self.missions.tick(now)


def _f(x: float, default: float = 0.0) -> float:
    """A command param as float; NaN (unused) -> ``default``."""
    x = float(x)
    return x if math.isfinite(x) else default


def _i(x: float, default: int = 0) -> int:
    """A command param as int; NaN (unused) -> ``default``."""
    x = float(x)
    return int(round(x)) if math.isfinite(x) else default


def _name(pid) -> str:
    if isinstance(pid, bytes):
        pid = pid.decode(errors="replace")
    return pid.split("\x00", 1)[0]


def _point_in_polygon(x: float, y: float, poly: np.ndarray) -> bool:
    """Even-odd rule; ``poly`` (P, 2)."""
    inside = False
    n = len(poly)
    for i in range(n):
        x1, y1 = poly[i]
        x2, y2 = poly[(i + 1) % n]
        if (y1 > y) != (y2 > y):
            xi = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if xi > x:
                inside = not inside
    return inside
