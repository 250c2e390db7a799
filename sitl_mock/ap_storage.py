"""How the mock ArduCopter stores a mission item: its integer storage, and what reads back.

Models, item by item, what a real ArduCopter (master, 2025, software-in-the-loop) hands back
after an upload, as measured in ``/work/shared/reference/mavlink-live.md`` ("What a real
ArduCopter does", "What it stores is not what it was sent"):

* altitudes (z) of every mission item, in every altitude frame: ArduPilot keeps a ``Location``
  whose altitude is an ``int32`` in centimetres, set as ``packet.z * 100.0f`` (float32 product,
  C truncation toward zero) and read back as ``alt * 0.01f`` (19.851 -> 19.85, -0.148 -> -0.14);
* NAV_WAYPOINT (16): param1 (hold) kept as an integer number of seconds (a C cast: 2.5 -> 2,
  NaN -> 0); param2 (acceptance radius), param3 (pass radius) and param4 (yaw) read back 0;
* NaN params of NAV_TAKEOFF (22) read back 0; NAV_LAND (21) param4 NaN reads back 1;
* DO_CHANGE_SPEED (178) sent in frame MISSION (2) reads back in frame GLOBAL (0), params exact;
* fence circles (5003/5004): radius and centre exact; lat/lon degE7: exact;
* fence polygons (5001/5002): vertex order, lat/lon, param1 (the count) exact; frame (3 too) read
  back 0, z, param2..4 and autocontinue 0; the fence store
  (:func:`ap_fence_store`) holds, per polygon, a type and a count byte and two int32 per vertex,
  per circle a type byte, two int32 and a float32 radius, in :data:`AP_FENCE_STORE_BYTES` bytes
  (measured on ArduCopter SITL, ``tests/conformance/polygon_fence.py``);
* rally points (5100): altitude kept as an integer number of metres (15.55 -> 15).

What the reference does not list (other commands' params) is kept as sent:
not known, so not invented.  Item 0 (home) and the boot-time refusal are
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

__all__ = ["AP_FENCE_STORE_BYTES", "ap_fence_store", "ap_stored"]

_F100 = np.float32(100.0)
_F001 = np.float32(0.01)
_GLOBAL_FRAME, _MISSION_FRAME = 0, 2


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


def _nan0(v: float) -> float:
    return 0.0 if math.isnan(v) else v


def ap_stored(it: MissionItem) -> MissionItem:
    """The item as the mock ArduCopter reads it back after storing it (mission item 0, home, is
    not handled here)."""
    if it.mission_type == 0:
        cmd = it.command
        if cmd == 16:
            it = replace(it, param1=float(_c_int(it.param1)), param2=0.0, param3=0.0, param4=0.0)
        elif cmd == 22:
            it = replace(it, param1=_nan0(it.param1), param2=_nan0(it.param2), param3=_nan0(it.param3),
                         param4=_nan0(it.param4))
        elif cmd == 21 and math.isnan(it.param4):
            it = replace(it, param4=1.0)
        elif cmd == 178 and it.frame == _MISSION_FRAME:
            it = replace(it, frame=_GLOBAL_FRAME)
        return replace(it, z=_alt_m(_alt_cm(it.z)))
    if it.mission_type == 2 and it.command == 5100:
        return replace(it, z=float(_c_int(it.z)))
    if it.mission_type == 1 and it.command in (5001, 5002):
        # the store keeps a vertex's lat/lon and its polygon's count, nothing else
        return replace(it, frame=_GLOBAL_FRAME, z=0.0, param2=0.0, param3=0.0, param4=0.0, autocontinue=0)
    return it


AP_FENCE_STORE_BYTES = 554  # the largest fence store ArduCopter SITL kept [bytes]


def ap_fence_store(items: list[MissionItem]) -> bytes | None:
    """The fence as ArduCopter's store lays it out (polygon: type, count, int32 lat/lon per vertex;
    circle: type, int32 lat, lon, float32 radius), or None when it does not fit in
    :data:`AP_FENCE_STORE_BYTES`."""
    import struct

    out = bytearray()
    k = 0
    while k < len(items):
        it = items[k]
        if it.command in (5001, 5002):
            n = max(1, _c_int(it.param1))
            verts = items[k:k + n]
            out += struct.pack("<BB", 98 if it.command == 5001 else 97, n & 0xFF)
            for v in verts:
                out += struct.pack("<ii", v.x, v.y)
            k += n
        else:
            out += struct.pack("<Biif", 93 if it.command == 5003 else 92, it.x, it.y, it.param1)
            k += 1
    return bytes(out) if len(out) <= AP_FENCE_STORE_BYTES else None
