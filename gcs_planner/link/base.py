"""The one interface between the live layer and MAVLink: :class:`Link`.

Two backends implement it (``pymavlink_link.PymavlinkLink``, ``mavsdk_link.MavsdkLink``); the live
loop (``gcs_planner.live``) and the tests only see this module.  Everything a backend reports is a
frozen snapshot with units in the names; time stamps are seconds of the link's ``clock``
(:mod:`gcs_planner.clock`: ``time.monotonic()`` by default, a ``ScaledClock`` shared with the mock
and the live loop in tests that fly faster than real time).  Every awaitable method takes a
``timeout_s`` bound, in wall seconds (it protects the process from a silent network), and raises
:class:`LinkTimeout` (what was awaited, which vehicle) when it runs out, or :class:`FlightError`
when the vehicle refused (with the autopilot's STATUSTEXT reason when one arrived).

Frames: ``vel_ned_mps`` north/east/down [m/s]; geodetic lat/lon [deg] and altitude AMSL [m].
Traffic from ADSB_VEHICLE is decoded as v_n = v cos(hdg), v_e = v sin(hdg), v_d = -ver_velocity.
"""

from __future__ import annotations

import abc
import asyncio
import math
from collections import deque
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Awaitable, Callable, TypeVar

from gcs_planner.clock import REAL_CLOCK, Clock
from gcs_planner.errors import LinkTimeout

T = TypeVar("T")

MAVSDK_NO_SIGNING = ("the mavsdk backend cannot sign (MAVSDK's Python binding has no MAVLink 2 signing): "
                     "use --backend pymavlink")


class Flavour(Enum):
    """Autopilot family (from HEARTBEAT.autopilot): picks the mode encoding."""

    UNKNOWN = "unknown"
    PX4 = "px4"
    ARDUPILOT = "ardupilot"


class FlightMode(Enum):
    """Flight modes the live loop cares about, independent of the autopilot family.

    ``OFFBOARD`` is PX4 OFFBOARD or ArduCopter GUIDED: the mode in which velocity setpoints act;
    ``MISSION`` is PX4 AUTO.MISSION or ArduCopter AUTO: the autopilot flies the mission it holds.
    """

    UNKNOWN = "unknown"
    MANUAL = "manual"  # PX4 manual/altctl/posctl/stabilized, ArduPilot STABILIZE/ALT_HOLD/...
    TAKEOFF = "takeoff"
    HOLD = "hold"  # PX4 AUTO.LOITER, ArduPilot LOITER / BRAKE
    OFFBOARD = "offboard"  # PX4 OFFBOARD, ArduPilot GUIDED
    MISSION = "mission"
    RTL = "rtl"
    LAND = "land"
    OTHER = "other"


class LandedState(Enum):
    """EXTENDED_SYS_STATE.landed_state (or inferred from the relative altitude)."""

    UNKNOWN = "unknown"
    ON_GROUND = "on_ground"
    IN_AIR = "in_air"
    TAKING_OFF = "taking_off"
    LANDING = "landing"


@dataclass(frozen=True, slots=True, kw_only=True)
class VehicleTelemetry:
    """Latest known state of one vehicle (one sysid).  Times are the link's clock [s]; 0.0 = never."""

    sysid: int  # MAVLink system id
    flavour: Flavour  # autopilot family
    mode: FlightMode  # current flight mode (from the last HEARTBEAT)
    armed: bool  # HEARTBEAT base_mode armed bit
    landed: LandedState  # landed state
    lat_deg: float  # WGS-84 latitude [deg]; NaN before the first position
    lon_deg: float  # WGS-84 longitude [deg]
    alt_amsl_m: float  # altitude AMSL [m]
    rel_alt_m: float  # altitude above home [m]
    vel_ned_mps: tuple[float, float, float]  # velocity north/east/down [m/s]
    pos_local_ned_m: tuple[float, float, float] | None  # LOCAL_POSITION_NED (own EKF origin) [m]
    home_lat_deg: float  # home latitude [deg]; NaN if unknown
    home_lon_deg: float  # home longitude [deg]
    home_alt_amsl_m: float  # home altitude AMSL [m]
    position_ok: bool  # global position estimate is usable
    home_ok: bool  # home position is known
    t_heartbeat_s: float  # monotonic time of the last HEARTBEAT [s]
    t_position_s: float  # monotonic time of the last position update [s]

    def position_age_s(self, now_s: float) -> float:
        """Seconds since the last position update (inf if none)."""
        return math.inf if self.t_position_s <= 0 else now_s - self.t_position_s

    def heartbeat_age_s(self, now_s: float) -> float:
        """Seconds since the last heartbeat (inf if none)."""
        return math.inf if self.t_heartbeat_s <= 0 else now_s - self.t_heartbeat_s

    @property
    def has_position(self) -> bool:
        return math.isfinite(self.lat_deg) and math.isfinite(self.lon_deg) and math.isfinite(self.alt_amsl_m)


@dataclass(slots=True, kw_only=True)
class VehicleRecord:
    """Mutable per-sysid state a backend keeps while it listens; :meth:`snapshot` turns it into
    the frozen :class:`VehicleTelemetry` callers see.  Backends subclass it for their own fields."""

    sysid: int  # MAVLink system id
    flavour: Flavour = Flavour.UNKNOWN
    armed: bool = False
    landed: LandedState = LandedState.UNKNOWN
    lat_deg: float = math.nan  # [deg]
    lon_deg: float = math.nan  # [deg]
    alt_amsl_m: float = math.nan  # [m]
    rel_alt_m: float = math.nan  # [m]
    vel_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m/s]
    local_ned: tuple[float, float, float] | None = None  # [m]
    home: tuple[float, float, float] | None = None  # (lat [deg], lon [deg], alt AMSL [m])
    t_hb: float = 0.0  # monotonic time of the last HEARTBEAT [s]
    t_pos: float = 0.0  # monotonic time of the last position [s]
    texts: deque = field(default_factory=lambda: deque(maxlen=32))  # last STATUSTEXTs
    n_texts: int = 0  # STATUSTEXT received in total
    mission_seq: int = -1  # MISSION_CURRENT.seq; -1 = never heard
    mission_total: int = -1  # MISSION_CURRENT.total (0xFFFF / -1: not sent by the autopilot)
    t_mission_current: float = 0.0  # monotonic time of the last MISSION_CURRENT [s]
    reached: deque = field(default_factory=lambda: deque(maxlen=256))  # (seq, monotonic time [s]) per MISSION_ITEM_REACHED
    t_mode_accepted: float = math.nan  # monotonic time of the last mode change ACKed ACCEPTED [s]; NaN: not known

    def on_mission_current(self, seq: int, total: int, now_s: float) -> None:
        """Record one MISSION_CURRENT (both backends decode the message themselves)."""
        self.mission_seq, self.mission_total, self.t_mission_current = int(seq), int(total), now_s

    def on_item_reached(self, seq: int, now_s: float) -> None:
        """Record one MISSION_ITEM_REACHED, as sent (ArduCopter's 65535 on entering AUTO included)."""
        self.reached.append((int(seq), now_s))

    def snapshot(self, *, mode: FlightMode, landed: LandedState, position_ok: bool,
                 home_ok: bool) -> VehicleTelemetry:
        """The frozen view, with what the backend derives (mode, landed state, the two oks)."""
        home = self.home or (math.nan, math.nan, math.nan)
        return VehicleTelemetry(
            sysid=self.sysid, flavour=self.flavour, mode=mode, armed=self.armed, landed=landed,
            lat_deg=self.lat_deg, lon_deg=self.lon_deg, alt_amsl_m=self.alt_amsl_m,
            rel_alt_m=self.rel_alt_m, vel_ned_mps=self.vel_ned, pos_local_ned_m=self.local_ned,
            home_lat_deg=home[0], home_lon_deg=home[1], home_alt_amsl_m=home[2],
            position_ok=position_ok, home_ok=home_ok, t_heartbeat_s=self.t_hb, t_position_s=self.t_pos)


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionStatus:
    """Where a vehicle is in the mission it flies: MISSION_CURRENT and MISSION_ITEM_REACHED.

    ``reached`` holds every MISSION_ITEM_REACHED as sent, oldest first (a bounded history): an
    ArduCopter switched to AUTO in flight first sends seq 65535, which is no item; callers that
    map seqs to items ignore seqs outside the mission."""

    sysid: int
    current_seq: int  # MISSION_CURRENT.seq; -1 before the first one
    total: int  # MISSION_CURRENT.total; -1 if unknown
    t_current_s: float  # monotonic time of the last MISSION_CURRENT [s]; 0.0 = never
    reached: tuple[tuple[int, float], ...]  # (seq, monotonic receive time [s])


@dataclass(frozen=True, slots=True, kw_only=True)
class TrafficTrack:
    """One ADSB_VEHICLE track, decoded to NED velocity.  ``t_s`` is when it was received."""

    icao: int  # ICAO_address (track id)
    lat_deg: float  # [deg]
    lon_deg: float  # [deg]
    alt_amsl_m: float  # [m]
    vel_ned_mps: tuple[float, float, float]  # v_n = v cos(hdg), v_e = v sin(hdg), v_d = -v_up [m/s]
    tslc_s: float  # time since last contact reported by the source [s]
    t_s: float  # monotonic receive time [s]
    callsign: str = ""

    def age_s(self, now_s: float) -> float:
        """Seconds since the position was measured: receive age plus the reported tslc."""
        return now_s - self.t_s + max(self.tslc_s, 0.0)


def adsb_velocity_ned(hor_velocity_cms: float, heading_cdeg: float, ver_velocity_cms: float) -> tuple[float, float, float]:
    """ADSB_VEHICLE units -> NED velocity [m/s].  ``ver_velocity`` is positive up."""
    v = hor_velocity_cms / 100.0
    hdg = math.radians(heading_cdeg / 100.0)
    return (v * math.cos(hdg), v * math.sin(hdg), -ver_velocity_cms / 100.0)


class Link(abc.ABC):
    """A MAVLink link to one or several vehicles (told apart by sysid).

    Lifecycle: ``await link.open(timeout_s)`` -> use -> ``await link.close()`` (also an async
    context manager).  Snapshot accessors (``vehicles``, ``telemetry``, ``traffic``) never block.
    """

    url: str
    clock: Clock = REAL_CLOCK  # what the receive time stamps are measured on (a backend takes it in __init__)

    @abc.abstractmethod
    async def open(self, timeout_s: float) -> None:
        """Open the connection (bind / connect); LinkError if it cannot be opened."""

    @abc.abstractmethod
    async def close(self) -> None:
        """Close the connection; idempotent."""

    @abc.abstractmethod
    async def wait_heartbeat(self, sysid: int, timeout_s: float) -> Flavour:
        """Wait for a HEARTBEAT from autopilot ``sysid``; returns its flavour.  LinkTimeout."""

    # What a backend keeps while it listens (set in its __init__): per sysid a VehicleRecord,
    # per ICAO address the latest TrafficTrack.  The three readers below serve every backend.
    _records: dict[int, VehicleRecord]
    _traffic: dict[int, TrafficTrack]

    # A raw-MAVLink tap (a flight record's .tlog): called as tap(unix_s, frame) for every packet the
    # backend sees, ``frame`` being the packet's bytes or a callable returning them (to be called off
    # the event loop's thread).  Set it before ``open``.  What a backend can give: see set_raw_tap.
    _raw_tap: Callable[[float, Any], None] | None = None

    def set_raw_tap(self, tap: Callable[[float, Any], None] | None) -> None:
        """Tap this link's MAVLink (None: stop).  The tap must not block (it runs on the event loop's
        thread, or on the backend's); what it receives depends on the backend (docs/live.md)."""
        self._raw_tap = tap

    def stats(self) -> dict[str, int]:
        """Counters that show whether this link kept up (backend-specific names, docs/live.md):
        pymavlink ``received`` and ``lost`` (sequence gaps: packets the socket or the path dropped);
        mavsdk ``dropped_callbacks`` (MAVSDK's, process-wide)."""
        return {}

    def heard(self) -> tuple[int, ...]:
        """Every sysid heard on this link so far, of any kind (autopilots, receivers, relayed, a
        source that sends no HEARTBEAT)."""
        return tuple(sorted(self._heard))

    _heard: set[int] = frozenset()  # type: ignore[assignment]  # backends keep their own set

    def vehicles(self) -> tuple[int, ...]:
        """Sysids of the autopilots heard on this link so far."""
        return tuple(sorted(self._records))

    @abc.abstractmethod
    def telemetry(self, sysid: int) -> VehicleTelemetry | None:
        """Latest snapshot of ``sysid`` (None if never heard)."""

    def traffic(self) -> tuple[TrafficTrack, ...]:
        """Latest ADSB_VEHICLE track per ICAO address heard on this link."""
        return tuple(self._traffic.values())

    def status_texts(self, sysid: int) -> tuple[str, ...]:
        """The last STATUSTEXT messages of ``sysid`` (newest last, a few dozen at most)."""
        r = self._records.get(sysid)
        return tuple(r.texts) if r else ()

    def mode_accepted_s(self, sysid: int) -> float:
        """Monotonic time [s] of ``sysid``'s last mode change ACKed ACCEPTED (NaN when this backend
        cannot tell): when the vehicle switched, which its 1-Hz HEARTBEAT shows up to a second later."""
        r = self._records.get(sysid)
        return r.t_mode_accepted if r is not None else math.nan

    def mission_status(self, sysid: int) -> MissionStatus | None:
        """MISSION_CURRENT / MISSION_ITEM_REACHED of ``sysid`` heard so far (None if never heard)."""
        r = self._records.get(sysid)
        if r is None:
            return None
        return MissionStatus(sysid=sysid, current_seq=r.mission_seq, total=r.mission_total,
                             t_current_s=r.t_mission_current, reached=tuple(r.reached))

    @abc.abstractmethod
    async def get_param(self, sysid: int, name: str, timeout_s: float) -> float | None:
        """Read a parameter (integers decoded by type); None if the vehicle has no such parameter."""

    @abc.abstractmethod
    async def set_param(self, sysid: int, name: str, value: float, timeout_s: float) -> None:
        """Write a parameter and wait for its PARAM_VALUE echo."""

    @abc.abstractmethod
    async def arm(self, sysid: int, timeout_s: float) -> None:
        """Arm once; FlightError (with the STATUSTEXT reason) if refused, LinkTimeout if unanswered."""

    @abc.abstractmethod
    async def takeoff(self, sysid: int, alt_rel_m: float, timeout_s: float) -> None:
        """Command a take-off to ``alt_rel_m`` above home (does not wait for the altitude)."""

    @abc.abstractmethod
    async def set_mode(self, sysid: int, mode: FlightMode, timeout_s: float) -> None:
        """Switch to OFFBOARD (PX4 OFFBOARD / ArduPilot GUIDED), HOLD, LAND, MISSION (PX4 AUTO.MISSION /
        ArduPilot AUTO: fly the held mission from its current item); wait for the heartbeat."""

    @abc.abstractmethod
    async def set_mission_current(self, sysid: int, seq: int, timeout_s: float) -> None:
        """Make mission item ``seq`` the current one (MISSION_SET_CURRENT, resent until a
        MISSION_CURRENT shows ``seq``); LinkTimeout otherwise."""

    @abc.abstractmethod
    async def change_speed(self, sysid: int, ground_speed_mps: float, timeout_s: float) -> None:
        """MAV_CMD_DO_CHANGE_SPEED (178): ground speed ``ground_speed_mps`` from now on (in a mission,
        until the mission's next DO_CHANGE_SPEED item)."""

    @abc.abstractmethod
    async def send_velocity_ned(self, sysid: int, vel_ned_mps: tuple[float, float, float], yaw_rad: float) -> None:
        """Send one velocity + absolute yaw setpoint (SET_POSITION_TARGET_LOCAL_NED, type_mask 2503)."""

    async def __aenter__(self) -> "Link":
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()


async def bounded(aw: Awaitable[T], timeout_s: float, what: str) -> T:
    """Await ``aw`` for at most ``timeout_s``; LinkTimeout naming ``what`` otherwise."""
    try:
        return await asyncio.wait_for(aw, timeout=max(timeout_s, 0.0))
    except (asyncio.TimeoutError, TimeoutError):
        raise LinkTimeout(f"{what}: no answer within {timeout_s:.1f} s") from None
