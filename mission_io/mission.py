"""`VehicleMission`: everything one vehicle gets (mission, fence, rally) in the shape it is uploaded.

Conventions (shared by the file formats, the transfer layer and ``fleet.json``):

* ``items`` is the MISSION list exactly as it goes over the wire to this ``flavour``:
  seq 0..n-1.  **PX4** (and generic): no home item, ``items[0]`` is the first real item (the
  take-off).  **ArduPilot**: ``items[0]`` is the home item (NAV_WAYPOINT, frame GLOBAL (AMSL),
  at ``home``), the real items start at seq 1.
* ``fence_items`` (mission_type FENCE) and ``rally_items`` (mission_type RALLY) are numbered from 0
  and carry no home item on either flavour.
* ``home`` is the launch position: WGS-84 lat/lon and the ground altitude AMSL under the start.
  Relative altitudes (frame GLOBAL_RELATIVE_ALT) are metres above ``home.alt_amsl_m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import Enum

from gcs_planner.errors import ConfigError, MissionFormatError
from mission_io.items import Autopilot, Cmd, Frame, MissionItem, MissionType, deg_to_e7

MAV_TYPE_FIXED_WING = 1
MAV_TYPE_QUADROTOR = 2

# MISSION_ITEM_INT x/y encoding by frame: global frames carry degE7, local frames metres x 1e4,
# every other frame (MAV_FRAME_MISSION 2 ...) param5/param6 as plain integers
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
LOCAL_FRAMES = frozenset({1, 4, 7, 8, 9, 12, 20, 21})


def xy_scale(frame: int) -> float:
    """Integer x/y per unit of param5/param6 for ``frame`` (1e7 global, 1e4 local, 1 otherwise)."""
    return 1e7 if frame in GLOBAL_FRAMES else 1e4 if frame in LOCAL_FRAMES else 1.0


def params_to_xy(frame: int, p5: float, p6: float) -> tuple[int, int]:
    """param5/param6 (degrees, metres or raw values; NaN -> 0) -> MISSION_ITEM_INT x/y."""
    k = xy_scale(frame)
    return tuple(0 if math.isnan(v) else int(round(v * k)) for v in (float(p5), float(p6)))  # type: ignore[return-value]


def xy_to_params(frame: int, x: int, y: int) -> tuple[float, float]:
    """MISSION_ITEM_INT x/y -> param5/param6 (degrees for global frames)."""
    k = xy_scale(frame)
    return x / k, y / k


class EndAction(Enum):
    """What a vehicle does after its final waypoint."""

    LAND = "land"  # NAV_LAND at the goal
    RTL = "rtl"  # NAV_RETURN_TO_LAUNCH
    LOITER = "loiter"  # NAV_LOITER_UNLIM at the goal


class AltitudeFrame(Enum):
    """Altitude reference of the exported positional items."""

    RELATIVE = "relative"  # frame 3 GLOBAL_RELATIVE_ALT, metres above home (QGC AltitudeMode 1)
    AMSL = "amsl"  # frame 0 GLOBAL, metres above mean sea level (QGC AltitudeMode 2)

    @property
    def mav_frame(self) -> int:
        return int(Frame.GLOBAL_RELATIVE_ALT if self is AltitudeFrame.RELATIVE else Frame.GLOBAL)


FLAVOUR_NAMES = {"px4": Autopilot.PX4, "ardupilot": Autopilot.ARDUPILOTMEGA, "generic": Autopilot.GENERIC}


def parse_flavour(value: "str | int | Autopilot") -> Autopilot:
    """``"px4"`` / ``"ardupilot"`` / ``"generic"`` (or a MAV_AUTOPILOT number) -> :class:`Autopilot`."""
    if isinstance(value, Autopilot):
        return value
    if isinstance(value, str) and value.strip().lower() in FLAVOUR_NAMES:
        return FLAVOUR_NAMES[value.strip().lower()]
    if isinstance(value, str) and value.strip().lower() in ("apm", "ardupilotmega", "arducopter"):
        return Autopilot.ARDUPILOTMEGA
    try:
        return Autopilot(int(value))
    except (TypeError, ValueError):
        raise ConfigError(f"unknown autopilot flavour {value!r} (px4, ardupilot or generic)", field="flavour") from None


def flavour_name(flavour: Autopilot) -> str:
    return {Autopilot.PX4: "px4", Autopilot.ARDUPILOTMEGA: "ardupilot", Autopilot.GENERIC: "generic"}[flavour]


def has_home_item(flavour: Autopilot) -> bool:
    """True when the autopilot keeps home at mission seq 0 (ArduPilot)."""
    return flavour is Autopilot.ARDUPILOTMEGA


@dataclass(frozen=True, slots=True, kw_only=True)
class HomePosition:
    """Launch position: WGS-84 and the ground altitude AMSL (reference of relative altitudes)."""

    lat_deg: float  # [deg]
    lon_deg: float  # [deg]
    alt_amsl_m: float  # ground altitude above mean sea level [m]

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (self.lat_deg, self.lon_deg, self.alt_amsl_m)):
            raise MissionFormatError("home position must be finite", key="home")
        if not (-90.0 <= self.lat_deg <= 90.0 and -180.0 <= self.lon_deg <= 180.0):
            raise MissionFormatError(f"home position out of range: {self.lat_deg}, {self.lon_deg}", key="home")

    def as_item(self) -> MissionItem:
        """The ArduPilot home item (seq 0, NAV_WAYPOINT, frame GLOBAL, AMSL altitude)."""
        return MissionItem(
            seq=0, frame=int(Frame.GLOBAL), command=int(Cmd.NAV_WAYPOINT), current=0, autocontinue=1,
            x=deg_to_e7(self.lat_deg), y=deg_to_e7(self.lon_deg), z=float(self.alt_amsl_m),
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class VehicleMission:
    """One vehicle's mission, fence and rally points (see the module docstring for seq rules)."""

    sysid: int  # MAVLink system id (1..255)
    flavour: Autopilot  # PX4: no home item; ArduPilot: home at seq 0 of ``items``
    home: HomePosition  # launch position, reference of relative altitudes
    items: tuple[MissionItem, ...]  # mission_type MISSION, seq 0..n-1
    fence_items: tuple[MissionItem, ...] = ()  # mission_type FENCE, seq 0..k-1
    rally_items: tuple[MissionItem, ...] = ()  # mission_type RALLY, seq 0..r-1
    cruise_speed_mps: float = 5.0  # QGC cruiseSpeed (fixed wing) [m/s]
    hover_speed_mps: float = 5.0  # QGC hoverSpeed (multirotor) [m/s]
    vehicle_type: int = MAV_TYPE_QUADROTOR  # MAV_TYPE (2 quadrotor, 1 fixed wing)
    name: str = field(default="")  # file stem, e.g. "uav1"; "" -> f"uav{sysid}"

    def __post_init__(self) -> None:
        if not (1 <= int(self.sysid) <= 255):
            raise MissionFormatError(f"sysid must be 1..255, got {self.sysid}", key="sysid")
        object.__setattr__(self, "flavour", parse_flavour(self.flavour))
        for label, seq_items, mtype in (
            ("items", self.items, MissionType.MISSION),
            ("fence_items", self.fence_items, MissionType.FENCE),
            ("rally_items", self.rally_items, MissionType.RALLY),
        ):
            seq_items = tuple(seq_items)
            object.__setattr__(self, label, seq_items)
            for k, it in enumerate(seq_items):
                if it.seq != k:
                    raise MissionFormatError(f"seq {it.seq}, want {k}", key=f"{label}[{k}]")
                if int(it.mission_type) != int(mtype):
                    raise MissionFormatError(f"mission_type {it.mission_type}, want {int(mtype)}", key=f"{label}[{k}]")
        if has_home_item(self.flavour) and self.items:
            h = self.items[0]
            if h.command != Cmd.NAV_WAYPOINT or h.frame != Frame.GLOBAL:
                raise MissionFormatError("ArduPilot mission: must be the home item (NAV_WAYPOINT, frame 0)",
                                         key="items[0]")
        if not (self.cruise_speed_mps > 0 and self.hover_speed_mps > 0):
            raise MissionFormatError("cruise and hover speeds must be > 0", key="cruise_speed_mps")
        if not self.name:
            object.__setattr__(self, "name", f"uav{self.sysid}")

    @property
    def body_items(self) -> tuple[MissionItem, ...]:
        """The mission without the ArduPilot home item (what a .plan lists), seq as in ``items``."""
        return self.items[1:] if has_home_item(self.flavour) and self.items else self.items

    def with_body(self, body: "tuple[MissionItem, ...] | list[MissionItem]") -> tuple[MissionItem, ...]:
        """Flavour-correct ``items`` from a home-less body: renumbered, home prepended on ArduPilot."""
        return build_items(body, self.flavour, self.home)


def build_items(body, flavour: Autopilot, home: HomePosition) -> tuple[MissionItem, ...]:
    """Items for ``flavour`` from a home-less ``body``: ArduPilot gets the home item at seq 0;
    everything is renumbered consecutively with mission_type MISSION."""
    out = [home.as_item()] if has_home_item(parse_flavour(flavour)) else []
    out.extend(body)
    return renumber(out, MissionType.MISSION)


def renumber(items, mission_type: MissionType | int) -> tuple[MissionItem, ...]:
    """Items renumbered 0..n-1 with the given mission_type."""
    return tuple(replace(it, seq=k, mission_type=int(mission_type)) for k, it in enumerate(items))


def same_item(a: MissionItem, b: MissionItem, *, nan_is_zero: bool = False, ignore_current: bool = True) -> bool:
    """Exact equality of two items except: NaN equals NaN (and 0 with ``nan_is_zero``, for WPL,
    which writes NaN as 0); ``current`` ignored by default (files and importers mark row 0)."""
    for name in MissionItem.__slots__:
        if ignore_current and name == "current":
            continue
        u, v = getattr(a, name), getattr(b, name)
        if isinstance(u, float) or isinstance(v, float):
            u, v = float(u), float(v)
            if nan_is_zero:
                u, v = (0.0 if math.isnan(u) else u), (0.0 if math.isnan(v) else v)
            if math.isnan(u) and math.isnan(v):
                continue
        if u != v:
            return False
    return True


def same_items(a, b, **kw) -> bool:
    """Two item sequences equal item by item under :func:`same_item`."""
    a, b = tuple(a), tuple(b)
    return len(a) == len(b) and all(same_item(u, v, **kw) for u, v in zip(a, b))


def same_mission(a: VehicleMission, b: VehicleMission, **kw) -> bool:
    """Two missions equal: every field, items under :func:`same_items`."""
    for name in VehicleMission.__slots__:
        u, v = getattr(a, name), getattr(b, name)
        if name in ("items", "fence_items", "rally_items"):
            if not same_items(u, v, **kw):
                return False
        elif u != v:
            return False
    return True
