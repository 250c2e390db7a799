"""Zone properties a file may carry (GeoJSON ``properties``, KML ``ExtendedData``): name, role,
radius, floor and ceiling, read with one set of rules (pure).

Keys are matched case-insensitively with ``_`` and ``-`` ignored (``lowerLimit``, ``lower_limit``
and ``LOWER-LIMIT`` are one key).  Recognised (docs/formats.md "Zone files" has the table):

- name: ``name``, ``title``, ``identifier``, ``id``;
- role: ``inclusion`` (true: an operating area, not a zone; as in a QGC fence) or ``role`` =
  ``"area"`` / ``"inclusion"`` (``"zone"`` / ``"exclusion"`` are the default);
- radius of a Point (a cylinder): ``radius_m``, ``radius``;
- heights in metres with their reference in the key: ``floor_amsl_m``, ``floor_agl_m``,
  ``ceiling_amsl_m``, ``ceiling_agl_m`` (``height_amsl_m`` / ``height_agl_m`` for the ceiling);
- heights whose reference and unit are given apart (ED-269 / OpenAIP style): floor ``floor``,
  ``lower``, ``lowerLimit``, ``minAltitude``, ``min_alt``, ``alt_min``, ``bottom``; ceiling
  ``ceiling``, ``upper``, ``upperLimit``, ``maxAltitude``, ``max_alt``, ``alt_max``, ``top``,
  ``height`` (each also with ``_m``); reference ``lowerVerticalReference`` / ``floor_ref`` and
  ``upperVerticalReference`` / ``ceiling_ref`` per limit, else ``verticalReference``,
  ``altitude_ref``, ``reference`` or ``altitudeMode`` for both: ``AMSL`` / ``MSL`` / ``absolute``
  or ``AGL`` / ``SFC`` / ``GND`` / ``relativeToGround``; **without a reference a height is AGL**;
  unit ``uom``, ``uomDimensions``, ``unit``: ``M`` (default) or ``FT``.  A floor of ``"SFC"`` /
  ``"GND"`` means from the ground, a ceiling of ``"UNL"`` up to the scenario's ceiling.

A geoid-referenced ``WGS84`` height (ellipsoid), a flight level (``FL``) and two keys naming the
same limit are refused.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from gcs_planner.scenario.sources.model import AltRef, Height

__all__ = ["PropertyError", "ZoneProps", "guess_name", "read_props"]

FT_M = 0.3048


class PropertyError(ValueError):
    """A property a reader must refuse; the message names no file."""


def _norm(key: str) -> str:
    return key.lower().replace("_", "").replace("-", "")


_NAME = ("name", "title", "identifier", "id")
_FLOOR = {"floor", "floorm", "lower", "lowerm", "lowerlimit", "minaltitude", "minalt", "altmin", "bottom"}
_CEILING = {"ceiling", "ceilingm", "upper", "upperm", "upperlimit", "maxaltitude", "maxalt", "altmax", "top",
            "height", "heightm"}
_EXPLICIT = {"flooramslm": ("floor", AltRef.AMSL), "flooraglm": ("floor", AltRef.AGL),
             "ceilingamslm": ("ceiling", AltRef.AMSL), "ceilingaglm": ("ceiling", AltRef.AGL),
             "heightamslm": ("ceiling", AltRef.AMSL), "heightaglm": ("ceiling", AltRef.AGL)}
_REF_BOTH = {"verticalreference", "altituderef", "altref", "reference", "altitudemode"}
_REF_FLOOR = {"lowerverticalreference", "floorref", "floorreference"}
_REF_CEILING = {"upperverticalreference", "ceilingref", "ceilingreference"}
_UNIT = {"uom", "uomdimensions", "unit", "units"}
_RADIUS = {"radiusm", "radius"}
_REFS = {"amsl": AltRef.AMSL, "msl": AltRef.AMSL, "absolute": AltRef.AMSL, "alt": AltRef.AMSL,
         "agl": AltRef.AGL, "sfc": AltRef.AGL, "gnd": AltRef.AGL, "relativetoground": AltRef.AGL,
         "clamptoground": AltRef.AGL}
_GROUND = {"sfc", "gnd", "ground", "surface"}
_UNLIMITED = {"unl", "unlim", "unltd", "unlimited"}


class ZoneProps:
    """The zone properties of one feature (see the module docstring)."""

    __slots__ = ("name", "inclusion", "radius_m", "floor", "ceiling")

    def __init__(self, name: str, inclusion: bool, radius_m: float | None, floor: Height | None,
                 ceiling: Height | None):
        self.name = name
        self.inclusion = inclusion
        self.radius_m = radius_m
        self.floor = floor
        self.ceiling = ceiling


def _number(v: Any, key: str) -> float:
    if isinstance(v, bool):
        raise PropertyError(f"property {key!r} must be a number, got {v!r}")
    if isinstance(v, str):
        try:
            v = float(v.strip())
        except ValueError:
            raise PropertyError(f"property {key!r} must be a number, got {v!r}") from None
    if not isinstance(v, (int, float)):
        raise PropertyError(f"property {key!r} must be a number, got {type(v).__name__}")
    try:
        f = float(v)
    except OverflowError:
        raise PropertyError(f"property {key!r} is a number too large for a float") from None
    if not math.isfinite(f):
        raise PropertyError(f"property {key!r} must be finite, got {v!r}")
    return f


def _ref(v: Any, key: str) -> AltRef:
    s = _norm(str(v).strip())
    if s in _REFS:
        return _REFS[s]
    if s in ("wgs84", "ellipsoid", "hae"):
        raise PropertyError(f"property {key!r} = {v!r}: ellipsoid (WGS84) heights are not supported: give AMSL or AGL")
    raise PropertyError(f"property {key!r} = {v!r}: unknown height reference (AMSL, MSL, AGL, SFC, GND)")


def _unit(v: Any, key: str) -> float:
    s = str(v).strip().lower()
    if s in ("m", "meter", "meters", "metre", "metres"):
        return 1.0
    if s in ("ft", "feet", "foot"):
        return FT_M
    if s == "fl":
        raise PropertyError(f"property {key!r} = {v!r}: flight levels are not supported: give metres or feet")
    raise PropertyError(f"property {key!r} = {v!r}: unknown unit (M or FT)")


def guess_name(props: Mapping[str, Any] | None) -> str:
    """The feature's name by the name keys, without checking anything else (for messages about
    properties that fail :func:`read_props`)."""
    names = {_norm(str(k)): v for k, v in dict(props or {}).items()}
    for n in _NAME:
        if names.get(n) not in (None, ""):
            return str(names[n]).strip()
    return ""


def read_props(props: Mapping[str, Any] | None) -> ZoneProps:
    """The zone properties of a feature's ``props`` (a GeoJSON ``properties`` object or the
    ``ExtendedData`` of a KML placemark, value strings included); PropertyError on a bad one."""
    props = dict(props or {})
    seen: dict[str, tuple[str, Any]] = {}  # normalised key -> (original key, value)
    for k, v in props.items():
        n = _norm(str(k))
        if n in seen:
            raise PropertyError(f"properties {seen[n][0]!r} and {k!r} are the same key")
        seen[n] = (str(k), v)

    def pick(names) -> tuple[str, Any] | None:
        hits = [seen[n] for n in sorted(names) if n in seen and seen[n][1] is not None]
        if len(hits) > 1:
            raise PropertyError(f"properties {hits[0][0]!r} and {hits[1][0]!r} name the same limit")
        return hits[0] if hits else None

    name = ""
    for n in _NAME:
        if n in seen and seen[n][1] not in (None, ""):
            name = str(seen[n][1]).strip()
            break
    inclusion = False
    if "inclusion" in seen:
        v = seen["inclusion"][1]
        if isinstance(v, str) and v.strip().lower() in ("true", "false", "1", "0"):
            v = v.strip().lower() in ("true", "1")
        if not isinstance(v, (bool, int)) or v not in (True, False, 0, 1):
            raise PropertyError(f"property 'inclusion' must be true or false, got {v!r}")
        inclusion = bool(v)
    if "role" in seen:
        r = str(seen["role"][1]).strip().lower()
        if r not in ("area", "inclusion", "zone", "exclusion"):
            raise PropertyError(f"property 'role' = {seen['role'][1]!r}: use 'zone' or 'area'")
        inclusion = inclusion or r in ("area", "inclusion")
    radius = pick(_RADIUS)
    radius_m = None
    if radius is not None:
        radius_m = _number(radius[1], radius[0])
        if radius_m <= 0:
            raise PropertyError(f"property {radius[0]!r} must be > 0 m, got {radius[1]!r}")

    unit = pick(_UNIT)
    scale = _unit(unit[1], unit[0]) if unit is not None else 1.0
    both = pick(_REF_BOTH)
    limits: dict[str, Height | None] = {}
    for which, names, ref_names in (("floor", _FLOOR, _REF_FLOOR), ("ceiling", _CEILING, _REF_CEILING)):
        explicit = [(seen[n][0], seen[n][1], ref) for n, (w, ref) in _EXPLICIT.items()
                    if w == which and n in seen and seen[n][1] is not None]
        generic = pick(names)
        if len(explicit) + (generic is not None) > 1:
            keys = [e[0] for e in explicit] + ([generic[0]] if generic else [])
            raise PropertyError(f"properties {keys[0]!r} and {keys[1]!r} name the same limit")
        if explicit:
            key, v, ref = explicit[0]
            limits[which] = Height(value_m=_number(v, key), ref=ref)
            continue
        if generic is None:
            limits[which] = None
            continue
        key, v = generic
        word = _norm(v.strip()) if isinstance(v, str) else ""
        if which == "floor" and word in _GROUND:
            limits[which] = None
            continue
        if which == "ceiling" and word in _UNLIMITED:
            limits[which] = None
            continue
        own = pick(ref_names)
        ref_src = own if own is not None else both
        ref = _ref(ref_src[1], ref_src[0]) if ref_src is not None else AltRef.AGL
        limits[which] = Height(value_m=_number(v, key) * scale, ref=ref)
    floor, ceiling = limits["floor"], limits["ceiling"]
    if floor is not None and ceiling is not None and floor.ref is ceiling.ref and ceiling.value_m <= floor.value_m:
        raise PropertyError(f"ceiling {ceiling} is not above floor {floor}")
    return ZoneProps(name=name, inclusion=inclusion, radius_m=radius_m, floor=floor, ceiling=ceiling)
