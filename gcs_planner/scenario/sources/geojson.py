"""GeoJSON (RFC 7946) zone files -> :class:`~gcs_planner.scenario.sources.model.ZoneFile`.

Accepted: a FeatureCollection, a Feature or a bare geometry; geometries ``Polygon`` (outer ring
and holes), ``MultiPolygon`` (one zone per part, each named ``NAME`` or ``NAME #k``), ``Point``
with a ``radius_m`` property (a cylinder) and ``GeometryCollection`` of those.  Coordinates are
``[lon, lat]`` (a third, altitude, is ignored: heights come from the properties,
:mod:`~gcs_planner.scenario.sources.props`).  Ring orientation is not trusted (normalised); the
closing vertex may be present or not.  A feature with ``"inclusion": true`` (or ``"role":
"area"``) is an operating area.  Refused, naming the file and the feature (its index in the
collection and its name): invalid JSON, another geometry type, a ring crossing the antimeridian
or containing a pole, a self-intersecting ring, fewer than 3 vertices, bad properties.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from gcs_planner.errors import ZoneFileError
from gcs_planner.scenario.sources.features import (feature_label, make_circle, make_polygon, read_text, refuse,
                                                   zone_file)
from gcs_planner.scenario.sources.model import GeoCircle, GeoPolygon, ZoneFile
from gcs_planner.scenario.sources.props import PropertyError, ZoneProps, guess_name, read_props
from gcs_planner.scenario.sources.rings import RingError

__all__ = ["parse_geojson", "read_geojson"]


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON value")


def _load(text: str, path: str | Path) -> Any:
    try:
        return json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise ZoneFileError(f"invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}", path=path) from None
    except RecursionError:
        raise ZoneFileError("invalid JSON: nested too deeply", path=path) from None
    except ValueError as exc:  # NaN / Infinity, an integer beyond Python's digit limit
        raise ZoneFileError(f"invalid JSON: {exc}", path=path) from None


def _position(p: Any, where: str) -> tuple[float, float]:
    """A GeoJSON position [lon, lat, ...] -> (lat, lon)."""
    if (not isinstance(p, list) or len(p) < 2
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in p[:2])):
        raise RingError(f"{where}: a position must be [longitude, latitude], got {json.dumps(p)[:60]}")
    try:
        return float(p[1]), float(p[0])
    except OverflowError:
        raise RingError(f"{where}: a coordinate is too large for a float") from None


def _ring(r: Any, where: str) -> list[tuple[float, float]]:
    if not isinstance(r, list):
        raise RingError(f"{where} must be an array of positions, got {type(r).__name__}")
    return [_position(p, f"{where} position {k}") for k, p in enumerate(r)]


def _polygon_rings(coords: Any) -> tuple[list, list]:
    if not isinstance(coords, list) or not coords:
        raise RingError("Polygon coordinates must be a non-empty array of rings")
    return _ring(coords[0], "outer ring"), [_ring(h, f"hole {k}") for k, h in enumerate(coords[1:])]


class _Reader:
    def __init__(self, path: str | Path):
        self.path = path
        self.items: list[GeoPolygon | GeoCircle] = []
        self.inclusion: list[bool] = []

    def geometry(self, g: Any, props: ZoneProps, where: str) -> None:
        if not isinstance(g, dict):
            raise RingError("the geometry must be an object (null geometry: nothing to plan around)")
        kind = g.get("type")
        if kind == "Polygon":
            outer, holes = _polygon_rings(g.get("coordinates"))
            self.add(make_polygon(outer, holes, props, where), props)
        elif kind == "MultiPolygon":
            parts = g.get("coordinates")
            if not isinstance(parts, list) or not parts:
                raise RingError("MultiPolygon coordinates must be a non-empty array of polygons")
            for k, part in enumerate(parts):
                sub = ZoneProps(name=f"{props.name} #{k}" if props.name else "", inclusion=props.inclusion,
                                radius_m=props.radius_m, floor=props.floor, ceiling=props.ceiling)
                try:
                    outer, holes = _polygon_rings(part)
                    self.add(make_polygon(outer, holes, sub, f"{where} polygon {k}"), props)
                except RingError as exc:
                    raise RingError(f"polygon {k}: {exc}") from None
        elif kind == "Point":
            lat, lon = _position(g.get("coordinates"), "Point")
            self.add(make_circle(lat, lon, props, where), props)
        elif kind == "GeometryCollection":
            geoms = g.get("geometries")
            if not isinstance(geoms, list):
                raise RingError("GeometryCollection needs a 'geometries' array")
            for k, sub in enumerate(geoms):
                try:
                    self.geometry(sub, props, f"{where} geometry {k}")
                except (RingError, PropertyError) as exc:
                    raise type(exc)(f"geometry {k}: {exc}") from None
        else:
            raise RingError(f"a {kind!r} geometry is not a zone (use Polygon, MultiPolygon, or a Point with a "
                            f"radius_m property)")

    def add(self, item: GeoPolygon | GeoCircle, props: ZoneProps) -> None:
        self.items.append(item)
        self.inclusion.append(props.inclusion)

    def feature(self, f: Any, index: int | None) -> None:
        kind = "feature" if index is not None else "the feature"
        label = kind if index is None else f"feature {index}"
        if not isinstance(f, dict) or f.get("type") != "Feature":
            raise ZoneFileError("expected a GeoJSON Feature object", path=self.path, feature=label)
        props_tree = f.get("properties")
        if props_tree is not None and not isinstance(props_tree, dict):
            raise ZoneFileError("'properties' must be an object or null", path=self.path, feature=label)
        try:
            props = read_props(props_tree)
        except PropertyError as exc:
            raise refuse(exc, self.path, feature_label("feature", index, guess_name(props_tree))
                         if index is not None else label) from None
        if not props.name and isinstance(f.get("id"), (str, int)) and not isinstance(f.get("id"), bool):
            props.name = str(f["id"])
        where = feature_label("feature", index, props.name) if index is not None else (
            f"the feature {props.name!r}" if props.name else "the feature")
        try:
            self.geometry(f.get("geometry"), props, where)
        except (RingError, PropertyError) as exc:
            raise refuse(exc, self.path, where) from None


def parse_geojson(text: str, path: str | Path = "<geojson>") -> ZoneFile:
    """GeoJSON text -> the zones and areas it holds (see the module docstring)."""
    tree = _load(text, path)
    r = _Reader(path)
    if not isinstance(tree, dict) or not isinstance(tree.get("type"), str):
        raise ZoneFileError("not a GeoJSON object (no 'type')", path=path)
    kind = tree["type"]
    if kind == "FeatureCollection":
        feats = tree.get("features")
        if not isinstance(feats, list):
            raise ZoneFileError("a FeatureCollection needs a 'features' array", path=path)
        for i, f in enumerate(feats):
            r.feature(f, i)
    elif kind == "Feature":
        r.feature(tree, None)
    else:
        try:
            r.geometry(tree, read_props(None), "the geometry")
        except (RingError, PropertyError) as exc:
            raise refuse(exc, path, "the geometry") from None
    if not r.items:
        raise ZoneFileError("holds no zone (no Polygon, MultiPolygon or Point feature)", path=path)
    return zone_file(path, r.items, r.inclusion)


def read_geojson(path: str | Path) -> ZoneFile:
    """:func:`parse_geojson` of a file."""
    text = read_text(path, "GeoJSON file", "utf-8-sig")
    return parse_geojson(text, path)
