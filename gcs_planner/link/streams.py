"""Which telemetry streams a link asks each autopilot for, at what rate, and which it switches off.

Both backends ask the same (``MAV_CMD_SET_MESSAGE_INTERVAL``, 511, per message and vehicle) right
after the vehicle's first HEARTBEAT, once more :data:`REPEAT_AFTER_S` later (a request or its ACK
lost on UDP), and put every stream back to the autopilot's default rate when the link closes
(interval 0), so a vehicle is left streaming as it was found.

* :data:`NEEDED`: what the live loop and the flows read, at the rate they need it.
  GLOBAL_POSITION_INT carries the positions and velocities of every vehicle (own and fleet
  tracks, 20 Hz: the loop supervises at 15 Hz and decides at 10 Hz, and calls a position older
  than 1 s stale); the others feed the state (landed, home, health, GPS fix, mission progress).
  LOCAL_POSITION_NED is kept at a low rate for ``VehicleTelemetry.pos_local_ned_m`` (no geometry
  uses it: every vehicle's EKF origin differs).
* :data:`QUIET`: what a PX4 streams unasked on its API / GCS links, above 1 Hz, that nothing here
  reads.  Measured on PX4 v1.16 SITL (the shipped rig, ``tests/conformance`` / docs/live.md): its
  API link (14540 + i, MAVLink "onboard" mode) sent about 405 messages a second per vehicle, ATTITUDE
  alone at 100 Hz, while the loop reads about 30 of them.  Those are asked off (interval -1): on the
  real rig the link then carries about 60 messages a second.  ArduPilot sends nothing it was not
  asked for, so there is nothing to switch off (the requests are sent anyway: harmless).

PX4 keeps message intervals per MAVLink instance (per link), ArduPilot per serial port: a request
changes only the link it was sent on.
"""

from __future__ import annotations

from dataclasses import dataclass

MAV_CMD_SET_MESSAGE_INTERVAL = 511
REPEAT_AFTER_S = 3.0  # the requests are sent again this long after the first time [s]


@dataclass(frozen=True, slots=True)
class Stream:
    msg_id: int  # MAVLink message id
    name: str  # message name (MAVLink common)
    rate_hz: float  # asked rate [Hz]; 0: switched off

    @property
    def interval_us(self) -> float:
        """SET_MESSAGE_INTERVAL param2 [us]: -1 switches the stream off."""
        return 1e6 / self.rate_hz if self.rate_hz > 0 else -1.0


NEEDED: tuple[Stream, ...] = (
    Stream(33, "GLOBAL_POSITION_INT", 20.0),
    Stream(32, "LOCAL_POSITION_NED", 5.0),
    Stream(245, "EXTENDED_SYS_STATE", 2.0),
    Stream(242, "HOME_POSITION", 1.0),
    Stream(1, "SYS_STATUS", 2.0),
    Stream(24, "GPS_RAW_INT", 2.0),
    Stream(42, "MISSION_CURRENT", 2.0),
)

QUIET: tuple[Stream, ...] = tuple(Stream(i, n, 0.0) for i, n in (
    (30, "ATTITUDE"),  # PX4 API link 100 Hz
    (31, "ATTITUDE_QUATERNION"),  # 50 Hz
    (105, "HIGHRES_IMU"),  # 50 Hz
    (331, "ODOMETRY"),  # 30 Hz
    (141, "ALTITUDE"),  # 10 Hz
    (132, "DISTANCE_SENSOR"),  # 10 Hz
    (83, "ATTITUDE_TARGET"),  # 10 Hz
    (85, "POSITION_TARGET_LOCAL_NED"),  # 10 Hz
    (36, "SERVO_OUTPUT_RAW"),  # 10 Hz
    (74, "VFR_HUD"),  # 10 Hz
    (111, "TIMESYNC"),  # 10 Hz (PX4's time-sync requests; neither backend syncs time)
))


def requests() -> tuple[Stream, ...]:
    """Every SET_MESSAGE_INTERVAL a link sends a vehicle when it is first heard (needed, then quiet)."""
    return NEEDED + QUIET


def restores() -> tuple[int, ...]:
    """Message ids put back to the autopilot's default rate (interval 0) when the link closes."""
    return tuple(s.msg_id for s in requests())
