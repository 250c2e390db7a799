"""`MissionItem`: the one shape between files, the mission protocol and the vehicle.

Mirrors MAVLink MISSION_ITEM_INT: ``x``/``y`` are latitude/longitude in degE7 (integers) for
global frames, ``z`` altitude [m] in the item's frame.  ``param1..4`` may be NaN ("unset";
written as null in .plan, 0 in WPL).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import IntEnum


class MissionType(IntEnum):
    MISSION = 0
    FENCE = 1
    RALLY = 2

    @property
    def label(self) -> str:
        return self.name.lower()


class Frame(IntEnum):
    GLOBAL = 0  # AMSL altitude
    LOCAL_NED = 1
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    GLOBAL_TERRAIN_ALT = 10
    GLOBAL_TERRAIN_ALT_INT = 11


# INT-frame spellings a vehicle may hand back for the frame we sent (PX4 stores 6 for 3, ...)
FRAME_CANON = {5: 0, 6: 3, 11: 10}


class Cmd(IntEnum):
    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    DO_JUMP = 177
    DO_CHANGE_SPEED = 178
    NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
    NAV_FENCE_POLYGON_VERTEX_EXCLUSION = 5002
    NAV_FENCE_CIRCLE_INCLUSION = 5003
    NAV_FENCE_CIRCLE_EXCLUSION = 5004
    NAV_RALLY_POINT = 5100


class Autopilot(IntEnum):
    """MAV_AUTOPILOT values used as flavour (``firmwareType`` in .plan)."""

    GENERIC = 0
    ARDUPILOTMEGA = 3
    PX4 = 12


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionItem:
    seq: int
    frame: int  # MAV_FRAME
    command: int  # MAV_CMD
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0  # latitude [degE7] (global frames) or local x
    y: int = 0  # longitude [degE7] (global frames) or local y
    z: float = 0.0  # altitude [m] in ``frame``
    mission_type: int = MissionType.MISSION

    @property
    def lat_deg(self) -> float:
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        return self.y / 1e7

    @property
    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)

    def with_seq(self, seq: int) -> "MissionItem":
        return replace(self, seq=seq)

    def same_as(self, other: "MissionItem", *, xy_tol_e7: int = 1, z_tol_m: float = 1e-3,
                param_tol: float = 1e-4) -> bool:
        """Equal within transfer tolerances: x/y within ``xy_tol_e7`` degE7 (rounding vs truncation),
        z within ``z_tol_m`` (float32 on the wire), params within ``param_tol`` relative, NaN == NaN."""
        if (self.seq, self.frame, self.command, self.mission_type) != (
            other.seq, other.frame, other.command, other.mission_type
        ):
            return False
        if int(bool(self.autocontinue)) != int(bool(other.autocontinue)):
            return False
        if abs(self.x - other.x) > xy_tol_e7 or abs(self.y - other.y) > xy_tol_e7:
            return False
        if abs(self.z - other.z) > z_tol_m:
            return False
        for a, b in zip(self.params, other.params):
            if math.isnan(a) and math.isnan(b):
                continue
            if math.isnan(a) != math.isnan(b):
                # autopilots may report an unset (NaN) param as 0
                if not ((math.isnan(a) and b == 0) or (math.isnan(b) and a == 0)):
                    return False
                continue
            if abs(a - b) > param_tol * max(1.0, abs(a), abs(b)):
                return False
        return True


def deg_to_e7(deg: float) -> int:
    """Degrees -> degE7, rounded (as PX4 and MAVSDK do)."""
    return int(round(deg * 1e7))
