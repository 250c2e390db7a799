"""Telemetry streams of one mock vehicle: which messages, how often, and how each is built.

PX4 streams everything unasked (fast streams at ``rate_hz``, default 20 Hz).  ArduPilot sends
only HEARTBEAT until the ground station asks (MAV_CMD_SET_MESSAGE_INTERVAL per message, or the
older REQUEST_DATA_STREAM per stream group).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Callable

from sitl_mock.modes import Flavour

if TYPE_CHECKING:  # pragma: no cover
    from sitl_mock.vehicle import MockVehicle

# message ids
SYS_STATUS, GPS_RAW_INT, ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT = 1, 24, 30, 32, 33
MISSION_CURRENT, GPS_GLOBAL_ORIGIN, VFR_HUD, FENCE_STATUS = 42, 49, 74, 162
AUTOPILOT_VERSION, HOME_POSITION, EXTENDED_SYS_STATE = 148, 242, 245
BATTERY_STATUS, EKF_STATUS_REPORT = 147, 193  # EKF_STATUS_REPORT: ArduPilot dialect only
FAST = (GLOBAL_POSITION_INT, LOCAL_POSITION_NED, ATTITUDE)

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


def default_intervals(flavour: Flavour, rate_hz: float) -> dict[int, float]:
    """msg id -> interval [s] streamed from boot (empty for ArduPilot)."""
    if flavour is Flavour.ARDUPILOT:
        return {}
    fast = 1.0 / rate_hz
    return {GLOBAL_POSITION_INT: fast, LOCAL_POSITION_NED: fast, ATTITUDE: fast,
            GPS_RAW_INT: 0.2, VFR_HUD: 0.25, SYS_STATUS: 1.0, EXTENDED_SYS_STATE: 1.0,
            HOME_POSITION: 1.0, GPS_GLOBAL_ORIGIN: 1.0, MISSION_CURRENT: 1.0}


def default_interval_for(msg_id: int, rate_hz: float) -> float:
    """Interval [s] used when a client asks for a message at its 'default rate'."""
    return 1.0 / rate_hz if msg_id in FAST else (0.2 if msg_id == GPS_RAW_INT else 1.0)


class Telemetry:
    """Schedules and builds one vehicle's streamed messages."""

    def __init__(self, vehicle: "MockVehicle", rate_hz: float):
        self.v = vehicle
        self.rate_hz = rate_hz
        self.intervals: dict[int, float] = default_intervals(vehicle.flavour, rate_hz)
        self._next: dict[int, float] = {}
        self.builders: dict[int, Callable[[], object]] = {
            SYS_STATUS: self.sys_status, GPS_RAW_INT: self.gps_raw_int, ATTITUDE: self.attitude,
            LOCAL_POSITION_NED: self.local_position_ned,
            GLOBAL_POSITION_INT: self.global_position_int, MISSION_CURRENT: self.mission_current,
            GPS_GLOBAL_ORIGIN: self.gps_global_origin, VFR_HUD: self.vfr_hud,
            FENCE_STATUS: self.fence_status, AUTOPILOT_VERSION: self.autopilot_version,
            HOME_POSITION: self.home_position, EXTENDED_SYS_STATE: self.extended_sys_state,
            BATTERY_STATUS: self.battery_status,
        }
        if vehicle.flavour is Flavour.ARDUPILOT:
            self.builders[EKF_STATUS_REPORT] = self.ekf_status_report

    def set_interval(self, msg_id: int, interval_s: float | None) -> None:
        """Stream ``msg_id`` every ``interval_s`` seconds (None or <= 0: stop)."""
        if interval_s is None or interval_s <= 0:
            self.intervals.pop(msg_id, None)
            self._next.pop(msg_id, None)
        else:
            self.intervals[msg_id] = float(interval_s)

    def due(self, now: float) -> list[int]:
        """Message ids due at ``now``; advances their schedule."""
        out = []
        for mid, iv in self.intervals.items():
            nxt = self._next.get(mid)
            if nxt is None or now >= nxt:
                out.append(mid)
                nxt = now + iv if (nxt is None or now - nxt > iv) else nxt + iv
                self._next[mid] = nxt
        return out

    def build(self, msg_id: int):
        b = self.builders.get(msg_id)
        return b() if b is not None else None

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


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi
