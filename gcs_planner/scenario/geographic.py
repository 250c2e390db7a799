"""The geographic form of a scenario TOML: WGS-84 inputs turned into the ENU tree the reader builds.

A scenario may give its start and goal centres, its cylinders, its polygon zones and its operating
area in latitude / longitude, with altitudes above mean sea level or above the ground
(docs/scenarios.md "Geographic form")::

    [start]                        # instead of start_m
    lat_deg = 47.3977
    lon_deg = 8.5456
    alt_agl_m = 25.0               # or alt_amsl_m
    [[nfz]]                        # a cylinder: lat_deg, lon_deg instead of x_m, y_m
    lat_deg = 47.399
    lon_deg = 8.548
    radius_m = 40.0
    height_agl_m = 60.0            # or height_amsl_m, height_m (frame z); absent: limits.alt_max_m
    [[nfz_polygon]]
    name = "stadium"
    points_deg = [[47.40, 8.55], [47.40, 8.56], [47.41, 8.56]]
    holes_deg = [[[lat, lon], ...]]
    floor_agl_m = 0.0              # floor_amsl_m / floor_agl_m / floor_m; absent: from the ground
    ceiling_amsl_m = 620.0         # ceiling_amsl_m / ceiling_agl_m / ceiling_m; absent: limits.alt_max_m
    [area]
    points_deg = [[lat, lon], ...]

:func:`resolve_geographic` converts them to the ENU keys (``start_m``, ``x_m`` / ``y_m``,
``points_m``, ``floor_m`` / ``ceiling_m``, ...) before the reader builds the scenario, so
``Scenario.to_dict()`` (and ``result.json``) hold one frame:

- ``[origin]`` may be left out (or give only ``alt_m``): its latitude / longitude are then the
  centre of the bounding box of every geographic input, rounded to 1e-7 deg, and its altitude
  the DEM's ground there (``[terrain] kind = "geotiff"``), else 0;
- ``[bounds]`` may be left out: the bounding box of ``[area]``, or without one of every input
  (cylinders with their radius), grown by max(100 m, 10 % of its larger side, the formation's
  extent) and rounded out to whole metres;
- heights: AMSL -> ``value - origin.alt_m``; AGL of a start / goal centre -> the terrain under
  it + value; AGL of a zone's ceiling -> the highest terrain under the zone + value, of a floor ->
  the lowest terrain under it + value (so the prism never shrinks; the terrain is sampled on the
  vertices, along the edges and on a 33 x 33 grid inside);
- every geographic point must lie within 100 km of the origin (the local tangent plane is
  accurate to centimetres there; farther, split the site).

Errors are :class:`~gcs_planner.errors.ConfigError` naming the source and the dotted key.  Pure
but for the DEM it reads (through the terrain builder it is given).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from gcs_planner.errors import ConfigError
from gcs_planner.geo import geodetic_to_enu
from gcs_planner.plan import GeoOrigin
from gcs_planner.scenario.schema import Bounds
from gcs_planner.plan import points_in_ring
from gcs_planner.scenario.sources.rings import RingError, check_polygon, clean_ring
from gcs_planner.scenario.tables import _Table
from gcs_planner.scenario.terrain import Terrain, dem_height_amsl_m, read_geotiff_dem

__all__ = ["MAX_DISTANCE_M", "is_geographic", "resolve_geographic"]

MAX_DISTANCE_M = 100_000.0  # geographic inputs farther than this from the origin are refused [m]
MIN_MARGIN_M = 100.0  # smallest margin of automatic bounds [m]
_GRID = 33  # terrain samples per side inside a zone's bounding box

TerrainBuilder = Callable[[_Table, GeoOrigin, Bounds], Terrain]


def is_geographic(tree: Mapping[str, Any]) -> bool:
    """True if the tree uses any key of the geographic form."""
    if not isinstance(tree, Mapping):
        return False
    if "start" in tree or "goal" in tree:
        return True

    def tables(k: str) -> list:
        v = tree.get(k, [])
        return [t for t in v if isinstance(t, Mapping)] if isinstance(v, list) else []

    area = tree.get("area")
    return (any("lat_deg" in t or "lon_deg" in t for t in tables("nfz"))
            or any("points_deg" in t for t in tables("nfz_polygon"))
            or (isinstance(area, Mapping) and "points_deg" in area))


class _Geo:
    """One resolution: the tree's geographic points, collected first, then converted."""

    def __init__(self, tree: Mapping[str, Any], source: str):
        self.source = source
        self.top = _Table(tree, "", source)
        self.tree = dict(tree)
        self.points: list[tuple[str, float, float, float]] = []  # (key, lat, lon, radius_m)

    def err(self, key: str, msg: str) -> ConfigError:
        return ConfigError(msg, source=self.source, field=key)

    # ------------------------------------------------------------------ reading
    def latlon(self, t: _Table, k_lat: str = "lat_deg", k_lon: str = "lon_deg") -> tuple[float, float]:
        lat, lon = t.number(k_lat), t.number(k_lon)
        if not (-90.0 < lat < 90.0):
            raise t.error(k_lat, f"must be in (-90, 90) deg, got {lat}")
        if not (-180.0 <= lon <= 180.0):
            raise t.error(k_lon, f"must be in [-180, 180] deg, got {lon}")
        return lat, lon

    def ring(self, t: _Table, key: str, value: Any, what: str) -> tuple[tuple[float, float], ...]:
        if (not isinstance(value, (list, tuple))
                or any(not isinstance(p, (list, tuple)) or len(p) != 2
                       or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in p) for p in value)):
            raise t.error(key, "must be an array of [lat_deg, lon_deg] pairs")
        try:
            return clean_ring([(float(p[0]), float(p[1])) for p in value], what)
        except OverflowError:
            raise t.error(key, "holds a number too large for a float") from None
        except RingError as exc:
            raise t.error(key, str(exc)) from None

    # ------------------------------------------------------------------ geometry
    def enu(self, lat: np.ndarray, lon: np.ndarray, origin: GeoOrigin) -> np.ndarray:
        geo = np.stack([np.asarray(lat, float), np.asarray(lon, float), np.full(np.shape(lat), origin.alt_m)], -1)
        return geodetic_to_enu(geo, origin)[..., :2]


def _round(v: float) -> float:
    return round(float(v), 3)


def _terrain_range(terrain: Terrain, xy: np.ndarray, holes: list[np.ndarray] | None = None,
                   radius_m: float | None = None) -> tuple[float, float]:
    """(lowest, highest) terrain [m, frame z] under a polygon (``xy`` (n, 2)) or a disc (centre
    ``xy`` (1, 2), ``radius_m``)."""
    if radius_m is not None:
        c = xy[0]
        a = np.linspace(0.0, 2.0 * math.pi, 64, endpoint=False)
        edge = c + radius_m * np.stack([np.cos(a), np.sin(a)], axis=1)
        g = np.linspace(-radius_m, radius_m, _GRID)
        gx, gy = np.meshgrid(c[0] + g, c[1] + g)
        inside = np.hypot(gx - c[0], gy - c[1]) <= radius_m
        pts = np.concatenate([edge, xy, np.stack([gx[inside], gy[inside]], axis=1)])
    else:
        rings = [xy] + list(holes or [])
        edges = []
        for r in rings:
            nxt = np.roll(r, -1, axis=0)
            u = np.linspace(0.0, 1.0, 9, endpoint=False)[:, None, None]
            edges.append((r[None] * (1 - u) + nxt[None] * u).reshape(-1, 2))
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], _GRID), np.linspace(lo[1], hi[1], _GRID))
        inside = points_in_ring(np.stack([gx.ravel(), gy.ravel()], axis=1), xy).reshape(gx.shape)
        pts = np.concatenate(edges + [np.stack([gx[inside], gy[inside]], axis=1)])
    h = np.asarray(terrain.height_m(pts[:, 0], pts[:, 1]), dtype=float)
    return float(h.min()), float(h.max())


def resolve_geographic(tree: Mapping[str, Any], source: str, base_dir: Path,
                       build_terrain: TerrainBuilder) -> tuple[Mapping[str, Any], Terrain | None]:
    """The ENU tree of a geographic-form tree and the terrain built for it (pass it on to the
    reader, which would otherwise build it again); ``(tree, None)`` unchanged for an ENU tree."""
    if not is_geographic(tree):
        return tree, None
    g = _Geo(tree, source)
    top = g.top

    # ---------------------------------------------------------------- collect the inputs
    centres: dict[str, tuple[_Table, float, float]] = {}
    for which in ("start", "goal"):
        if top.has(which):
            if top.has(f"{which}_m"):
                raise g.err(which, f"give either [{which}] (lat_deg, lon_deg) or {which}_m, not both")
            t = top.table(which)
            lat, lon = g.latlon(t)
            centres[which] = (t, lat, lon)
            g.points.append((which, lat, lon, 0.0))
    cylinders: list[tuple[int, _Table, float, float]] = []
    for i, t in enumerate(top.tables("nfz")):
        if t.has("lat_deg") or t.has("lon_deg"):
            if t.has("x_m") or t.has("y_m"):
                raise t.error("lat_deg", "give either lat_deg / lon_deg or x_m / y_m, not both")
            lat, lon = g.latlon(t)
            r = t.number("radius_m")
            cylinders.append((i, t, lat, lon))
            g.points.append((t.path, lat, lon, max(r, 0.0)))
    polygons: list[tuple[int, _Table, tuple, tuple]] = []
    for i, t in enumerate(top.tables("nfz_polygon")):
        if t.has("points_deg"):
            if t.has("points_m") or t.has("holes_m"):
                raise t.error("points_deg", "give either points_deg / holes_deg or points_m / holes_m, not both")
            outer = g.ring(t, "points_deg", t.raw("points_deg"), "outer ring")
            holes_raw = t.raw("holes_deg", [])
            if not isinstance(holes_raw, (list, tuple)):
                raise t.error("holes_deg", "must be an array of rings")
            holes = tuple(g.ring(t, "holes_deg", h, f"hole {k}") for k, h in enumerate(holes_raw))
            try:
                check_polygon(outer, holes)
            except RingError as exc:
                raise t.error("points_deg", str(exc)) from None
            polygons.append((i, t, outer, holes))
            g.points += [(t.path, lat, lon, 0.0) for lat, lon in outer]
        elif t.has("holes_deg"):
            raise t.error("holes_deg", "holes_deg goes with points_deg")
    area = None
    if top.has("area"):
        t = top.table("area")
        if t.has("points_deg"):
            if t.has("points_m"):
                raise t.error("points_deg", "give either points_deg or points_m, not both")
            ring = g.ring(t, "points_deg", t.raw("points_deg"), "area")
            try:
                check_polygon(ring)
            except RingError as exc:
                raise t.error("points_deg", str(exc)) from None
            area = (t, ring)
            g.points += [("area", lat, lon, 0.0) for lat, lon in ring]

    # ---------------------------------------------------------------- origin
    ot = top.table("origin", {})
    terrain_tree = tree.get("terrain", {"kind": "analytic"})
    if ot.has("lat_deg") != ot.has("lon_deg"):
        raise ot.error("lat_deg" if not ot.has("lat_deg") else "lon_deg", "give both lat_deg and lon_deg, or neither")
    if ot.has("lat_deg"):
        lat0, lon0 = g.latlon(ot)
    else:
        if not g.points:
            raise g.err("origin", "missing [origin]: give it, or geographic inputs to pick it from")
        lats = [p[1] for p in g.points]
        lons = [p[2] for p in g.points]
        lat0 = round(0.5 * (min(lats) + max(lats)), 7)
        lon0 = round(0.5 * (min(lons) + max(lons)), 7)
    if ot.has("alt_m"):
        alt0 = ot.number("alt_m")
    elif isinstance(terrain_tree, Mapping) and terrain_tree.get("kind") == "geotiff" \
            and isinstance(terrain_tree.get("file"), str):
        dem_path = (base_dir / terrain_tree["file"]).resolve()
        dem = read_geotiff_dem(dem_path, source=source, field_name="terrain.file")
        try:
            alt0 = round(dem_height_amsl_m(dem, lat0, lon0), 3)
        except ValueError as exc:
            raise g.err("terrain.file", f"the origin {exc}") from None
    else:
        alt0 = 0.0
    ot.done()
    if not math.isfinite(alt0):
        raise ot.error("alt_m", f"must be finite, got {alt0}")
    origin = GeoOrigin(lat_deg=float(lat0), lon_deg=float(lon0), alt_m=float(alt0))
    out: dict[str, Any] = g.tree
    out["origin"] = {"lat_deg": origin.lat_deg, "lon_deg": origin.lon_deg, "alt_m": origin.alt_m}

    # ---------------------------------------------------------------- plane coordinates
    if g.points:
        xy = g.enu(np.array([p[1] for p in g.points]), np.array([p[2] for p in g.points]), origin)
        d = np.hypot(xy[:, 0], xy[:, 1])
        k = int(np.argmax(d))
        if d[k] > MAX_DISTANCE_M:
            raise g.err(g.points[k][0], f"lies {d[k] / 1000:.1f} km from the origin, more than the "
                                        f"{MAX_DISTANCE_M / 1000:.0f} km a local frame covers: split the site")
        radius = np.array([p[3] for p in g.points])
    else:
        xy, radius = np.zeros((0, 2)), np.zeros(0)

    # ---------------------------------------------------------------- bounds
    if top.has("bounds"):
        bt = top.table("bounds")
        bounds = bt.build(Bounds, x_min_m=bt.number("x_min_m"), x_max_m=bt.number("x_max_m"),
                          y_min_m=bt.number("y_min_m"), y_max_m=bt.number("y_max_m"))
    else:
        if area is not None:
            axy = g.enu(np.array([p[0] for p in area[1]]), np.array([p[1] for p in area[1]]), origin)
            lo, hi = axy.min(axis=0), axy.max(axis=0)
            margin = 0.0
        else:
            pts = np.concatenate([xy, np.zeros((0, 2))]) if xy.size else np.zeros((1, 2))
            r = radius if xy.size else np.zeros(1)
            for key in ("start_m", "goal_m"):
                v = tree.get(key)
                if isinstance(v, list) and len(v) == 3 and all(isinstance(c, (int, float)) for c in v):
                    pts = np.concatenate([pts, [[float(v[0]), float(v[1])]]])
                    r = np.append(r, 0.0)
            lo = (pts - r[:, None]).min(axis=0)
            hi = (pts + r[:, None]).max(axis=0)
            span = float(max(hi - lo))
            f = tree.get("formation", {})
            extent = 0.0
            if isinstance(f, Mapping):
                n, s = f.get("n_uav"), f.get("spacing_m")
                if isinstance(n, int) and isinstance(s, (int, float)) and not isinstance(n, bool) and 0 < n <= 254:
                    extent = float(n) * float(s)
            margin = max(MIN_MARGIN_M, 0.1 * span, extent)
        lo, hi = np.round(lo - margin, 3), np.round(hi + margin, 3)  # the points are written to 1 mm
        bounds = Bounds(x_min_m=math.floor(lo[0]), x_max_m=math.ceil(hi[0]), y_min_m=math.floor(lo[1]),
                        y_max_m=math.ceil(hi[1]))
        out["bounds"] = {"x_min_m": bounds.x_min_m, "x_max_m": bounds.x_max_m, "y_min_m": bounds.y_min_m,
                         "y_max_m": bounds.y_max_m}

    # ---------------------------------------------------------------- terrain
    terrain = build_terrain(top.table("terrain", {"kind": "analytic"}), origin, bounds)

    def frame_z(t: _Table, stem: str, *, under: Callable[[], tuple[float, float]] | None, lowest: bool,
                required: bool) -> float | None:
        keys = [k for k in (f"{stem}_m", f"{stem}_amsl_m", f"{stem}_agl_m") if t.has(k)]
        if len(keys) > 1:
            raise t.error(keys[1], f"give one of {', '.join(keys)}")
        if not keys:
            if required:
                raise t.error(f"{stem}_amsl_m", f"missing key: give {stem}_amsl_m or {stem}_agl_m")
            return None
        key = keys[0]
        v = t.number(key)
        if key.endswith("_amsl_m"):
            return _round(v - origin.alt_m)
        if key.endswith("_agl_m"):
            lo, hi = under()
            return _round((lo if lowest else hi) + v)
        return v

    for which, (t, lat, lon) in centres.items():
        c = g.enu(np.array([lat]), np.array([lon]), origin)[0]
        z = frame_z(t, "alt", under=lambda c=c: (float(terrain.height_m(c[0], c[1])),) * 2, lowest=False,
                    required=True)
        t.done()
        del out[which]
        out[f"{which}_m"] = [_round(c[0]), _round(c[1]), float(z)]  # type: ignore[arg-type]

    if cylinders:
        nfz = [dict(t) if isinstance(t, Mapping) else t for t in tree.get("nfz", [])]
        for i, t, lat, lon in cylinders:
            c = g.enu(np.array([lat]), np.array([lon]), origin)
            r = t.number("radius_m")
            h = frame_z(t, "height", under=lambda c=c, r=r: _terrain_range(terrain, c, radius_m=max(r, 0.0)),
                        lowest=False, required=False)
            t.string("name", "")  # a cylinder's name is for the reader; the ENU form carries none
            t.done()
            z: dict[str, Any] = {"x_m": _round(c[0, 0]), "y_m": _round(c[0, 1]), "radius_m": r}
            if h is not None:
                z["height_m"] = h
            nfz[i] = z
        out["nfz"] = nfz

    if polygons:
        polys = [dict(t) if isinstance(t, Mapping) else t for t in tree.get("nfz_polygon", [])]
        for i, t, outer, holes in polygons:
            oxy = g.enu(np.array([p[0] for p in outer]), np.array([p[1] for p in outer]), origin)
            hxy = [g.enu(np.array([p[0] for p in h]), np.array([p[1] for p in h]), origin) for h in holes]
            under = (lambda oxy=oxy, hxy=hxy: _terrain_range(terrain, oxy, hxy))
            floor = frame_z(t, "floor", under=under, lowest=True, required=False)
            ceiling = frame_z(t, "ceiling", under=under, lowest=False, required=False)
            name = t.string("name", None)
            t.done()
            z = {}
            if name is not None:
                z["name"] = name
            z["points_m"] = [[_round(x), _round(y)] for x, y in oxy]
            if holes:
                z["holes_m"] = [[[_round(x), _round(y)] for x, y in h] for h in hxy]
            if floor is not None:
                z["floor_m"] = floor
            if ceiling is not None:
                z["ceiling_m"] = ceiling
            polys[i] = z
        out["nfz_polygon"] = polys

    if area is not None:
        t, ring = area
        t.done()
        axy = g.enu(np.array([p[0] for p in ring]), np.array([p[1] for p in ring]), origin)
        out["area"] = {"points_m": [[_round(x), _round(y)] for x, y in axy]}
    return out, terrain
