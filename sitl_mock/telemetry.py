"""Telemetry streams of one mock vehicle: which messages, how often, on which link, and how each is built.

PX4 streams everything unasked, at the rates the real one was measured at on each kind of link
(the shipped PX4 v1.16 SITL rig, conformance probe ``streams.unasked``, docs/sitl_mock.md): its API
link (a vehicle's own link, MAVLink "onboard" mode, about 405 messages a second, ATTITUDE at 100 Hz)
and its GCS link (the shared link, "normal" mode); a ``rate_hz`` given to the fleet sets
GLOBAL_POSITION_INT, LOCAL_POSITION_NED and ATTITUDE to that rate on every link instead.  ArduPilot
sends only HEARTBEAT until the ground station asks (MAV_CMD_SET_MESSAGE_INTERVAL per message, or the
older REQUEST_DATA_STREAM per stream group).  Both keep their rates per link: a request changes the
link it came in on (as PX4's MAVLink instances and ArduPilot's serial ports do).

Cheap to generate: messages with real content (positions, attitude, state) are built when due;
the others (:data:`FILLER`: IMU, odometry, servo outputs, remote ID, ...) carry plausible content
rebuilt once a second and are re-sent in between with only the sequence number and CRC redone
(``MockFleet.send``).  Messages the mock's MAVLink dialect lacks (CURRENT_MODE, EVENT, ...; below
1 Hz on the real one) are not sent.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any, Callable

from sitl_mock.modes import Flavour

if TYPE_CHECKING:  # pragma: no cover
    from sitl_mock.vehicle import MockVehicle

# message ids
SYS_STATUS, GPS_RAW_INT, ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT = 1, 24, 30, 32, 33
MISSION_CURRENT, GPS_GLOBAL_ORIGIN, VFR_HUD, FENCE_STATUS = 42, 49, 74, 162
AUTOPILOT_VERSION, HOME_POSITION, EXTENDED_SYS_STATE = 148, 242, 245
BATTERY_STATUS, EKF_STATUS_REPORT = 147, 193  # EKF_STATUS_REPORT: ArduPilot dialect only
SYSTEM_TIME, PING, SCALED_PRESSURE, ATTITUDE_QUATERNION, SERVO_OUTPUT_RAW = 2, 4, 29, 31, 36
ATTITUDE_TARGET, POSITION_TARGET_LOCAL_NED, HIGHRES_IMU, TIMESYNC = 83, 85, 105, 111
DISTANCE_SENSOR, ALTITUDE, ESTIMATOR_STATUS, VIBRATION, ODOMETRY = 132, 141, 230, 241, 331
OPEN_DRONE_ID_LOCATION, OPEN_DRONE_ID_SYSTEM = 12901, 12904
FAST = (GLOBAL_POSITION_INT, LOCAL_POSITION_NED, ATTITUDE)

# PX4 v1.16 SITL, measured on the shipped rig (10 s counts, pymavlink, a GCS heartbeat at 1 Hz,
# nothing asked): msg id -> rate [Hz].  API link = a vehicle's own link (14540 + i).
PX4_API_HZ: dict[int, float] = {
    ATTITUDE: 100.0, GLOBAL_POSITION_INT: 50.0, ATTITUDE_QUATERNION: 50.0, HIGHRES_IMU: 50.0,
    LOCAL_POSITION_NED: 30.0, ODOMETRY: 30.0, TIMESYNC: 10.0, ALTITUDE: 10.0, DISTANCE_SENSOR: 10.0,
    ATTITUDE_TARGET: 10.0, POSITION_TARGET_LOCAL_NED: 10.0, SERVO_OUTPUT_RAW: 10.0, VFR_HUD: 10.0,
    GPS_RAW_INT: 8.0, EXTENDED_SYS_STATE: 5.0, SYS_STATUS: 5.0, MISSION_CURRENT: 1.0,
    ESTIMATOR_STATUS: 1.0, OPEN_DRONE_ID_LOCATION: 1.0, OPEN_DRONE_ID_SYSTEM: 1.0, PING: 1.0,
    SCALED_PRESSURE: 1.0, SYSTEM_TIME: 1.0, BATTERY_STATUS: 0.5, HOME_POSITION: 0.5, VIBRATION: 0.5,
}
# GCS link = the shared link (14550, every vehicle), MAVLink "normal" mode.
PX4_GCS_HZ: dict[int, float] = {
    ATTITUDE: 50.0, ATTITUDE_QUATERNION: 50.0, GLOBAL_POSITION_INT: 50.0, LOCAL_POSITION_NED: 50.0,
    ATTITUDE_TARGET: 50.0, POSITION_TARGET_LOCAL_NED: 50.0, SERVO_OUTPUT_RAW: 50.0, GPS_RAW_INT: 5.0,
    VFR_HUD: 4.0, MISSION_CURRENT: 1.0, ALTITUDE: 1.0, EXTENDED_SYS_STATE: 1.0, OPEN_DRONE_ID_LOCATION: 1.0,
    OPEN_DRONE_ID_SYSTEM: 1.0, SCALED_PRESSURE: 1.0, SYS_STATUS: 1.0, BATTERY_STATUS: 0.5,
    DISTANCE_SENSOR: 0.5, ESTIMATOR_STATUS: 0.5, HOME_POSITION: 0.5,
}
# measured (conformance streams.asked): ArduCopter answers SET_MESSAGE_INTERVAL for these DENIED
ARDUPILOT_CANNOT = (ODOMETRY, ALTITUDE, TIMESYNC)
# content rebuilt once a second (nothing reads it; only the load matters), re-sent in between
FILLER = frozenset({ATTITUDE_QUATERNION, HIGHRES_IMU, ODOMETRY, ALTITUDE, DISTANCE_SENSOR, ATTITUDE_TARGET,
                    POSITION_TARGET_LOCAL_NED, SERVO_OUTPUT_RAW, ESTIMATOR_STATUS, OPEN_DRONE_ID_LOCATION,
                    OPEN_DRONE_ID_SYSTEM, SCALED_PRESSURE, VIBRATION, BATTERY_STATUS})
FILLER_REFRESH_S = 1.0
MAX_PER_TICK = 8  # at most this many of one stream per link and loop tick

# REQUEST_DATA_STREAM groups (ArduPilot GCS_MAVLink streams, reduced to what the mock sends)
DATA_STREAMS = {
    1: (GPS_RAW_INT,),  # RAW_SENSORS
    2: (SYS_STATUS, GPS_RAW_INT, MISSION_CURRENT, FENCE_STATUS, EXTENDED_SYS_STATE,
        BATTERY_STATUS),  # EXTENDED_STATUS
    6: (GLOBAL_POSITION_INT, LOCAL_POSITION_NED),  # POSITION
    10: (ATTITUDE,),  # EXTRA1
    11: (VFR_HUD,),  # EXTRA2
    12: (HOME_POSITION, GPS_GLOBAL_ORIGIN, EKF_STATUS_REPORT),  # EXTRA3 (mock: the low-rate ones)
}

SENSORS = (1 | 2 | 4 | 8 | 32 | 1024 | 2048 | 4096 | 8192 | 16384 | 32768 | 0x200000 | 0x2000000)
GEOFENCE_BIT = 0x100000
PREARM_BIT = 0x10000000


def default_intervals(flavour: Flavour, rate_hz: float | None, shared: bool = False) -> dict[int, float]:
    """msg id -> interval [s] streamed unasked on one link: PX4's API link rates (``shared``: its
    GCS link's), the fast trio at ``rate_hz`` when given; empty for ArduPilot."""
    if flavour is Flavour.ARDUPILOT:
        return {}
    table = dict(PX4_GCS_HZ if shared else PX4_API_HZ)
    if rate_hz:
        table.update({mid: float(rate_hz) for mid in FAST})
    return {mid: 1.0 / hz for mid, hz in table.items()}


def default_interval_for(msg_id: int, rate_hz: float | None, flavour: Flavour = Flavour.PX4,
                         shared: bool = False) -> float:
    """Interval [s] used when a client asks for a message at its 'default rate' (interval 0): the
    link's unasked rate, else the mock's old defaults (fast trio ``rate_hz`` or 20 Hz, GPS 5 Hz, 1 Hz)."""
    iv = default_intervals(flavour, rate_hz, shared).get(msg_id)
    if iv is not None:
        return iv
    fast = 1.0 / (rate_hz or 20.0)
    return fast if msg_id in FAST else (0.2 if msg_id == GPS_RAW_INT else 1.0)


class Telemetry:
    """Schedules (per link) and builds one vehicle's streamed messages."""

    def __init__(self, vehicle: "MockVehicle", rate_hz: float | None):
        self.v = vehicle
        self.rate_hz = rate_hz  # None: PX4's measured rates
        self._links: dict[int, tuple[Any, dict[int, float]]] = {}  # id(link) -> (link, msg id -> interval [s])
        self._next: dict[tuple[int, int], float] = {}  # (id(link), msg id) -> next due time
        self._filler: dict[int, tuple[float, object]] = {}  # msg id -> (built at, message)
        self.builders: dict[int, Callable[[], object]] = {
            SYS_STATUS: self.sys_status, GPS_RAW_INT: self.gps_raw_int, ATTITUDE: self.attitude,
            LOCAL_POSITION_NED: self.local_position_ned,
            GLOBAL_POSITION_INT: self.global_position_int, MISSION_CURRENT: self.mission_current,
            GPS_GLOBAL_ORIGIN: self.gps_global_origin, VFR_HUD: self.vfr_hud,
            FENCE_STATUS: self.fence_status, AUTOPILOT_VERSION: self.autopilot_version,
            HOME_POSITION: self.home_position, EXTENDED_SYS_STATE: self.extended_sys_state,
            BATTERY_STATUS: self.battery_status, SYSTEM_TIME: self.system_time, PING: self.ping,
            SCALED_PRESSURE: self.scaled_pressure, ATTITUDE_QUATERNION: self.attitude_quaternion,
            SERVO_OUTPUT_RAW: self.servo_output_raw, ATTITUDE_TARGET: self.attitude_target,
            POSITION_TARGET_LOCAL_NED: self.position_target_local_ned, HIGHRES_IMU: self.highres_imu,
            TIMESYNC: self.timesync, DISTANCE_SENSOR: self.distance_sensor, ALTITUDE: self.altitude,
            ESTIMATOR_STATUS: self.estimator_status, VIBRATION: self.vibration, ODOMETRY: self.odometry,
            OPEN_DRONE_ID_LOCATION: self.open_drone_id_location, OPEN_DRONE_ID_SYSTEM: self.open_drone_id_system,
        }
        if vehicle.flavour is Flavour.ARDUPILOT:
            self.builders[EKF_STATUS_REPORT] = self.ekf_status_report
            for mid in ARDUPILOT_CANNOT:
                del self.builders[mid]

    def _of(self, link: Any) -> dict[int, float]:
        """The intervals of ``link`` (its defaults the first time it is seen)."""
        e = self._links.get(id(link))
        if e is None or e[0] is not link:
            iv = {mid: t for mid, t in default_intervals(self.v.flavour, self.rate_hz, getattr(link, "kind", "") == "gcs").items()
                  if mid in self.builders}
            e = self._links[id(link)] = (link, iv)
        return e[1]

    @property
    def intervals(self) -> dict[int, float]:
        """msg id -> the shortest interval [s] it is streamed at on any of the vehicle's links."""
        out: dict[int, float] = {}
        for link in self.v.links:
            for mid, iv in self._of(link).items():
                out[mid] = min(iv, out.get(mid, math.inf))
        return out

    def intervals_on(self, link: Any) -> dict[int, float]:
        """msg id -> interval [s] on one link (a copy)."""
        return dict(self._of(link))

    def set_interval(self, msg_id: int, interval_s: float | None, link: Any = None) -> None:
        """Stream ``msg_id`` every ``interval_s`` seconds on ``link`` (None: on every link; an
        interval None or <= 0: stop)."""
        for lk in ([link] if link is not None else list(self.v.links)):
            iv = self._of(lk)
            if interval_s is None or interval_s <= 0:
                iv.pop(msg_id, None)
                self._next.pop((id(lk), msg_id), None)
            else:
                iv[msg_id] = float(interval_s)

    def default_interval(self, msg_id: int, link: Any) -> float | None:
        """The interval [s] of a request for the 'default rate' (interval 0) on ``link``; None: off
        (measured, conformance streams.asked: an ArduCopter's default is its SRn_ rate, 0 on SITL)."""
        if self.v.flavour is Flavour.ARDUPILOT:
            return None
        return default_interval_for(msg_id, self.rate_hz, self.v.flavour, getattr(link, "kind", "") == "gcs")

    def due(self, now: float) -> list[tuple[Any, int]]:
        """(link, msg id) due at ``now`` over the vehicle's links, a pair once per interval passed
        (a stream faster than the fleet's loop, ATTITUDE at 100 Hz on a 50 Hz loop, gets two per
        tick; at most :data:`MAX_PER_TICK`); advances their schedules."""
        out = []
        for link in self.v.links:
            lid = id(link)
            for mid, iv in self._of(link).items():
                key = (lid, mid)
                nxt = self._next.get(key)
                if nxt is None:
                    out.append((link, mid))
                    self._next[key] = now + iv
                elif now >= nxt:
                    k = min(MAX_PER_TICK, int((now - nxt) / iv) + 1)
                    out.extend([(link, mid)] * k)
                    nxt += k * iv
                    self._next[key] = now + iv if now - nxt > iv else nxt  # fell far behind: re-anchor
        return out

    def build(self, msg_id: int, now: float | None = None):
        """The message ``msg_id`` as of now (a :data:`FILLER` one: as of its last rebuild, at most
        :data:`FILLER_REFRESH_S` ago; the same object in between, so the fleet can re-send its frame)."""
        b = self.builders.get(msg_id)
        if b is None:
            return None
        if msg_id in FILLER:
            now = time.monotonic() if now is None else now
            got = self._filler.get(msg_id)
            if got is None or now - got[0] >= FILLER_REFRESH_S:
                got = self._filler[msg_id] = (now, b())
            return got[1]
        return b()

    # -- builders -----------------------------------------------------------------------------
    def _boot_ms(self) -> int:
        return int(self.v.uptime_s() * 1000) & 0xFFFFFFFF

    def sys_status(self):
        v = self.v
        present = SENSORS | PREARM_BIT | GEOFENCE_BIT
        health = SENSORS | (PREARM_BIT if v.prearm_ok() else 0)
        if not v.fence_breached:
            health |= GEOFENCE_BIT
        enabled = SENSORS | PREARM_BIT | (GEOFENCE_BIT if v.fence_enabled() else 0)
        return v.mav.sys_status_encode(present, enabled, health, 250, 16200, 500, 90, 0, 0,
                                       0, 0, 0, 0)

    def gps_raw_int(self):
        v = self.v
        lat, lon, alt = v.geodetic_now()
        vn, ve, _ = v.vel
        gs = math.hypot(vn, ve)
        cog = int(round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100)) if gs > 0.2 else 65535
        return v.mav.gps_raw_int_encode(int(v.uptime_s() * 1e6), 3, int(round(lat * 1e7)),
                                        int(round(lon * 1e7)), int(round(alt * 1000)), 80, 120,
                                        int(gs * 100), cog, 14)

    def attitude(self):
        v = self.v
        return v.mav.attitude_encode(self._boot_ms(), v.roll_rad, v.pitch_rad,
                                     _wrap(v.yaw_rad), 0.0, 0.0, v.yaw_rate_radps)

    def local_position_ned(self):
        v = self.v
        p, u = v.pos, v.vel
        return v.mav.local_position_ned_encode(self._boot_ms(), float(p[0]), float(p[1]),
                                               float(p[2]), float(u[0]), float(u[1]), float(u[2]))

    def global_position_int(self):
        v = self.v
        lat, lon, alt = v.geodetic_now()
        u = v.vel
        hdg = int(round(math.degrees(v.yaw_rad) % 360.0 * 100)) % 36000
        return v.mav.global_position_int_encode(
            self._boot_ms(), int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
            int(round(-v.pos[2] * 1000)), int(round(u[0] * 100)), int(round(u[1] * 100)),
            int(round(u[2] * 100)), hdg)

    def mission_current(self):
        v = self.v
        return v.mav.mission_current_encode(v.mission_seq, v.mission_total(), v.mission_state(), 0)

    def gps_global_origin(self):
        lat, lon, alt = self.v.home
        return self.v.mav.gps_global_origin_encode(int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                   int(round(alt * 1000)),
                                                   int(self.v.uptime_s() * 1e6))

    def vfr_hud(self):
        v = self.v
        gs = math.hypot(v.vel[0], v.vel[1])
        hdg = int(math.degrees(v.yaw_rad) % 360.0)
        return v.mav.vfr_hud_encode(gs, gs, hdg, 50 if v.armed else 0, float(v.geodetic_now()[2]),
                                    float(-v.vel[2]))

    def fence_status(self):
        v = self.v
        return v.mav.fence_status_encode(1 if v.fence_breached else 0, v.fence_breach_count,
                                         3 if v.fence_breached else 0,
                                         int(v.fence_breach_time_s * 1000) & 0xFFFFFFFF)

    def autopilot_version(self):
        v = self.v
        caps = (1 | 2 | 4 | 8 | 128 | 256 | 8192 | 16384 | 32768)  # MISSION_FLOAT/INT, PARAM_FLOAT,
        # COMMAND_INT, SET_POSITION_TARGET_LOCAL_NED / GLOBAL_INT, MAVLINK2, MISSION_FENCE / RALLY
        caps |= 16 if v.flavour is Flavour.PX4 else 131072  # PARAM_ENCODE_BYTEWISE / C_CAST
        if v.flavour is Flavour.PX4:
            sw = (1 << 24) | (16 << 16) | (0 << 8) | 255  # 1.16.0 release
        else:
            sw = (4 << 24) | (6 << 16) | (0 << 8) | 255  # 4.6.0 official
        uid = 0x4D4F434B00000000 | v.sysid  # "MOCK" + sysid
        return v.mav.autopilot_version_encode(caps, sw, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                              0x26AC, 0x0011, uid)

    def home_position(self):
        lat, lon, alt = self.v.home
        return self.v.mav.home_position_encode(int(round(lat * 1e7)), int(round(lon * 1e7)),
                                               int(round(alt * 1000)), 0.0, 0.0, 0.0,
                                               [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
                                               int(self.v.uptime_s() * 1e6))

    def battery_status(self):
        cells = [4050] * 4 + [65535] * 6
        return self.v.mav.battery_status_encode(0, 1, 1, 2500, cells, 500, -1, -1, 90)

    def ekf_status_report(self):
        flags = 1 | 2 | 4 | 8 | 16 | 32 | 128 | 256 | 512  # attitude, velocities, positions, pred.
        return self.v.mav.ekf_status_report_encode(flags, 0.05, 0.05, 0.05, 0.02, 0.0)

    def extended_sys_state(self):
        return self.v.mav.extended_sys_state_encode(0, self.v.landed_state())

    def system_time(self):
        return self.v.mav.system_time_encode(int(time.time() * 1e6), self._boot_ms())

    def ping(self):
        return self.v.mav.ping_encode(int(self.v.uptime_s() * 1e6), int(self.v.uptime_s()) & 0xFFFFFFFF, 0, 0)

    def timesync(self):
        return self.v.mav.timesync_encode(0, time.monotonic_ns())

    def scaled_pressure(self):
        alt = -float(self.v.pos[2])
        return self.v.mav.scaled_pressure_encode(self._boot_ms(), 1013.25 - 0.12 * alt, 0.0, 2000, 0)

    def _q(self):
        v = self.v
        cr, sr = math.cos(v.roll_rad / 2), math.sin(v.roll_rad / 2)
        cp, sp = math.cos(v.pitch_rad / 2), math.sin(v.pitch_rad / 2)
        cy, sy = math.cos(v.yaw_rad / 2), math.sin(v.yaw_rad / 2)
        return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                cr * cp * sy - sr * sp * cy]

    def attitude_quaternion(self):
        return self.v.mav.attitude_quaternion_encode(self._boot_ms(), *self._q(), 0.0, 0.0, self.v.yaw_rate_radps,
                                                     [0.0] * 4)

    def attitude_target(self):
        return self.v.mav.attitude_target_encode(self._boot_ms(), 7, self._q(), 0.0, 0.0, 0.0, 0.5 if self.v.armed else 0.0)

    def position_target_local_ned(self):
        p = self.v._hold
        return self.v.mav.position_target_local_ned_encode(self._boot_ms(), 1, 0, float(p[0]), float(p[1]),
                                                           float(p[2]), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def servo_output_raw(self):
        pwm = 1500 if self.v.armed else 900
        return self.v.mav.servo_output_raw_encode(int(self.v.uptime_s() * 1e6) & 0xFFFFFFFF, 0, *([pwm] * 4),
                                                  *([0] * 4), *([0] * 8))

    def highres_imu(self):
        return self.v.mav.highres_imu_encode(int(self.v.uptime_s() * 1e6), 0.0, 0.0, -9.81, 0.0, 0.0,
                                             self.v.yaw_rate_radps, 0.2, 0.0, 0.4, 1013.25, 0.0,
                                             -float(self.v.pos[2]), 20.0, 0x1FFF, 0)

    def odometry(self):
        v = self.v
        p, u = v.pos, v.vel
        nan21 = [math.nan] + [0.0] * 20
        return v.mav.odometry_encode(int(v.uptime_s() * 1e6), 1, 8, float(p[0]), float(p[1]), float(p[2]),
                                     self._q(), float(u[0]), float(u[1]), float(u[2]), 0.0, 0.0,
                                     v.yaw_rate_radps, nan21, nan21, 0, 2, 100)

    def distance_sensor(self):
        h = max(0.0, -float(self.v.pos[2]))
        return self.v.mav.distance_sensor_encode(self._boot_ms(), 10, 4000, int(min(h * 100, 4000)), 1, 0, 25, 0,
                                                 0.0, 0.0, [0.0] * 4, 0)

    def altitude(self):
        _, _, amsl = self.v.geodetic_now()
        rel = -float(self.v.pos[2])
        return self.v.mav.altitude_encode(int(self.v.uptime_s() * 1e6), amsl, amsl, -rel, rel, math.nan, math.nan)

    def estimator_status(self):
        return self.v.mav.estimator_status_encode(int(self.v.uptime_s() * 1e6), 0x3FF, 0.1, 0.1, 0.1, 0.1, 0.0, 0.0,
                                                  0.5, 0.8)

    def vibration(self):
        return self.v.mav.vibration_encode(int(self.v.uptime_s() * 1e6), 0.01, 0.01, 0.01, 0, 0, 0)

    def open_drone_id_location(self):
        v = self.v
        lat, lon, alt = v.geodetic_now()
        return v.mav.open_drone_id_location_encode(0, 0, [0] * 20, 2 if v.armed else 1, 0, 0, 0,
                                                   int(round(lat * 1e7)), int(round(lon * 1e7)), alt, alt, 0,
                                                   -float(v.pos[2]), 1, 1, 1, 1, 0.0, 1)

    def open_drone_id_system(self):
        lat, lon, _ = self.v.home
        return self.v.mav.open_drone_id_system_encode(0, 0, [0] * 20, 0, 0, int(round(lat * 1e7)),
                                                      int(round(lon * 1e7)), 1, 0, -1000.0, -1000.0, 0, 0,
                                                      -1000.0, 0)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi
