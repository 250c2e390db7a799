"""Polygon rings in geographic coordinates: cleaning and the checks every zone reader applies (pure
numpy, no I/O; the planar topology test is :func:`gcs_planner.plan.rings_problem`).

A ring is a tuple of ``(lat_deg, lon_deg)`` vertices without the repeated closing vertex.  Every
reader turns the file's coordinates into rings with :func:`clean_ring` and checks polygons with
:func:`check_polygon`; both raise :class:`RingError` with a message that names no file (the
reader adds the file and the feature).  Refused, with the reason in the message:

- fewer than 3 distinct vertices, a non-finite or out-of-range coordinate;
- a vertex on a pole, a ring that winds around a pole (it "contains" it);
- an edge crossing the antimeridian (longitudes jumping by more than 180 deg between neighbours:
  such a polygon must be split at 180 deg, as RFC 7946 section 3.1.9 asks);
- a self-intersecting ring (two edges crossing or touching, an edge doubling back), a ring of
  zero area;
- a hole that is not strictly inside its outer ring, two holes that overlap or touch.

The checks project the vertices onto a local plane (equirectangular about the polygon's mean
latitude, metres): for the few-kilometre polygons a scenario holds that keeps every crossing where
it is on the ground.  Ring orientation is not trusted (RFC 7946 asks for counter-clockwise outer
rings, KML and QGC say nothing): :func:`oriented` returns the outer ring counter-clockwise and the
holes clockwise (seen from above, x east, y north).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from gcs_planner.plan import ring_area_m2, rings_problem

__all__ = ["LatLon", "Ring", "RingError", "check_polygon", "clean_ring", "local_xy_m", "oriented"]

LatLon = tuple[float, float]
Ring = tuple[LatLon, ...]

EARTH_RADIUS_M = 6_371_008.8  # mean Earth radius [m], for the local checking plane only
MAX_VERTICES = 20_000  # per ring (fences hold far fewer)


class RingError(ValueError):
    """A ring or polygon a reader must refuse; the message names no file."""


def clean_ring(points: Sequence[tuple[float, float]], what: str = "ring") -> Ring:
    """``(lat_deg, lon_deg)`` vertices -> a clean ring: finite and in range, the closing vertex and
    consecutive duplicates dropped, at least 3 vertices, no pole, no antimeridian crossing."""
    pts: list[LatLon] = []
    for k, p in enumerate(points):
        lat, lon = float(p[0]), float(p[1])
        if not (math.isfinite(lat) and math.isfinite(lon)):
            raise RingError(f"{what} vertex {k}: coordinates must be finite, got ({p[0]}, {p[1]})")
        if not (-90.0 <= lat <= 90.0):
            raise RingError(f"{what} vertex {k}: latitude {lat} is outside [-90, 90]")
        if not (-180.0 <= lon <= 180.0):
            raise RingError(f"{what} vertex {k}: longitude {lon} is outside [-180, 180]")
        if abs(lat) == 90.0:
            raise RingError(f"{what} vertex {k} is on a pole (latitude {lat}): polygons containing or "
                            f"touching a pole are not supported")
        if not pts or pts[-1] != (lat, lon):
            pts.append((lat, lon))
    if len(pts) > 1 and pts[0] == pts[-1]:
        pts.pop()
    if len(pts) < 3:
        raise RingError(f"{what} has {len(pts)} distinct vertices, a polygon needs at least 3")
    if len(pts) > MAX_VERTICES:
        raise RingError(f"{what} has {len(pts)} vertices, more than the {MAX_VERTICES} supported")
    lon = np.array([p[1] for p in pts])
    raw = np.diff(np.append(lon, lon[0]))
    wrapped = (raw + 180.0) % 360.0 - 180.0
    winding = float(np.sum(wrapped))
    if abs(winding) > 180.0:
        pole = "north" if np.mean([p[0] for p in pts]) > 0 else "south"
        raise RingError(f"{what} winds around the {pole} pole (it contains the pole): polygons containing a "
                        f"pole are not supported")
    jump = np.flatnonzero(np.abs(raw) > 180.0)
    if jump.size:
        k = int(jump[0])
        raise RingError(f"{what} crosses the antimeridian (edge {k} goes from longitude {lon[k]:g} to "
                        f"{lon[(k + 1) % len(lon)]:g}): split it at 180 deg into two polygons")
    return tuple(pts)


def local_xy_m(rings: Sequence[Ring], lat0_deg: float | None = None, lon0_deg: float | None = None
               ) -> list[np.ndarray]:
    """Each ring as an (n, 2) array of (x east, y north) metres on the equirectangular plane about
    (lat0, lon0) (default: the first ring's mean)."""
    first = np.asarray(rings[0], dtype=float)
    lat0 = float(np.mean(first[:, 0])) if lat0_deg is None else lat0_deg
    lon0 = float(np.mean(first[:, 1])) if lon0_deg is None else lon0_deg
    k = math.radians(1.0) * EARTH_RADIUS_M
    out = []
    for r in rings:
        a = np.asarray(r, dtype=float)
        out.append(np.stack([(a[:, 1] - lon0) * k * math.cos(math.radians(lat0)), (a[:, 0] - lat0) * k], axis=1))
    return out


def check_polygon(outer: Ring, holes: Sequence[Ring] = (), what: str = "") -> None:
    """Raise :class:`RingError` unless ``outer`` and each hole are simple rings of non-zero area,
    every hole lies strictly inside ``outer`` and no two rings touch (the exact test of
    :func:`gcs_planner.plan.rings_problem`, on the local plane)."""
    xys = local_xy_m([outer, *holes])
    problem = rings_problem([tuple(map(tuple, xy)) for xy in xys])
    if problem is not None:
        problem = problem[4:] if problem.startswith("the outer ring") else problem
        simple = "hole" in problem and "inside" in problem  # a hole outside, or inside another hole
        raise RingError(f"{what} {problem}".strip() + ("" if simple else ": a zone must be a simple polygon"))
    for k, xy in enumerate(xys):
        if abs(ring_area_m2(xy)) <= 1e-6:
            name = "outer ring" if k == 0 else f"hole {k - 1}"
            raise RingError(f"{what} {name} has zero area (its vertices are on one line)".strip())


def oriented(outer: Ring, holes: Sequence[Ring] = ()) -> tuple[Ring, tuple[Ring, ...]]:
    """The outer ring counter-clockwise and every hole clockwise (x east, y north)."""
    xys = local_xy_m([outer, *holes])
    out = outer if ring_area_m2(xys[0]) > 0 else tuple(reversed(outer))
    hs = tuple(h if ring_area_m2(xy) < 0 else tuple(reversed(h)) for h, xy in zip(holes, xys[1:]))
    return out, hs
