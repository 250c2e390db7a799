"""Validators for the mission files: QGC's rules, checked on every file we write (before the
atomic rename) and, in their lenient form, on every file we read.

* :func:`validate_plan_tree` -- a parsed ``.plan`` JSON tree: required keys, JSON types, versions
  (file 1, mission 2, geoFence 2, circles / polygons 1, rallyPoints 2), 7 params, boolean
  ``autoContinue``, the AltitudeMode / Altitude / AMSLAltAboveTerrain triple, doJumpId 1..n,
  ``plannedHomePosition`` [lat, lon, amsl], circles with a 2-number centre and radius > 0, rally
  points with 3 numbers.  Errors name the file and the key path (``mission.items[3].params``).
* :func:`validate_plan_text` -- the text as written: valid JSON without NaN, then the tree rules.
* :func:`validate_wpl_text` -- WPL 110 text as QGC (the strictest reader) wants it: exact header,
  LF only, 12 TAB fields, integer columns, no NaN, lat/lon with >= 8 decimals, seq 0..n-1.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from gcs_planner.errors import MissionFormatError
from mission_io.mission import GLOBAL_FRAMES, xy_scale
from mission_io.wpl import WplRow, parse_wpl_rows

# QGC item AltitudeMode -> the MAV_FRAME it goes with
ALTITUDE_MODE_FRAMES = {1: (3,), 2: (0,), 3: (0,), 4: (10,)}
TRIPLE = ("AltitudeMode", "Altitude", "AMSLAltAboveTerrain")


def _is_num(v: Any) -> bool:
    """A finite JSON number (an integer beyond the float range, e.g. 10**400, is not)."""
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


class _Checker:
    def __init__(self, path: str | Path | None, strict: bool):
        self.path = path
        self.strict = strict

    def fail(self, key: str, msg: str):
        raise MissionFormatError(msg, path=self.path, key=key)

    def get(self, tree: dict, key: str, where: str, kind: str, *, required: bool = True) -> Any:
        full = f"{where}{key}"
        if key not in tree:
            if required:
                self.fail(full, "missing key")
            return None
        v = tree[key]
        ok = {
            "dict": isinstance(v, dict),
            "list": isinstance(v, list),
            "str": isinstance(v, str),
            "bool": isinstance(v, bool),
            "int": _is_int(v),
            "num": _is_num(v),
            "num_or_null": v is None or _is_num(v),
        }[kind]
        if not ok:
            want = {"dict": "an object", "list": "an array", "str": "a string", "bool": "a boolean (true/false)",
                    "int": "an integer", "num": "a finite number", "num_or_null": "a number or null"}[kind]
            self.fail(full, f"expected {want}, got {json.dumps(v)[:40]}")
        return v

    def version(self, tree: dict, where: str, want: int) -> None:
        v = self.get(tree, "version", where, "int")
        if v != want:
            self.fail(f"{where}version", f"version {v} is not supported (want {want})")

    def numbers(self, v: Any, key: str, n: int) -> list[float]:
        if not isinstance(v, list) or len(v) != n or not all(_is_num(x) for x in v):
            self.fail(key, f"expected exactly {n} numbers, got {json.dumps(v)[:60]}")
        return v

    def latlon(self, lat: float, lon: float, key: str) -> None:
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            self.fail(key, f"latitude/longitude out of range: {lat}, {lon}")


def _check_plan_header(c: "_Checker", tree: Any) -> None:
    """A ``.plan``'s top level: a JSON object with ``fileType`` "Plan" and ``version`` 1."""
    if not isinstance(tree, dict):
        c.fail("(top level)", "expected a JSON object")
    ft = c.get(tree, "fileType", "", "str")
    if ft != "Plan":
        c.fail("fileType", f"unknown fileType {ft!r} (want 'Plan')")
    c.version(tree, "", 1)


def validate_plan_tree(tree: Any, path: str | Path | None = None, *, strict: bool = True) -> None:
    """Check a ``.plan`` JSON tree against QGC's (and MAVSDK's) rules; raise MissionFormatError.

    ``strict=True`` (what we write) additionally requires ``doJumpId`` 1..n in order and an
    AltitudeMode consistent with the frame; ``strict=False`` (reading) accepts their absence."""
    c = _Checker(path, strict)
    _check_plan_header(c, tree)
    c.get(tree, "groundStation", "", "str", required=strict)
    mission = c.get(tree, "mission", "", "dict")
    fence = c.get(tree, "geoFence", "", "dict")
    rally = c.get(tree, "rallyPoints", "", "dict")

    # mission
    c.version(mission, "mission.", 2)
    c.get(mission, "firmwareType", "mission.", "int")
    c.get(mission, "vehicleType", "mission.", "int")
    c.get(mission, "cruiseSpeed", "mission.", "num")
    c.get(mission, "hoverSpeed", "mission.", "num")
    c.get(mission, "globalPlanAltitudeMode", "mission.", "int", required=False)
    home = c.numbers(c.get(mission, "plannedHomePosition", "mission.", "list"), "mission.plannedHomePosition", 3)
    c.latlon(home[0], home[1], "mission.plannedHomePosition")
    items = c.get(mission, "items", "mission.", "list")
    for k, it in enumerate(items):
        where = f"mission.items[{k}]."
        if not isinstance(it, dict):
            c.fail(where[:-1], "expected an object")
        typ = c.get(it, "type", where, "str")
        if typ == "ComplexItem":
            cx = it.get("complexItemType", "?")
            c.fail(f"{where}type", f"ComplexItem ({cx}) is not supported: save the plan with simple items only")
        if typ != "SimpleItem":
            c.fail(f"{where}type", f"unknown item type {typ!r} (want 'SimpleItem')")
        cmd = c.get(it, "command", where, "int")
        frame = c.get(it, "frame", where, "int")
        if not (0 <= cmd <= 65535):
            c.fail(f"{where}command", f"command {cmd} out of range")
        if not (0 <= frame <= 255):
            c.fail(f"{where}frame", f"frame {frame} out of range")
        c.get(it, "autoContinue", where, "bool")
        jump = c.get(it, "doJumpId", where, "int", required=strict)
        if strict and jump != k + 1:
            c.fail(f"{where}doJumpId", f"doJumpId {jump}, want {k + 1} (items numbered 1..n)")
        params = c.get(it, "params", where, "list")
        if len(params) != 7:
            c.fail(f"{where}params", f"expected exactly 7 entries, got {len(params)}")
        for j, p in enumerate(params):
            if not (p is None or _is_num(p)):
                c.fail(f"{where}params[{j}]", f"expected a number or null, got {json.dumps(p)[:40]}")
        present = [key in it for key in TRIPLE]
        if any(present) and not all(present):
            missing = [key for key, p in zip(TRIPLE, present) if not p]
            c.fail(f"{where}{missing[0]}", "AltitudeMode, Altitude and AMSLAltAboveTerrain come all three or none")
        if all(present):
            mode = c.get(it, "AltitudeMode", where, "int")
            c.get(it, "Altitude", where, "num")
            c.get(it, "AMSLAltAboveTerrain", where, "num_or_null")
            if mode not in ALTITUDE_MODE_FRAMES:
                c.fail(f"{where}AltitudeMode",
                       f"AltitudeMode {mode} unknown (1 relative, 2 AMSL, 3 calc above terrain, 4 terrain frame)")
            if strict and frame not in ALTITUDE_MODE_FRAMES[mode]:
                c.fail(f"{where}AltitudeMode", f"AltitudeMode {mode} does not go with frame {frame}")
        lat, lon = (0.0 if p is None else p for p in params[4:6])
        if frame in GLOBAL_FRAMES:
            c.latlon(lat, lon, f"{where}params")
        elif not all(abs(v * xy_scale(frame)) < 2**31 for v in (lat, lon)):
            c.fail(f"{where}params", f"params 5/6 out of the int32 range of frame {frame}: {lat}, {lon}")

    # geoFence
    _check_geofence(c, fence)

    # rallyPoints
    c.version(rally, "rallyPoints.", 2)
    for k, pt in enumerate(c.get(rally, "points", "rallyPoints.", "list")):
        c.numbers(pt, f"rallyPoints.points[{k}]", 3)
        c.latlon(pt[0], pt[1], f"rallyPoints.points[{k}]")


def _check_geofence(c: _Checker, fence: dict) -> None:
    """The ``geoFence`` object: version 2, circles and polygons version 1, centres, radii, points."""
    c.version(fence, "geoFence.", 2)
    circles = c.get(fence, "circles", "geoFence.", "list")
    polygons = c.get(fence, "polygons", "geoFence.", "list")
    for k, circ in enumerate(circles):
        where = f"geoFence.circles[{k}]."
        if not isinstance(circ, dict):
            c.fail(where[:-1], "expected an object")
        c.version(circ, where, 1)
        c.get(circ, "inclusion", where, "bool")
        body = c.get(circ, "circle", where, "dict")
        centre = c.numbers(c.get(body, "center", f"{where}circle.", "list"), f"{where}circle.center", 2)
        c.latlon(centre[0], centre[1], f"{where}circle.center")
        r = c.get(body, "radius", f"{where}circle.", "num")
        if r <= 0:
            c.fail(f"{where}circle.radius", f"radius must be > 0, got {r}")
    for k, poly in enumerate(polygons):
        where = f"geoFence.polygons[{k}]."
        if not isinstance(poly, dict):
            c.fail(where[:-1], "expected an object")
        c.version(poly, where, 1)
        c.get(poly, "inclusion", where, "bool")
        pts = c.get(poly, "polygon", where, "list")
        if len(pts) < 3:
            c.fail(f"{where}polygon", f"a polygon needs at least 3 points, got {len(pts)}")
        for j, pt in enumerate(pts):
            c.numbers(pt, f"{where}polygon[{j}]", 2)
            c.latlon(pt[0], pt[1], f"{where}polygon[{j}]")
    if "breachReturn" in fence:
        c.numbers(fence["breachReturn"], "geoFence.breachReturn", 3)


def validate_plan_fence_tree(tree: Any, path: str | Path | None = None) -> None:
    """Check only what a ``.plan`` read for its fence needs: ``fileType``, ``version`` and the
    ``geoFence`` rules of :func:`validate_plan_tree` (the mission may hold anything QGC saves,
    survey ComplexItems included)."""
    c = _Checker(path, False)
    _check_plan_header(c, tree)
    _check_geofence(c, c.get(tree, "geoFence", "", "dict"))


def _no_constant(name: str):
    raise ValueError(name)


def load_plan_json(text: str, path: str | Path | None = None) -> Any:
    """``json.loads`` that names the file and line on a syntax error and rejects NaN/Infinity."""
    try:
        return json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise MissionFormatError(f"invalid JSON at column {exc.colno}: {exc.msg}", path=path, line=exc.lineno) from None
    except RecursionError:
        raise MissionFormatError("invalid JSON: nested too deeply", path=path) from None
    except ValueError as exc:
        if "digits" in str(exc):  # an integer longer than Python's digit limit
            raise MissionFormatError(f"invalid JSON: {exc}", path=path) from None
        raise MissionFormatError(f"invalid JSON: {exc} is not a JSON value (write null)", path=path) from None


def validate_plan_text(text: str, path: str | Path | None = None) -> Any:
    """Check the text of a ``.plan`` as written (strict rules); returns the parsed tree."""
    tree = load_plan_json(text, path)
    validate_plan_tree(tree, path, strict=True)
    return tree


def validate_wpl_text(text: str, path: str | Path | None = None) -> list[WplRow]:
    """Check WPL 110 text as written (QGC's strict rules); returns the parsed rows."""
    return parse_wpl_rows(text, path, strict=True)
