"""Fences as zones and zones as fences.

Reading (``gcs-planner scenario --zones mission.plan``: "plan around the fence I already drew"):
:func:`read_plan_fence` turns a QGC ``.plan``'s ``geoFence`` into a
:class:`~gcs_planner.scenario.sources.model.ZoneFile`: exclusion polygons and circles become
no-fly zones (from the ground up to the scenario's ceiling: a fence has no height), an inclusion
polygon the operating area (an inclusion circle: its inscribed 32-gon).  It reuses this package's
``.plan`` JSON loader and geoFence rules (:mod:`mission_io.validate`), checking only the fence: a
plan holding survey ComplexItems is read for its fence all the same.  :func:`read_zone_file`
picks the reader of any zone file by its suffix (``.geojson`` / ``.json``, ``.kml`` / ``.kmz``,
``.plan``), or by its first bytes.

Errors are one line naming the file and the feature (:class:`~gcs_planner.errors.ZoneFileError`,
or the ``.plan`` reader's :class:`~gcs_planner.errors.MissionFormatError`, both exit 4).
"""

from __future__ import annotations

from pathlib import Path

from gcs_planner.errors import ZoneFileError
from gcs_planner.scenario.sources import read_geojson, read_kml
from gcs_planner.scenario.sources.features import make_circle, make_polygon, read_text_file, refuse, zone_file
from gcs_planner.scenario.sources.model import ZoneFile
from gcs_planner.scenario.sources.props import PropertyError, ZoneProps
from gcs_planner.scenario.sources.rings import RingError
from mission_io.validate import load_plan_json, validate_plan_fence_tree

__all__ = ["ZONE_SUFFIXES", "read_plan_fence", "read_zone_file"]

ZONE_SUFFIXES = {".geojson": "geojson", ".json": "geojson", ".kml": "kml", ".kmz": "kml", ".plan": "plan"}


def parse_plan_fence(text: str, path: str | Path = "<plan>") -> ZoneFile:
    """The ``geoFence`` of ``.plan`` text as zones (exclusions) and areas (inclusions)."""
    tree = load_plan_json(text, path)
    validate_plan_fence_tree(tree, path)
    fence = tree["geoFence"]
    items, inclusion = [], []
    for k, poly in enumerate(fence["polygons"]):
        where = f"geoFence.polygons[{k}]"
        props = ZoneProps(name="", inclusion=poly["inclusion"], radius_m=None, floor=None, ceiling=None)
        try:
            items.append(make_polygon([(float(p[0]), float(p[1])) for p in poly["polygon"]], (), props, where))
        except (RingError, PropertyError) as exc:
            raise refuse(exc, path, where) from None
        inclusion.append(bool(poly["inclusion"]))
    for k, circ in enumerate(fence["circles"]):
        where = f"geoFence.circles[{k}]"
        c = circ["circle"]
        props = ZoneProps(name="", inclusion=circ["inclusion"], radius_m=float(c["radius"]), floor=None, ceiling=None)
        try:
            items.append(make_circle(float(c["center"][0]), float(c["center"][1]), props, where))
        except (RingError, PropertyError) as exc:
            raise refuse(exc, path, where) from None
        inclusion.append(bool(circ["inclusion"]))
    if not items:
        raise ZoneFileError("its geoFence holds no polygon and no circle", path=path)
    return zone_file(path, items, inclusion)


def read_plan_fence(path: str | Path) -> ZoneFile:
    """:func:`parse_plan_fence` of a ``.plan`` file."""
    data = read_text_file(path, ".plan file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ZoneFileError(f"not UTF-8 text (byte {exc.start})", path=path) from None
    return parse_plan_fence(text, path)


def zone_file_kind(path: str | Path) -> str:
    """``geojson`` / ``kml`` / ``plan`` from the suffix, else from the first bytes."""
    p = Path(path)
    kind = ZONE_SUFFIXES.get(p.suffix.lower())
    if kind is not None:
        return kind
    head = read_text_file(p, "zone file")[:4096].lstrip(b"\xef\xbb\xbf \t\r\n")
    if head.startswith(b"PK\x03\x04") or head.startswith(b"<"):
        return "kml"
    if head.startswith(b"{"):
        return "plan" if b'"fileType"' in head and b'"Plan"' in head else "geojson"
    raise ZoneFileError("unknown zone file kind: name it .geojson, .kml, .kmz or .plan", path=p)


def read_zone_file(path: str | Path) -> ZoneFile:
    """The zones and areas of a GeoJSON, KML / KMZ or QGC ``.plan`` file."""
    kind = zone_file_kind(path)
    if kind == "geojson":
        return read_geojson(path)
    if kind == "kml":
        return read_kml(path)
    return read_plan_fence(path)
