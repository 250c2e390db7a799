"""What an autopilot keeps of a mission item it was sent: the storage model per flavour.

A vehicle that takes a mission does not always hand back what it was sent.  Measured on the
shipped SITL rigs (``../shared/sitl``: ArduCopter 2025-07, PX4 v1.16) by uploading and reading
back MISSION_ITEM_INT (the conformance probe ``storage.items``, ``tests/conformance/
real_facts.json``; the first ArduCopter figures are also in ``/work/shared/reference/
mavlink-live.md``):

=========================================  ==============================================  =======
ArduCopter                                 what it keeps                                   warned
=========================================  ==============================================  =======
z, every mission item                      truncated toward zero to whole cm (19.851 ->    yes
                                           19.85)
NAV_WAYPOINT param1 (hold)                 truncated to whole seconds (2.5 -> 2)           yes
NAV_WAYPOINT param2/3/4                    0 (acceptance radius, pass radius, yaw)         yes
NAV_TAKEOFF                                param1 truncated to an integer, param2-4 0      no
NAV_LAND param4                            -1 if sent negative, else 1 (0 and NaN -> 1)    no
NAV_LAND                                   param1 truncated to an integer, param2/3 0      no
NAV_LOITER_UNLIM                           param3 truncated toward zero (-12.7 -> -12),    no
                                           param1/2/4 0
NAV_RETURN_TO_LAUNCH, DO_CHANGE_SPEED      frame 0 (GLOBAL) whatever was sent; speed       no
                                           params exact (param1/3 integers)
a positional item in frame MISSION (2)     frame 0
mission item 0 (home)                      the vehicle's own home; zeros until it is set   note
fence circle 5003/5004                     exact                                           -
rally point z                              truncated to whole metres (15.55 -> 15)         yes
lat/lon degE7                              exact                                           -
=========================================  ==============================================  =======

=========================================  ==============================================  =======
PX4                                        what it keeps                                   warned
=========================================  ==============================================  =======
param4 (yaw) of WAYPOINT, TAKEOFF, LAND,   wrapped to [0, 360) degrees (-90 -> 270); NaN   no
LOITER_UNLIM                               stays NaN
NAV_WAYPOINT param3 (pass radius)          0                                               yes
NAV_TAKEOFF param1, NAV_LAND param1        0                                               no
everything else                            exact (float32), frames spelled 5/6/11          -
=========================================  ==============================================  =======

These follow the autopilots' storage (ArduPilot's ``AP_Mission`` keeps a 24-bit cm altitude, a
16-bit ``p1`` and one direction bit; PX4's ``mission_item_s`` keeps the yaw in radians and no
abort altitude or minimum pitch).  Anything not listed (other commands, fence polygons, other
params) is assumed kept as sent: a difference there fails the verification, and the conformance
probe against the rigs is how to find out.  Generic autopilots keep what they are sent.

:func:`stored_form` gives the item as the vehicle will hold it; :func:`held_mismatch` compares
that with what the vehicle holds at the precision it keeps (altitudes to within one storage step
of 1 cm, because ArduPilot converts a float32 metre value to integer centimetres and the float
rounding may land on either neighbour: a value off by more than that fails; whole-second holds
and whole-metre rally altitudes come from an integer cast and compare exactly);
:func:`storage_notes` lists, once per kind, the sent fields the vehicle will not keep and what it
does instead.  The mock (:mod:`sitl_mock.ap_storage`, :mod:`sitl_mock.px4_storage`) models the
same facts independently, from the autopilots' integer storage, and a test holds the two against
each other; ``tests/conformance`` holds both against the recorded real facts.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, replace
from typing import Iterable

from mission_io.items import FRAME_CANON as _FRAME_CANON
from mission_io.items import Autopilot, Cmd, Frame, MissionItem, MissionType

__all__ = ["StorageNote", "flavour_label", "held_mismatch", "keeps_exactly", "storage_notes", "stored_form"]

_XY_TOL_E7 = 1  # rounding vs truncation of degE7 by another client [degE7]
_Z_TOL_EXACT_M = 1e-3  # float32 on the wire [m]
_Z_STEP_AP_M = 0.01  # ArduPilot's altitude storage step [m]
_PARAM_TOL = 1e-4  # relative, float32 on the wire
_YAW_TOL_DEG = 1e-3  # PX4 keeps yaw in float32 radians [deg]
_CHANGED = 1e-6  # a sent value differing from its stored form by more than this was not kept


def _flavour(flavour: Autopilot | int | None) -> Autopilot:
    try:
        return Autopilot(int(flavour)) if flavour is not None else Autopilot.GENERIC
    except ValueError:
        return Autopilot.GENERIC


def flavour_label(flavour: Autopilot | int | None) -> str:
    """The autopilot the model was measured on ("ArduCopter", "PX4", "the vehicle")."""
    f = _flavour(flavour)
    return {Autopilot.ARDUPILOTMEGA: "ArduCopter", Autopilot.PX4: "PX4"}.get(f, "the vehicle")


def keeps_exactly(flavour: Autopilot | int | None) -> bool:
    """True if the flavour keeps every item as sent (generic autopilots; PX4 and ArduCopter do not)."""
    return _flavour(flavour) not in (Autopilot.ARDUPILOTMEGA, Autopilot.PX4)


def _f32(x: float) -> float:
    """``x`` as the float32 it travels as on the wire."""
    if not math.isfinite(x) or abs(x) > 3.4e38:
        return x
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _trunc_cm(z: float) -> float:
    """ArduPilot's ``int32 alt_cm = packet.z * 100.0f`` and back, in metres."""
    z32 = _f32(z)
    if not math.isfinite(z32):
        return z
    return math.trunc(_f32(z32 * 100.0)) / 100.0


def _trunc(v: float) -> float:
    """A float32 param cast to an integer (NaN -> 0), as ArduPilot stores hold times and rally
    altitudes."""
    v32 = _f32(v)
    return 0.0 if not math.isfinite(v32) else float(math.trunc(v32))


def _nan0(v: float) -> float:
    return 0.0 if math.isnan(v) else v


# ArduPilot: commands kept with a Location (their frame says relative / absolute / terrain);
# every other command reads back in frame 0 (AP_Mission::stored_in_location)
_AP_LOCATION_CMDS = frozenset({16, 17, 18, 19, 21, 22, 30, 31, 82, 84, 85, 92, 94, 179, 189, 191, 201})
_PX4_YAW_CMDS = frozenset({Cmd.NAV_WAYPOINT, Cmd.NAV_TAKEOFF, Cmd.NAV_LAND, Cmd.NAV_LOITER_UNLIM})


def _wrap360(v: float) -> float:
    """PX4's yaw: degrees -> radians wrapped to [0, 2 pi) -> degrees (NaN stays NaN)."""
    if not math.isfinite(v):
        return v
    w = math.fmod(v, 360.0)
    w = w + 360.0 if w < 0 else w
    return 0.0 if w >= 360.0 else w  # -1e-67 + 360 rounds to 360: that is 0


def _ap_mission(it: MissionItem) -> MissionItem:
    cmd = it.command
    if cmd == Cmd.NAV_WAYPOINT:
        it = replace(it, param1=_trunc(it.param1), param2=0.0, param3=0.0, param4=0.0)
    elif cmd == Cmd.NAV_TAKEOFF:
        it = replace(it, param1=_trunc(it.param1), param2=0.0, param3=0.0, param4=0.0)
    elif cmd == Cmd.NAV_LAND:
        it = replace(it, param1=_trunc(it.param1), param2=0.0, param3=0.0,
                     param4=-1.0 if it.param4 < 0 else 1.0)  # a direction bit (plane deepstall)
    elif cmd == Cmd.NAV_LOITER_UNLIM:
        it = replace(it, param1=0.0, param2=0.0, param3=_trunc(it.param3), param4=0.0)
    elif cmd == Cmd.NAV_RETURN_TO_LAUNCH:
        it = replace(it, param1=0.0, param2=0.0, param3=0.0, param4=0.0)
    elif cmd == Cmd.DO_CHANGE_SPEED:
        it = replace(it, param1=_trunc(it.param1), param3=_trunc(it.param3), param4=0.0)
    if cmd in _AP_LOCATION_CMDS:
        if it.frame == Frame.MISSION:
            it = replace(it, frame=int(Frame.GLOBAL))
    elif cmd in (Cmd.NAV_RETURN_TO_LAUNCH, Cmd.DO_CHANGE_SPEED):
        it = replace(it, frame=int(Frame.GLOBAL))
    return replace(it, z=_trunc_cm(it.z))


def _px4_mission(it: MissionItem) -> MissionItem:
    cmd = it.command
    if cmd in _PX4_YAW_CMDS:
        it = replace(it, param4=_wrap360(it.param4))
    if cmd == Cmd.NAV_WAYPOINT:
        it = replace(it, param3=0.0)
    elif cmd in (Cmd.NAV_TAKEOFF, Cmd.NAV_LAND):
        it = replace(it, param1=0.0)
    return it


def stored_form(item: MissionItem, flavour: Autopilot | int | None, *, home_at_seq0: bool = False) -> MissionItem:
    """The item as a vehicle of ``flavour`` holds it after an upload (frame canonical, current 0).

    ``home_at_seq0``: mission item 0 is home (ArduPilot) and not modelled (the vehicle writes its
    own home there); the item comes back unchanged.  Shapes: one item in, one item out."""
    it = replace(item, frame=_FRAME_CANON.get(item.frame, item.frame), current=0)
    f = _flavour(flavour)
    mt = it.mission_type
    if f is Autopilot.PX4:
        return _px4_mission(it) if mt == MissionType.MISSION else it
    if f is not Autopilot.ARDUPILOTMEGA:
        return it
    if mt == MissionType.MISSION:
        if home_at_seq0 and it.seq == 0:
            return it
        return _ap_mission(it)
    if mt == MissionType.RALLY and it.command == Cmd.NAV_RALLY_POINT:
        return replace(it, z=_trunc(it.z))
    return it  # fence: exact


def _close(a: float, b: float, tol_rel: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        # an unset (NaN) param may come back as 0 from any autopilot
        return (math.isnan(a) and math.isnan(b)) or (math.isnan(a) and b == 0) or (math.isnan(b) and a == 0)
    return abs(a - b) <= tol_rel * max(1.0, abs(a), abs(b))


def held_mismatch(sent: MissionItem, held: MissionItem, flavour: Autopilot | int | None, *,
                  home_at_seq0: bool = False) -> str | None:
    """None if ``held`` is what a vehicle of ``flavour`` keeps of ``sent``; else what differs
    ("z 19.83 m, kept form 19.85 m").  Both items are compared in canonical form."""
    want = stored_form(sent, flavour, home_at_seq0=home_at_seq0)
    got = replace(held, frame=_FRAME_CANON.get(held.frame, held.frame), current=0)
    diffs: list[str] = []
    for name in ("seq", "mission_type", "command", "frame"):
        if getattr(want, name) != getattr(got, name):
            diffs.append(f"{name} {getattr(got, name)}, kept form {getattr(want, name)}")
    if int(bool(want.autocontinue)) != int(bool(got.autocontinue)):
        diffs.append(f"autocontinue {got.autocontinue}, kept form {want.autocontinue}")
    if abs(want.x - got.x) > _XY_TOL_E7 or abs(want.y - got.y) > _XY_TOL_E7:
        diffs.append(f"position ({got.x}, {got.y}) degE7, kept form ({want.x}, {want.y})")
    ap_mission = _flavour(flavour) is Autopilot.ARDUPILOTMEGA and want.mission_type == MissionType.MISSION
    z_tol = _Z_STEP_AP_M + _Z_TOL_EXACT_M / 10 if ap_mission else _Z_TOL_EXACT_M
    if not abs(want.z - got.z) <= z_tol:
        diffs.append(f"z {got.z:.4g} m, kept form {want.z:.4g} m")
    px4_yaw = (_flavour(flavour) is Autopilot.PX4 and want.mission_type == MissionType.MISSION
               and want.command in _PX4_YAW_CMDS)
    for k, (a, b) in enumerate(zip(want.params, got.params), start=1):
        if k == 4 and px4_yaw and math.isfinite(a) and math.isfinite(b):
            if abs((a - b + 180.0) % 360.0 - 180.0) <= _YAW_TOL_DEG:  # a heading: 360 is 0
                continue
        if not _close(a, b, _PARAM_TOL):
            diffs.append(f"param{k} {b:g}, kept form {a:g}")
    return "; ".join(diffs) if diffs else None


# ------------------------------------------------------------------------------------- notes
@dataclass(frozen=True, slots=True, kw_only=True)
class StorageNote:
    """One kind of sent field a vehicle does not keep as sent, over a list of items."""

    kind: str  # stable key, e.g. "NAV_WAYPOINT.param2"
    text: str  # what is not kept and what the vehicle does instead
    n_items: int  # items affected [count]
    example: str  # "item 3: 2.5 -> 0"

    def __str__(self) -> str:
        s = "s" if self.n_items != 1 else ""
        return f"{self.text} ({self.n_items} item{s}, e.g. {self.example})"


# (kind, field) -> text; {label} is the autopilot's name
_AP_NOTES: dict[str, tuple[str, str]] = {
    "NAV_WAYPOINT.param1": ("param1", "{label} keeps the hold time (param1) of NAV_WAYPOINT in whole seconds, "
                                      "truncated: the vehicle leaves that waypoint up to 1 s early"),
    "NAV_WAYPOINT.param2": ("param2", "{label} does not keep the acceptance radius (param2) of NAV_WAYPOINT: "
                                      "WPNAV_RADIUS applies"),
    "NAV_WAYPOINT.param3": ("param3", "{label} does not keep the pass radius (param3) of NAV_WAYPOINT: "
                                      "a copter flies through its waypoints (WPNAV_* settings apply)"),
    "NAV_WAYPOINT.param4": ("param4", "{label} does not keep the yaw (param4) of NAV_WAYPOINT: "
                                      "WP_YAW_BEHAVIOR applies"),
    "mission.z": ("z", "{label} keeps mission altitudes in whole centimetres, truncated toward zero"),
    "PX4.NAV_WAYPOINT.param3": ("param3", "{label} does not keep the pass radius (param3) of NAV_WAYPOINT: "
                                          "it flies through its waypoints"),
    "rally.z": ("z", "{label} keeps rally point altitudes in whole metres, truncated: the vehicle "
                     "returns to the lower altitude"),
}


def _note_kind(it: MissionItem, field: str, flavour: Autopilot) -> str | None:
    if flavour is Autopilot.PX4:  # yaw wraps (the same heading); only the pass radius is lost
        ok = it.mission_type == MissionType.MISSION and it.command == Cmd.NAV_WAYPOINT and field == "param3"
        return "PX4.NAV_WAYPOINT.param3" if ok else None
    if field == "z":
        return {MissionType.MISSION: "mission.z", MissionType.RALLY: "rally.z"}.get(MissionType(it.mission_type))
    if it.mission_type == MissionType.MISSION and it.command == Cmd.NAV_WAYPOINT:
        return f"NAV_WAYPOINT.{field}"
    return None  # NaN -> 0, frame spellings: same meaning, not warned


def _lost(a: float, b: float) -> bool:
    """True if sent value ``a`` is not what the vehicle keeps (``b``); NaN -> 0 is no loss."""
    if math.isnan(a):
        return False
    return abs(_f32(a) - b) > _CHANGED * max(1.0, abs(a))


def storage_notes(items: Iterable[MissionItem], flavour: Autopilot | int | None, *,
                  home_at_seq0: bool = False, label: str | None = None) -> tuple[StorageNote, ...]:
    """One :class:`StorageNote` per kind of sent field that a vehicle of ``flavour`` will not keep
    (PX4: only a waypoint pass radius).  ``items``: any mix of mission, fence and rally items; ``label`` names the
    vehicle in the note (default: :func:`flavour_label`)."""
    f = _flavour(flavour)
    if keeps_exactly(f):
        return ()
    name = label or flavour_label(f)
    seen: dict[str, list] = {}
    for it in items:
        kept = stored_form(it, flavour, home_at_seq0=home_at_seq0)
        if home_at_seq0 and it.mission_type == MissionType.MISSION and it.seq == 0:
            continue
        for field in ("param1", "param2", "param3", "param4", "z"):
            a, b = getattr(it, field), getattr(kept, field)
            if not _lost(a, b):
                continue
            kind = _note_kind(it, field, f)
            if kind is None:
                continue
            entry = seen.setdefault(kind, [0, f"{MissionType(it.mission_type).label} item {it.seq}: "
                                              f"{field} {a:g} -> {b:g}"])
            entry[0] += 1
    order = list(_AP_NOTES)
    return tuple(StorageNote(kind=k, text=_AP_NOTES[k][1].format(label=name), n_items=n, example=ex)
                 for k, (n, ex) in sorted(seen.items(), key=lambda kv: order.index(kv[0])))
