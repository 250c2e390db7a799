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

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs_planner.errors import ZoneFileError
from gcs_planner.scenario.sources import read_geojson, read_kml
from gcs_planner.scenario.sources.features import make_circle, make_polygon, read_text, read_text_file, refuse, zone_file
from gcs_planner.scenario.sources.model import ZoneFile
from gcs_planner.scenario.sources.props import PropertyError, ZoneProps
from gcs_planner.scenario.sources.rings import RingError
from mission_io.validate import load_plan_json, validate_plan_fence_tree

__all__ = ["AREA", "ZONE_SUFFIXES", "FenceCrossing", "polygon_crossings", "polygon_fence_items", "read_plan_fence",
           "read_zone_file"]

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
    text = read_text(path, ".plan file")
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


# ---------------------------------------------------------------------------------------------
# zones as fences (export)
#
# A MAVLink fence is 2-D: an exclusion polygon forbids its whole column, from the ground up, and
# an inclusion polygon allows only its column.  A polygon zone is exported as the exclusion
# polygon of its outer ring (a hole cannot be fenced: the fence keeps out of the hole too), the
# operating area as the inclusion polygon.  :func:`polygon_crossings` finds every leg whose track
# enters a fence's column although the planned path stays out of the prism (over its ceiling,
# under its floor, inside a hole) or goes through it, and every leg that leaves the area: the
# export's --over-zone policy decides about those, as it does for the cylinders.

AREA = -1  # the polygon index standing for the operating area in crossings and fleet.json


def _geodetic(plan, xy: np.ndarray) -> np.ndarray:
    """(n, 2) plan ENU [m] -> (n, 2) (lat_deg, lon_deg) of the points' feet (pymap3d, as every
    exported position: ``mission_io.convert.plan_geodetic``)."""
    from gcs_planner.geo import enu_to_geodetic

    p = np.zeros((len(xy), 3))
    p[:, :2] = xy
    return enu_to_geodetic(p, plan.origin)[:, :2]


def polygon_fence_items(plan, *, excluded: tuple[int, ...] = ()) -> list:
    """Fence items (seq 0, to be renumbered) of the plan's area (inclusion, 5001) and polygon zones
    (exclusion, 5002), one item per vertex of the outer ring in its order (counter-clockwise seen
    from above), param1 = the vertex count, frame GLOBAL, z 0; ``excluded`` polygon indices (and
    :data:`AREA`) are left out."""
    from mission_io.items import Cmd
    from mission_io.plan_json import fence_item

    out = []
    rings = []
    if len(plan.area_m) and AREA not in excluded:
        rings.append((Cmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION, plan.area_m))
    rings += [(Cmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION, z.outer_m) for k, z in enumerate(plan.polygons)
              if k not in excluded]
    for cmd, ring in rings:
        geo = _geodetic(plan, np.asarray(ring, dtype=float))
        out += [fence_item(cmd, float(lat), float(lon), param1=float(len(geo))) for lat, lon in geo]
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class FenceCrossing:
    """A leg whose horizontal track enters a polygon fence's column (or leaves the area)."""

    vehicle: int  # vehicle index
    sysid: int
    polygon: int  # plan.polygons index, or AREA
    leg: int  # leg index k (node k -> k + 1)
    how: str  # "over" / "under" / "hole" (planned outside the prism), "through" (inside it), "outside" (the area)

    @property
    def planned(self) -> bool:
        """True when the plan itself stays out of the zone (over / under / in a hole)."""
        return self.how in ("over", "under", "hole")


_COLUMN_TOP_M = 1.0e9  # a fence's column, as a prism [m]


def polygon_crossings(plan) -> tuple[FenceCrossing, ...]:
    """Every (vehicle, polygon or area, leg) whose track enters a polygon fence's column or leaves
    the operating area, by the model's exact tests (:mod:`gcs_planner.model.polygons`: the ones the
    plan's metrics count): ``through`` where the leg crosses the prism itself; else, where it
    crosses the column of the outer ring, ``hole`` if it crosses only the column of a hole,
    ``over`` / ``under`` if it passes above the ceiling / below the floor (by its height where it
    is over the zone: the leg's mean height against the ceiling when it does both)."""
    from gcs_planner.model.polygons import area_set, segment_crosses, segment_exits_area
    from gcs_planner.plan import PolygonZoneM

    wp = plan.waypoints_m
    m_idx, leg_idx = np.meshgrid(np.arange(wp.shape[0]), np.arange(wp.shape[1] - 1), indexing="ij")
    a = wp[:, :-1].reshape(-1, 3)
    b = wp[:, 1:].reshape(-1, 3)
    who = list(zip(m_idx.ravel().tolist(), leg_idx.ravel().tolist()))
    sysids = plan.vehicle_sysids
    found: list[tuple[int, int, int, str]] = []  # (vehicle, polygon, leg, how)
    if len(plan.area_m):
        out = segment_exits_area(a, b, area_set(plan.area_m))
        found += [(who[i][0], AREA, who[i][1], "outside") for i in np.flatnonzero(out)]
    for k, zone in enumerate(plan.polygons):
        column = PolygonZoneM(outer_m=zone.outer_m, ceiling_m=_COLUMN_TOP_M)
        in_column = segment_crosses(column, a, b)
        if not in_column.any():
            continue
        through = segment_crosses(zone, a, b)
        region = segment_crosses(PolygonZoneM(outer_m=zone.outer_m, holes_m=zone.holes_m, ceiling_m=_COLUMN_TOP_M),
                                 a, b)
        mean_z = 0.5 * (a[:, 2] + b[:, 2])
        for i in np.flatnonzero(in_column):
            if through[i]:
                how = "through"
            elif not region[i]:
                how = "hole"
            else:
                how = "over" if mean_z[i] >= zone.ceiling_m else "under"
            found.append((who[i][0], k, who[i][1], how))
    found.sort(key=lambda f: (f[0], f[2], f[1]))
    return tuple(FenceCrossing(vehicle=m, sysid=int(sysids[m]), polygon=k, leg=leg, how=how)
                 for m, k, leg, how in found)


def polygon_text(plan, k: int) -> str:
    """``polygon zone 2 'stadium' (8 vertices, ceiling 120 m)`` / ``the operating area`` for messages."""
    if k == AREA:
        return f"the operating area ({len(plan.area_m)} vertices)"
    z = plan.polygons[k]
    name = f" {z.name!r}" if z.name else ""
    floor = "" if z.floor_m is None else f"floor {z.floor_m:g} m, "
    return f"polygon zone {k}{name} ({len(z.outer_m)} vertices, {floor}ceiling {z.ceiling_m:g} m)"
