"""A small, realistic parameter set per flavour and its PARAM_VALUE encoding.

PX4 sends integer parameters as the raw bytes of the int32 in the float field
(MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE); ArduPilot sends every value C-cast to float
(PARAM_ENCODE_C_CAST) with the declared ``param_type``.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from sitl_mock.modes import Flavour

# MAV_PARAM_TYPE
INT8, INT16, INT32, REAL32 = 2, 4, 6, 9


@dataclass(slots=True)
class Param:
    name: str  # at most 16 characters
    value: float  # current value (ints stored as float holding an integral value)
    param_type: int  # MAV_PARAM_TYPE
    unit: str = ""  # documentation only


def _px4(sysid: int) -> list[Param]:
    return [
        Param("MAV_SYS_ID", sysid, INT32),
        Param("MAV_TYPE", 2, INT32),
        Param("SYS_AUTOSTART", 4001, INT32),
        Param("MIS_TAKEOFF_ALT", 2.5, REAL32, "m"),
        Param("MPC_XY_CRUISE", 5.0, REAL32, "m/s"),
        Param("MPC_XY_VEL_MAX", 12.0, REAL32, "m/s"),
        Param("MPC_Z_VEL_MAX_UP", 3.0, REAL32, "m/s"),
        Param("MPC_Z_VEL_MAX_DN", 1.5, REAL32, "m/s"),
        Param("MPC_LAND_SPEED", 0.7, REAL32, "m/s"),
        Param("MPC_TKO_SPEED", 1.5, REAL32, "m/s"),
        Param("NAV_ACC_RAD", 2.0, REAL32, "m"),
        Param("COM_OF_LOSS_T", 1.0, REAL32, "s"),
        Param("COM_OBL_RC_ACT", 5, INT32),  # mock: 5 = Hold
        Param("COM_DISARM_LAND", 2.0, REAL32, "s"),
        Param("RTL_RETURN_ALT", 30.0, REAL32, "m"),
        Param("GF_ACTION", 1, INT32),  # mock default: 1 = warning only (PX4 default 2 = hold)
        Param("MAV_0_RATE", 1200, INT32, "B/s"),
        Param("NAV_TRAFF_AVOID", 1, INT32),  # 1 = warn only (PX4 default)
    ]


def _ardupilot(sysid: int) -> list[Param]:
    return [
        Param("MAV_SYSID", sysid, INT16),
        Param("SYSID_MYGCS", 255, INT16),
        Param("FRAME_CLASS", 1, INT8),
        Param("ARMING_CHECK", 1, INT32),
        Param("WPNAV_SPEED", 1000.0, REAL32, "cm/s"),
        Param("WPNAV_SPEED_UP", 250.0, REAL32, "cm/s"),
        Param("WPNAV_SPEED_DN", 150.0, REAL32, "cm/s"),
        Param("WPNAV_RADIUS", 200.0, REAL32, "cm"),
        Param("LAND_SPEED", 50.0, REAL32, "cm/s"),
        Param("PILOT_TKOFF_ALT", 0.0, REAL32, "cm"),
        Param("RTL_ALT", 1500.0, REAL32, "cm"),
        Param("GUID_TIMEOUT", 3.0, REAL32, "s"),
        Param("DISARM_DELAY", 10, INT8, "s"),
        Param("FENCE_ENABLE", 1, INT8),
        Param("FENCE_ACTION", 0, INT8),  # mock default: 0 = report only (ArduPilot default 1)
        Param("FENCE_TYPE", 7, INT8),
        Param("AVD_ENABLE", 0, INT8),  # ADS-B avoidance off (ArduPilot default)
    ]


class ParamStore:
    """Ordered parameter table of one vehicle."""

    def __init__(self, flavour: Flavour, sysid: int):
        self.flavour = flavour
        items = _px4(sysid) if flavour is Flavour.PX4 else _ardupilot(sysid)
        self._params = {p.name: p for p in items}
        self._order = [p.name for p in items]

    def __len__(self) -> int:
        return len(self._order)

    def names(self) -> list[str]:
        return list(self._order)

    def get(self, name: str, default: float | None = None) -> float:
        p = self._params.get(name)
        if p is None:
            if default is None:
                raise KeyError(name)
            return default
        return p.value

    def index_of(self, name: str) -> int:
        return self._order.index(name)

    def by_index(self, index: int) -> Param | None:
        if 0 <= index < len(self._order):
            return self._params[self._order[index]]
        return None

    def lookup(self, name: str) -> Param | None:
        return self._params.get(name)

    def set_wire(self, name: str, wire_value: float, param_type: int) -> Param | None:
        """Apply a PARAM_SET as it arrives on the wire; returns the updated param (None: unknown)."""
        p = self._params.get(name)
        if p is None:
            return None
        p.value = self.decode(wire_value, p.param_type if p.param_type else param_type)
        return p

    def set(self, name: str, value: float) -> None:
        """Set a parameter value directly (test / CLI use)."""
        p = self._params.get(name)
        if p is None:
            raise KeyError(name)
        p.value = float(value)

    def decode(self, wire_value: float, param_type: int) -> float:
        if param_type == REAL32 or self.flavour is Flavour.ARDUPILOT:
            v = float(wire_value)
            return v if param_type == REAL32 else float(int(round(v)))
        raw = struct.pack("<f", wire_value)  # bytewise: reinterpret the float's bytes as an int
        return float(struct.unpack("<i", raw)[0])

    def encode(self, p: Param) -> float:
        """The float that goes into PARAM_VALUE.param_value for this flavour."""
        if p.param_type == REAL32 or self.flavour is Flavour.ARDUPILOT:
            return float(p.value)
        ival = int(p.value)
        return struct.unpack("<f", struct.pack("<i", ival))[0]


def finite_or(value: float, default: float) -> float:
    return value if math.isfinite(value) else default
