"""How the mock ArduCopter stores a mission item: its integer storage, and what reads back.

Models, item by item, what a real ArduCopter (2025-07, the shipped SITL rig) hands back after an
upload, as measured by the conformance probe ``storage.items`` (``tests/conformance/
real_facts.json``) and, before, in ``/work/shared/reference/mavlink-live.md``, by the mechanism
of ArduPilot's ``AP_Mission`` storage (a command id, a 16-bit ``p1``, and either a Location - 24-bit
altitude in cm, lat/lon degE7, a relative-altitude / terrain flag and a direction bit - or a small
command-specific struct):

* altitudes (z) of every mission item: ``int32 alt_cm = packet.z * 100.0f`` (float32 product,
  C truncation toward zero) read back as ``alt * 0.01f`` (19.851 -> 19.85, -0.148 -> -0.14);
* NAV_WAYPOINT (16): ``p1`` = param1 (the hold, whole seconds: 2.5 -> 2); param2/3/4 read back 0;
* NAV_TAKEOFF (22): ``p1`` = param1 (3.7 -> 3); param2/3/4 read back 0;
* NAV_LAND (21): ``p1`` = param1 (5.5 -> 5); param4 is a direction bit, set when it is negative:
  read back -1 if it was, else 1 (0 -> 1, NaN -> 1); param2/3 read back 0;
* NAV_LOITER_UNLIM (17): ``p1`` = |param3| (the radius), the direction bit = param3 < 0: read back
  param3 = +-p1 (-12.7 -> -12); param1/2/4 read back 0;
* NAV_RETURN_TO_LAUNCH (20) and DO_CHANGE_SPEED (178) have no Location: read back in frame GLOBAL
  (0) whatever was sent; DO_CHANGE_SPEED keeps its speed type (param1) and throttle (param3) as
  integers and the speed (param2) as a float;
* a Location's frame reads back from its flags: relative (3/6) -> 3, terrain (10/11) -> 10,
  anything else (0/5, and MISSION 2) -> 0;
* fence circles (5003/5004): radius and centre exact; lat/lon degE7: exact;
* rally points (5100): altitude kept as an integer number of metres (15.55 -> 15).

What neither the probe nor the storage says (other commands' params, fence polygon vertices) is
kept as sent: not known, so not invented.  Item 0 (home) and the boot-time refusal are
:mod:`sitl_mock.mission_server`'s.

This is written independently of the client's storage model (:mod:`mission_io.storage`, a table
of outcomes): here the mechanism (integer storage, float32 arithmetic) produces the outcome.  If
the mock used the client's module, a client bug would be copied into the mock and every test
against the mock would agree with it; with two implementations, ``tests/mission_io/
test_storage.py`` holds them against each other on the measured values and on random items.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from mission_io.items import MissionItem

__all__ = ["ap_stored"]

_F100 = np.float32(100.0)
_F001 = np.float32(0.01)
# commands AP_Mission keeps with a Location (stored_in_location)
_WITH_LOCATION = frozenset({16, 17, 18, 19, 21, 22, 30, 31, 82, 84, 85, 92, 94, 179, 189, 191, 201})
_RELATIVE_FRAMES, _TERRAIN_FRAMES = frozenset({3, 6}), frozenset({10, 11})


def _c_int(v: float) -> int:
    """A C float -> integer cast of a float32 (toward zero; NaN and inf -> 0, as measured for NaN)."""
    f = np.float32(v)
    return int(f) if np.isfinite(f) else 0


def _alt_cm(z: float) -> int:
    """``int32_t alt = packet.z * 100.0f``."""
    with np.errstate(over="ignore", invalid="ignore"):
        prod = np.float32(z) * _F100
    return int(prod) if np.isfinite(prod) else 0


def _alt_m(alt_cm: int) -> float:
    """``packet.z = alt * 0.01f``."""
    return float(np.float32(alt_cm) * _F001)


def _f32(v: float) -> float:
    return float(np.float32(v))


def _location_frame(frame: int) -> int:
    """The frame a Location reads back in, from its relative / terrain flags."""
    if frame in _TERRAIN_FRAMES:
        return 10
    return 3 if frame in _RELATIVE_FRAMES else 0


def _stored_mission(it: MissionItem) -> MissionItem:
    cmd = it.command
    p = (it.param1, it.param2, it.param3, it.param4)  # what reads back, by default: as sent
    if cmd == 16 or cmd == 22:
        p = (float(_c_int(it.param1)), 0.0, 0.0, 0.0)  # p1 only
    elif cmd == 21:
        ccw = bool(it.param4 < 0)  # NaN: the bit stays clear
        p = (float(_c_int(it.param1)), 0.0, 0.0, -1.0 if ccw else 1.0)
    elif cmd == 17:
        radius = _c_int(abs(it.param3)) if not math.isnan(it.param3) else 0
        p = (0.0, 0.0, float(-radius if it.param3 < 0 else radius), 0.0)
    elif cmd == 20:
        p = (0.0, 0.0, 0.0, 0.0)
    elif cmd == 178:
        p = (float(_c_int(it.param1)), _f32(it.param2), float(_c_int(it.param3)), 0.0)
    if cmd in _WITH_LOCATION:
        frame = _location_frame(it.frame)
    elif cmd in (20, 178):
        frame = 0  # no Location: the read-back's default frame
    else:
        frame = it.frame
    return replace(it, frame=frame, param1=p[0], param2=p[1], param3=p[2], param4=p[3],
                   z=_alt_m(_alt_cm(it.z)))


def ap_stored(it: MissionItem) -> MissionItem:
    """The item as the mock ArduCopter reads it back after storing it (mission item 0, home, is
    not handled here)."""
    if it.mission_type == 0:
        return _stored_mission(it)
    if it.mission_type == 2 and it.command == 5100:
        return replace(it, z=float(_c_int(it.z)))
    return it
