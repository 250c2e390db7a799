"""KML (OGC KML 2.2, Google Earth) and KMZ zone files -> a
:class:`~gcs_planner.scenario.sources.model.ZoneFile`.

Every ``Placemark`` (at any depth of Document / Folder) is a feature, named by its ``<name>``, its
properties taken from ``ExtendedData`` (``<Data name=..><value>`` and ``<SimpleData name=..>``,
the names of :mod:`~gcs_planner.scenario.sources.props`).  Geometries: ``Polygon``
(``outerBoundaryIs`` and any ``innerBoundaryIs``: holes), ``MultiGeometry`` of those, and a
``Point`` with a ``radius_m`` property (a cylinder).  Coordinates ``lon,lat[,alt]``.

Heights: the properties win.  Without a ceiling property, a polygon drawn at an altitude (every
vertex with one) whose ``altitudeMode`` is ``absolute`` has that altitude as its ceiling AMSL,
``relativeToGround`` as its ceiling above the ground (how Google Earth draws an extruded airspace
block: ``extrude`` 1 from the ground up to the outline); ``clampToGround`` (the default) carries
no height.  The highest vertex counts when they differ.  ``relativeToSeaFloor`` /
``clampToSeaFloor`` are refused.

Safety: the standard library's expat parser, with any document type declaration refused before
parsing (``<!DOCTYPE``, ``<!ENTITY``: KML needs neither), so no entity expansion ("billion laughs")
and no external entity can happen; that is what defusedxml would add, without a dependency.  A KMZ
is read with ``zipfile``: its first ``.kml`` member (``doc.kml`` first), at most 64 MiB unpacked.
"""

from __future__ import annotations

import io
import re
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from gcs_planner.errors import ZoneFileError
from gcs_planner.scenario.sources.features import (MAX_FILE_BYTES, feature_label, make_circle, make_polygon,
                                                   read_text_file, refuse, zone_file)
from gcs_planner.scenario.sources.model import AltRef, GeoCircle, GeoPolygon, Height, ZoneFile
from gcs_planner.scenario.sources.props import PropertyError, ZoneProps, read_props
from gcs_planner.scenario.sources.rings import RingError

__all__ = ["parse_kml", "read_kml"]

_DTD = re.compile(rb"<!\s*(DOCTYPE|ENTITY)", re.I)


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def _child(el: ET.Element, name: str) -> ET.Element | None:
    for c in el:
        if _local(c.tag) == name:
            return c
    return None


def _children(el: ET.Element, name: str) -> list[ET.Element]:
    return [c for c in el if _local(c.tag) == name]


def _text(el: ET.Element | None) -> str:
    return "" if el is None or el.text is None else el.text.strip()


def _coords(el: ET.Element | None, what: str) -> list[tuple[float, float, float | None]]:
    """``<coordinates>`` text -> [(lat, lon, alt or None)]."""
    if el is None:
        raise RingError(f"{what} has no <coordinates>")
    out = []
    for k, tok in enumerate(_text(el).split()):
        parts = tok.split(",")
        if len(parts) not in (2, 3):
            raise RingError(f"{what} coordinate {k}: {tok[:40]!r} is not lon,lat[,alt]")
        try:
            vals = [float(v) for v in parts]
        except ValueError:
            raise RingError(f"{what} coordinate {k}: {tok[:40]!r} is not lon,lat[,alt]") from None
        out.append((vals[1], vals[0], vals[2] if len(vals) == 3 else None))
    return out


def _ring(boundary: ET.Element | None, what: str) -> list[tuple[float, float, float | None]]:
    ring = _child(boundary, "LinearRing") if boundary is not None else None
    if ring is None:
        raise RingError(f"{what} has no <LinearRing>")
    return _coords(_child(ring, "coordinates"), what)


def _altitude_mode(poly: ET.Element) -> str:
    for c in poly:
        if _local(c.tag) == "altitudeMode":
            return _text(c) or "clampToGround"
    return "clampToGround"


def _props(placemark: ET.Element) -> dict[str, str]:
    out: dict[str, str] = {}
    ext = _child(placemark, "ExtendedData")
    if ext is None:
        return out
    for el in ext.iter():
        tag = _local(el.tag)
        if tag == "Data" and el.get("name"):
            out[el.get("name")] = _text(_child(el, "value"))
        elif tag == "SimpleData" and el.get("name"):
            out[el.get("name")] = _text(el)
    return out


class _Reader:
    def __init__(self, path: str | Path):
        self.path = path
        self.items: list[GeoPolygon | GeoCircle] = []
        self.inclusion: list[bool] = []

    def polygon(self, poly: ET.Element, props: ZoneProps, where: str) -> GeoPolygon:
        outer = _ring(_child(poly, "outerBoundaryIs"), "outer ring")
        holes = [_ring(b, f"hole {k}") for k, b in enumerate(_children(poly, "innerBoundaryIs"))]
        mode = _altitude_mode(poly)
        ceiling = props.ceiling
        if mode in ("relativeToSeaFloor", "clampToSeaFloor"):
            raise RingError(f"altitudeMode {mode} is not supported (absolute, relativeToGround or clampToGround)")
        if mode not in ("absolute", "relativeToGround", "clampToGround"):
            raise RingError(f"unknown altitudeMode {mode!r} (absolute, relativeToGround or clampToGround)")
        alts = [a for _, _, a in outer]
        if ceiling is None and mode != "clampToGround" and alts and all(a is not None for a in alts):
            ref = AltRef.AMSL if mode == "absolute" else AltRef.AGL
            ceiling = Height(value_m=max(alts), ref=ref)  # type: ignore[type-var]
            if props.floor is not None and props.floor.ref is ref and ceiling.value_m <= props.floor.value_m:
                raise PropertyError(f"the outline's altitude {ceiling} is not above the floor {props.floor}")
        p = ZoneProps(name=props.name, inclusion=props.inclusion, radius_m=props.radius_m, floor=props.floor,
                      ceiling=ceiling)
        return make_polygon([(a, b) for a, b, _ in outer], [[(a, b) for a, b, _ in h] for h in holes], p, where)

    def geometry(self, g: ET.Element, props: ZoneProps, where: str) -> None:
        kind = _local(g.tag)
        if kind == "Polygon":
            self.add(self.polygon(g, props, where), props)
        elif kind == "Point":
            pts = _coords(_child(g, "coordinates"), "Point")
            if len(pts) != 1:
                raise RingError(f"a Point has one coordinate, got {len(pts)}")
            self.add(make_circle(pts[0][0], pts[0][1], props, where), props)
        elif kind == "MultiGeometry":
            subs = [c for c in g if _local(c.tag) in _GEOMETRIES]
            if not subs:
                raise RingError("an empty MultiGeometry")
            for k, sub in enumerate(subs):
                name = f"{props.name} #{k}" if props.name else ""
                p = ZoneProps(name=name, inclusion=props.inclusion, radius_m=props.radius_m, floor=props.floor,
                              ceiling=props.ceiling)
                try:
                    self.geometry(sub, p, f"{where} geometry {k}")
                except (RingError, PropertyError) as exc:
                    raise type(exc)(f"geometry {k}: {exc}") from None
        else:
            raise RingError(f"a {kind} is not a zone (use Polygon, MultiGeometry of polygons, or a Point with a "
                            f"radius_m in its ExtendedData)")

    def add(self, item: GeoPolygon | GeoCircle, props: ZoneProps) -> None:
        self.items.append(item)
        self.inclusion.append(props.inclusion)

    def placemark(self, pm: ET.Element, index: int) -> None:
        name = _text(_child(pm, "name"))
        label = feature_label("placemark", index, name)
        try:
            props = read_props(_props(pm))
        except PropertyError as exc:
            raise refuse(exc, self.path, label) from None
        if name:
            props.name = name
        geoms = [c for c in pm if _local(c.tag) in _GEOMETRIES | _OTHER_GEOMETRIES]
        if not geoms:
            raise ZoneFileError("has no geometry", path=self.path, feature=label)
        try:
            for g in geoms:
                self.geometry(g, props, label)
        except (RingError, PropertyError) as exc:
            raise refuse(exc, self.path, label) from None


_GEOMETRIES = frozenset({"Polygon", "MultiGeometry", "Point"})
_OTHER_GEOMETRIES = frozenset({"LineString", "LinearRing", "Model", "Track", "MultiTrack"})


def parse_kml(data: bytes, path: str | Path = "<kml>") -> ZoneFile:
    """KML bytes -> the zones and areas they hold (see the module docstring)."""
    if _DTD.search(data):
        raise ZoneFileError("has a document type declaration (<!DOCTYPE or <!ENTITY): refused, KML needs none",
                            path=path)
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        line, col = exc.position
        raise ZoneFileError(f"invalid XML at line {line}, column {col + 1}: {str(exc).split(':')[0]}",
                            path=path) from None
    if _local(root.tag) != "kml":
        raise ZoneFileError(f"not a KML document (root element <{_local(root.tag)}>, want <kml>)", path=path)
    r = _Reader(path)
    for i, pm in enumerate(el for el in root.iter() if _local(el.tag) == "Placemark"):
        r.placemark(pm, i)
    if not r.items:
        raise ZoneFileError("holds no zone (no Placemark with a Polygon or a Point)", path=path)
    return zone_file(path, r.items, r.inclusion)


def _kmz_member(data: bytes, path: str | Path) -> bytes:
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            names = [n for n in z.namelist() if n.lower().endswith(".kml")]
            if not names:
                raise ZoneFileError("a KMZ without a .kml inside", path=path)
            name = "doc.kml" if "doc.kml" in names else names[0]
            info = z.getinfo(name)
            if info.file_size > MAX_FILE_BYTES:
                raise ZoneFileError(f"{name} unpacks to {info.file_size} bytes, more than the {MAX_FILE_BYTES} "
                                    f"supported", path=path)
            with z.open(info) as f:
                return f.read(MAX_FILE_BYTES + 1)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError, RuntimeError, ValueError,
            NotImplementedError) as exc:
        raise ZoneFileError(f"not a readable KMZ (zip): {exc}", path=path) from None


def read_kml(path: str | Path) -> ZoneFile:
    """:func:`parse_kml` of a ``.kml`` file, or of the KML inside a ``.kmz``."""
    data = read_text_file(path, "KML file")
    if Path(path).suffix.lower() == ".kmz" or data[:4] == b"PK\x03\x04":
        data = _kmz_member(data, path)
    return parse_kml(data, path)
