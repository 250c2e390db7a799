"""One mock autopilot: state, accessors, output, message dispatch and the control loop hooks.

The fleet loop (one thread) calls :meth:`MockVehicle.handle` for every received message,
:meth:`MockVehicle.control` for the velocity command of a physics step and
:meth:`MockVehicle.post_step` with the new state (the step itself is
:func:`gcs_planner.dwa.vehicle_model.step`, batched over the fleet).  Frame: local NED [m] about the
vehicle's home (= EKF origin, GPS_GLOBAL_ORIGIN).  Protocol timeouts (offboard loss, GUIDED
timeout, arming delay, mission retries) run on the wall clock; motion runs on simulated time
(wall time x ``speedup``).  Public read accessors take the fleet lock.

The behaviour is split by job into mixins that :class:`MockVehicle` composes:
:mod:`sitl_mock.commands` (commands, arming, modes), :mod:`sitl_mock.offboard` (setpoints),
:mod:`sitl_mock.mission_exec` (flying the mission), :mod:`sitl_mock.geofence` (fence) and
:mod:`sitl_mock.flight` (guidance and the post-step state); MAVLink enum values are in
:mod:`sitl_mock.constants`.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from typing import TYPE_CHECKING, Any

import numpy as np

from gcs_planner import geo
from gcs_planner.plan import GeoOrigin
from gcs_planner.dwa.vehicle_model import MultirotorLimits
from mission_io.items import MissionItem
from sitl_mock.commands import CommandsMixin
# (the noqa: F401 names are re-exported: importable from sitl_mock.vehicle as before the split)
from sitl_mock.constants import (ACCEPTED, DENIED, FAILED, FORCE_MAGIC,  # noqa: F401
                                 GLOBAL_SP_FRAMES, IN_AIR, LANDING, LOCAL_SP_FRAMES, ON_GROUND,
                                 TAKEOFF, TEMP_REJECTED, UNSUPPORTED)
from sitl_mock.faults import Faults
from sitl_mock.flight import YAW_RATE_MAX, FlightMixin  # noqa: F401
from sitl_mock.geofence import FenceMixin
from sitl_mock.mission_exec import MissionExecMixin
from sitl_mock.mission_server import MissionServer
from sitl_mock.modes import (LAND_MODES, MISSION_MODES, RTL_MODES, SETPOINT_MODES, ApMode,
                             Flavour, Px4Mode)
from sitl_mock.offboard import FRESH_SETPOINT_S, OffboardMixin, Setpoint  # noqa: F401
from sitl_mock.params import ParamStore
from sitl_mock.signing import setup_signing
from sitl_mock import telemetry as tm

if TYPE_CHECKING:  # pragma: no cover
    from sitl_mock.fleet import MockFleet

log = logging.getLogger(__name__)


class MockVehicle(CommandsMixin, OffboardMixin, MissionExecMixin, FenceMixin, FlightMixin):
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
        self.faults = Faults(fleet.clock)
        self.params = ParamStore(flavour, sysid)
        self.links: list[Any] = []
        self.boot_s = fleet.clock.now_s()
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
        self._mode_before_land: Px4Mode | ApMode | None = None  # the mode a landing began in
        self.arm_history: list[tuple[float, bool]] = []
        # behaviour sub-state
        self._hold = np.zeros(3)
        self._takeoff_alt: float | None = None  # target altitude above home [m]
        self._takeoff_from_ground = True  # the take-off in progress began on the ground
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
        self.reached_at: list[tuple[int, float]] = []  # (seq, fleet clock time [s]) of each MISSION_ITEM_REACHED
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
        self.signing: Any = None  # gcs_planner.link.signing.Verifier when signing (sitl_mock.signing)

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
        """Setpoint messages received per second over the last ``window_s`` seconds (of the fleet's clock)."""
        now = self.fleet.clock.now_s()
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

    def place_airborne(self, alt_rel_m: float, mode: Px4Mode | ApMode | None = None) -> None:
        """Start this vehicle flying: armed, ``alt_rel_m`` above home over it, holding, in ``mode``
        (default PX4 HOLD = AUTO.LOITER, ArduCopter BRAKE), as a vehicle is after an earlier flight
        that ended in a hold.  Call before the fleet starts, or under its lock."""
        if not alt_rel_m > 0.5:
            raise ValueError(f"alt_rel_m must be > 0.5 m, got {alt_rel_m}")
        now = self.fleet.clock.now_s()
        self.pos = np.array([self.pos[0], self.pos[1], -float(alt_rel_m)])
        self.vel = np.zeros(3)
        self._geo = None
        self.armed = True
        self.on_ground = False
        self._has_flown = True
        self._ground_since = None
        self._takeoff_alt = None
        self.arm_history.append((now, True))
        self.mode = mode if mode is not None else (Px4Mode.HOLD if self.flavour is Flavour.PX4 else ApMode.BRAKE)
        self.mode_history.append((now, self.mode))
        self._hold = self.pos.copy()
        self.send_heartbeat_now()

    # ------------------------------------------------------------------ helpers
    def uptime_s(self) -> float:
        return self.fleet.clock.now_s() - self.boot_s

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

    def landed_state(self) -> int:
        if self.on_ground:
            return ON_GROUND
        if self.mode in LAND_MODES or (self.mode in RTL_MODES and self._rtl_phase == 3):
            return LANDING
        if self._takeoff_alt is not None and self._takeoff_from_ground:
            return TAKEOFF  # measured (conformance flying.again): a take-off begun in the air stays IN_AIR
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
        self.statustexts.append((self.fleet.clock.now_s(), severity, text))
        log.debug("sysid %d: %s", self.sysid, text)
        if self.flavour is Flavour.ARDUPILOT and not self.gcs_seen:
            return  # ArduPilot: STATUSTEXT starts once the ground station has spoken
        raw = text.encode()
        if self.flavour is Flavour.PX4 and len(raw) > 50:  # PX4 sends a long text in 50-byte chunks
            self._text_id = getattr(self, "_text_id", 0) % 65535 + 1  # with one id (measured)
            for k in range(0, len(raw), 50):
                self.reply(link, self.mav.statustext_encode(severity, raw[k:k + 50], self._text_id, k // 50))
            return
        self.reply(link, self.mav.statustext_encode(severity, raw[:50]))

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
        elif self.missions.handle(msg, link, time.monotonic()):  # the mission protocol: wall seconds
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
        elif t == "SETUP_SIGNING":
            setup_signing(self, msg, link)
        elif t == "REQUEST_DATA_STREAM":
            self._on_request_data_stream(msg, link)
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

    def _on_request_data_stream(self, msg, link=None) -> None:
        sid = int(msg.req_stream_id)
        groups = list(tm.DATA_STREAMS) if sid == 0 else [sid]
        rate = float(msg.req_message_rate)
        for g in groups:
            for mid in tm.DATA_STREAMS.get(g, ()):
                if msg.start_stop and rate > 0:
                    self.telemetry.set_interval(mid, 1.0 / rate, link)
                else:
                    self.telemetry.set_interval(mid, None, link)

    # ------------------------------------------------------------------ control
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
        if mode is ApMode.LOITER:
            # a pilot's mode: with no RC override, SITL's throttle stick is at its minimum and the
            # copter descends at PILOT_SPEED_UP (2.5 m/s) and lands, still armed (measured on the rig)
            cmd = self._goto(np.array([self._hold[0], self._hold[1], 0.0]), self.cruise_mps())
            cmd[2] = self.params.get("PILOT_SPEED_UP", 250.0) / 100.0
            return cmd
        return self._goto(self._hold, self.cruise_mps())

    # ------------------------------------------------------------------ periodic
    def periodic(self, now: float) -> None:
        """Heartbeat, telemetry streams and mission retries due at ``now``."""
        if now >= self._hb_next:
            self._hb_next = now + 1.0
            self._hb_pending = True
        self.flush_heartbeat()
        built: dict[int, object] = {}  # one message per id and tick, sent on every link it is due on
        for link, mid in self.telemetry.due(now):
            m = built.get(mid)
            if m is None:
                m = built[mid] = self.telemetry.build(mid, now)
            if m is not None:
                self.fleet.send(self, link, m)
                if mid == tm.GLOBAL_POSITION_INT and link is self.links[0]:
                    self.fleet.relay_position(self, m)
        self.missions.tick(time.monotonic())  # retries as a ground station expects them: wall seconds


def _name(pid) -> str:
    if isinstance(pid, bytes):
        pid = pid.decode(errors="replace")
    return pid.split("\x00", 1)[0]
