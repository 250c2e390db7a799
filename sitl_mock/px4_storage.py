"""How the mock PX4 stores a mission item, and what reads back.

Measured on the shipped PX4 v1.16 SITL rig by the conformance probe ``storage.items``
(``tests/conformance/real_facts.json``), by the mechanism of PX4's ``mission_item_s`` (floats for
altitude and params, the yaw in radians, no field for some params):

* param4 (yaw) of NAV_WAYPOINT (16), NAV_LOITER_UNLIM (17), NAV_LAND (21), NAV_TAKEOFF (22) is
  kept as ``wrap_2pi(radians(param4))`` and read back in degrees: -90 -> 270, -2 -> 358; NaN
  stays NaN;
* NAV_WAYPOINT param3 (pass radius) reads back 0; NAV_TAKEOFF param1 (minimum pitch) and NAV_LAND
  param1 (abort altitude) read back 0;
* every other field exactly (float32); positional frames are read back in their INT spelling on
  MISSION_ITEM_INT (0 -> 5, 3 -> 6, 10 -> 11: :func:`int_frame`), for fence and rally too.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from mission_io.items import MissionItem

__all__ = ["int_frame", "px4_stored"]

_YAW_CMDS = frozenset({16, 17, 21, 22})
_TWO_PI = np.float32(2.0 * math.pi)
_INT = {0: 5, 3: 6, 10: 11}


def _yaw_back(deg: float) -> float:
    """``yaw = wrap_2pi(radians(param4))`` in float32, read back as ``degrees(yaw)``."""
    if not math.isfinite(deg):
        return deg
    r = np.float32(np.float32(deg) * np.float32(math.pi / 180.0))
    r = np.float32(math.fmod(float(r), float(_TWO_PI)))
    if r < 0:
        r = np.float32(r + _TWO_PI)
    if r >= _TWO_PI:  # -1e-30 + 2 pi rounds to 2 pi: that is 0
        r = np.float32(0.0)
    return float(np.float32(r * np.float32(180.0 / math.pi)))


def px4_stored(it: MissionItem) -> MissionItem:
    """The item as the mock PX4 reads it back (mission items; fence and rally: as sent)."""
    if it.mission_type != 0:
        return it
    cmd = it.command
    if cmd in _YAW_CMDS:
        it = replace(it, param4=_yaw_back(it.param4))
    if cmd == 16:
        it = replace(it, param3=0.0)
    elif cmd in (21, 22):
        it = replace(it, param1=0.0)
    return it


def int_frame(frame: int) -> int:
    """The frame as PX4 spells it in MISSION_ITEM_INT (global frames in their INT form)."""
    return _INT.get(frame, frame)
