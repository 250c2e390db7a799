"""Polygon rings in geographic coordinates: cleaning, the checks every zone reader applies, and the
planar geometry those checks need (pure numpy, no I/O).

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

__all__ = ["LatLon", "Ring", "RingError", "check_polygon", "clean_ring", "local_xy_m", "oriented",
           "point_in_ring", "signed_area"]

LatLon = tuple[float, float]
Ring = tuple[LatLon, ...]

EARTH_RADIUS_M = 6_371_008.8  # mean Earth radius [m], for the local checking plane only
MAX_VERTICES = 20_000  # per ring: the checks are O(n^2) in blocks; fences hold far fewer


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


def signed_area(xy: np.ndarray) -> float:
    """Shoelace area of an (n, 2) ring: > 0 counter-clockwise (x east, y north)."""
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def point_in_ring(px: np.ndarray, py: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Even-odd inside test of points (any shape) against an (n, 2) ring; boundary points may go
    either way."""
    px = np.asarray(px, dtype=float)
    py = np.asarray(py, dtype=float)
    x1, y1 = xy[:, 0], xy[:, 1]
    x2, y2 = np.roll(x1, -1), np.roll(y1, -1)
    p = px[..., None]
    q = py[..., None]
    straddle = (y1 > q) != (y2 > q)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = x1 + (q - y1) * (x2 - x1) / (y2 - y1)
    return (np.count_nonzero(straddle & (p < xi), axis=-1) % 2) == 1


def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def _on_segment(ax, ay, bx, by, cx, cy):
    """c within the bounding box of segment ab (given that it is collinear with it)."""
    return ((np.minimum(ax, bx) <= cx) & (cx <= np.maximum(ax, bx))
            & (np.minimum(ay, by) <= cy) & (cy <= np.maximum(ay, by)))


def _crossing_pairs(a: np.ndarray, b: np.ndarray, eps: float, *, same: bool) -> tuple[int, int] | None:
    """First (i, j) with edge i of ring ``a`` meeting edge j of ring ``b`` (closed segments); with
    ``same`` (a is b) adjacent edges meet at their shared vertex and only count when they double
    back.  Blocks of rows keep the memory at O(block x n)."""
    a0, a1 = a, np.roll(a, -1, axis=0)
    b0, b1 = b, np.roll(b, -1, axis=0)
    n, m = len(a), len(b)
    block = max(1, 4_000_000 // max(m, 1))
    for s in range(0, n, block):
        i = np.arange(s, min(n, s + block))[:, None]
        j = np.arange(m)[None, :]
        p0x, p0y, p1x, p1y = a0[i, 0], a0[i, 1], a1[i, 0], a1[i, 1]
        q0x, q0y, q1x, q1y = b0[j, 0], b0[j, 1], b1[j, 0], b1[j, 1]
        o1 = _orient(p0x, p0y, p1x, p1y, q0x, q0y)
        o2 = _orient(p0x, p0y, p1x, p1y, q1x, q1y)
        o3 = _orient(q0x, q0y, q1x, q1y, p0x, p0y)
        o4 = _orient(q0x, q0y, q1x, q1y, p1x, p1y)
        z1, z2, z3, z4 = (np.abs(o) <= eps for o in (o1, o2, o3, o4))
        s1, s2, s3, s4 = (np.sign(np.where(np.abs(o) <= eps, 0.0, o)) for o in (o1, o2, o3, o4))
        hit = (s1 * s2 < 0) & (s3 * s4 < 0)
        hit |= z1 & _on_segment(p0x, p0y, p1x, p1y, q0x, q0y)
        hit |= z2 & _on_segment(p0x, p0y, p1x, p1y, q1x, q1y)
        hit |= z3 & _on_segment(q0x, q0y, q1x, q1y, p0x, p0y)
        hit |= z4 & _on_segment(q0x, q0y, q1x, q1y, p1x, p1y)
        if same:
            hit &= j > i  # each pair once, no edge with itself
            nxt = (j == i + 1) | ((i == 0) & (j == n - 1))
            # adjacent edges share a vertex: a crossing only if they are collinear and double back
            dx1, dy1 = p1x - p0x, p1y - p0y
            dx2, dy2 = q1x - q0x, q1y - q0y
            back = (np.abs(dx1 * dy2 - dy1 * dx2) <= eps) & (dx1 * dx2 + dy1 * dy2 < 0)
            hit = np.where(nxt, back & (j > i), hit)
        ii, jj = np.nonzero(hit)
        if ii.size:
            return int(ii[0] + s), int(jj[0])
    return None


def _eps(*xy: np.ndarray) -> float:
    scale = max(float(np.max(np.abs(np.concatenate(xy)))), 1.0)
    return 1e-9 * scale * scale


def check_polygon(outer: Ring, holes: Sequence[Ring] = (), what: str = "") -> None:
    """Raise :class:`RingError` unless ``outer`` and each hole are simple rings of non-zero area,
    every hole lies strictly inside ``outer`` and no two holes overlap or touch."""
    rings = [outer, *holes]
    xys = local_xy_m(rings)
    eps = _eps(*xys)
    names = [f"{what} outer ring".strip()] + [f"{what} hole {k}".strip() for k in range(len(holes))]
    for name, xy in zip(names, xys):
        hit = _crossing_pairs(xy, xy, eps, same=True)
        if hit is not None:
            i, j = hit
            raise RingError(f"{name} intersects itself (edge {i} meets edge {j}): a zone must be a simple polygon")
        if abs(signed_area(xy)) <= eps:
            raise RingError(f"{name} has zero area (its vertices are on one line)")
    out_xy = xys[0]
    for k, hole in enumerate(xys[1:]):
        if _crossing_pairs(hole, out_xy, eps, same=False) is not None or not point_in_ring(
                hole[:, 0], hole[:, 1], out_xy).all():
            raise RingError(f"{names[k + 1]} is not strictly inside the outer ring")
        for m in range(k):
            other = xys[1 + m]
            if (_crossing_pairs(hole, other, eps, same=False) is not None
                    or point_in_ring(hole[:1, 0], hole[:1, 1], other).any()
                    or point_in_ring(other[:1, 0], other[:1, 1], hole).any()):
                raise RingError(f"{names[k + 1]} overlaps {names[m + 1]}")


def oriented(outer: Ring, holes: Sequence[Ring] = ()) -> tuple[Ring, tuple[Ring, ...]]:
    """The outer ring counter-clockwise and every hole clockwise (x east, y north)."""
    xys = local_xy_m([outer, *holes])
    out = outer if signed_area(xys[0]) > 0 else tuple(reversed(outer))
    hs = tuple(h if signed_area(xy) < 0 else tuple(reversed(h)) for h, xy in zip(holes, xys[1:]))
    return out, hs
