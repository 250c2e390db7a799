"""Flavours and flight modes of the mock autopilot, with their HEARTBEAT ``custom_mode`` encodings.

PX4 packs ``custom_mode = (sub_mode << 24) | (main_mode << 16)`` (px4_custom_mode.h);
ArduCopter's ``custom_mode`` is the plain mode number (ArduCopter/mode.h).
"""

from __future__ import annotations

from enum import Enum, IntEnum


class Flavour(Enum):
    """Which autopilot the mock imitates (picks HEARTBEAT autopilot type, modes and quirks)."""

    PX4 = "px4"
    ARDUPILOT = "ardupilot"

    @classmethod
    def parse(cls, value: "Flavour | str") -> "Flavour":
        if isinstance(value, Flavour):
            return value
        v = str(value).strip().lower()
        aliases = {"px4": cls.PX4, "ardupilot": cls.ARDUPILOT, "apm": cls.ARDUPILOT,
                   "arducopter": cls.ARDUPILOT}
        if v not in aliases:
            raise ValueError(f"unknown flavour {value!r} (px4 or ardupilot)")
        return aliases[v]

    @property
    def mav_autopilot(self) -> int:
        """MAV_AUTOPILOT value in the HEARTBEAT (12 PX4, 3 ArduPilot)."""
        return 12 if self is Flavour.PX4 else 3


class Px4Mode(Enum):
    """PX4 flight modes the mock implements; value = (main_mode, sub_mode)."""

    MANUAL = (1, 0)
    ALTCTL = (2, 0)
    POSCTL = (3, 0)
    TAKEOFF = (4, 2)  # AUTO.TAKEOFF
    HOLD = (4, 3)  # AUTO.LOITER
    MISSION = (4, 4)  # AUTO.MISSION
    RTL = (4, 5)  # AUTO.RTL
    LAND = (4, 6)  # AUTO.LAND
    OFFBOARD = (6, 0)
    STABILIZED = (7, 0)

    @property
    def custom_mode(self) -> int:
        main, sub = self.value
        return (sub << 24) | (main << 16)

    @classmethod
    def from_main_sub(cls, main: int, sub: int) -> "Px4Mode | None":
        for m in cls:
            if m.value == (main, sub):
                return m
        if main == 4 and sub == 0:  # bare AUTO: PX4 goes to mission
            return cls.MISSION
        for m in cls:  # non-AUTO main modes ignore the sub mode
            if m.value[0] == main and main != 4:
                return m
        return None

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> "Px4Mode | None":
        return cls.from_main_sub((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)


class ApMode(IntEnum):
    """ArduCopter flight modes the mock implements; value = custom_mode."""

    STABILIZE = 0
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    LAND = 9
    POSHOLD = 16
    BRAKE = 17
    SMART_RTL = 21

    @property
    def custom_mode(self) -> int:
        return int(self)


# semantic behaviour of each mode (what the flight logic does)
MISSION_MODES = {Px4Mode.MISSION, ApMode.AUTO}
RTL_MODES = {Px4Mode.RTL, ApMode.RTL, ApMode.SMART_RTL}
LAND_MODES = {Px4Mode.LAND, ApMode.LAND}
SETPOINT_MODES = {Px4Mode.OFFBOARD, ApMode.GUIDED}
