"""numba twins of :mod:`gcs_planner.model.polygons` for the fused kernels (cost, repair, DWA).

Compiled **without** fastmath, on purpose, and said so explicitly (``fastmath=False``): numba
lets a callee without the option inherit the flags of the first (fastmath) kernel that compiles
it, and then its FMA-contracted distances differ from numpy's in the last bit.  The even-odd test, the distance to the edges and the
breakpoints of a segment are the same formulas in the same order as the numpy reference, so both
give the same booleans bit for bit, also for points on edges and vertices; a fastmath caller that
inlined them could contract or reorder and flip a point lying on an edge.  The kernels call them
(not inlined) once per (segment, zone) whose boxes overlap.

Arguments are the flat arrays of a :class:`~gcs_planner.model.polygons.PolygonSet`: ``edges``
(E, 4), zone k's edges ``edges[start[k]:start[k + 1]]``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gcs_planner.model.costs import HEIGHT_PENALTY, THREAT_MIN_DIST_FRAC, THREAT_SCALE
from gcs_planner.optimize.numba_cache import configure as _configure_numba_cache

_configure_numba_cache()


@njit(cache=True, fastmath=False, error_model="numpy")
def point_in(edges, e0, e1, x, y):  # pragma: no cover - compiled
    """(strictly inside the rings edges[e0:e1], distance to their boundary [m]) of point (x, y)."""
    odd = False
    best = np.inf
    for k in range(e0, e1):
        ax = edges[k, 0]
        ay = edges[k, 1]
        bx = edges[k, 2]
        by = edges[k, 3]
        if ((ay <= y) != (by <= y)) and (x < ax + (y - ay) * (bx - ax) / (by - ay)):
            odd = not odd
        ex = bx - ax
        ey = by - ay
        t = ((x - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey)
        t = min(max(t, 0.0), 1.0)
        dx = x - (ax + t * ex)
        dy = y - (ay + t * ey)
        d2 = dx * dx + dy * dy
        if d2 < best:
            best = d2
    return odd and best > 0.0, math.sqrt(best)


@njit(cache=True, fastmath=False, error_model="numpy")
def breakpoints(edges, e0, e1, ax, ay, sx, sy, buf):  # pragma: no cover - compiled
    """Sorted parameters in [0, 1] of segment (ax, ay) + t (sx, sy) where it meets an edge of
    edges[e0:e1] (a collinear edge: its two ends), with 0 and 1, into ``buf``; returns how many."""
    buf[0] = 0.0
    buf[1] = 1.0
    n = 2
    s2 = sx * sx + sy * sy
    if s2 > 0:
        for k in range(e0, e1):
            qx0 = edges[k, 0]
            qy0 = edges[k, 1]
            wx = edges[k, 2] - qx0
            wy = edges[k, 3] - qy0
            qpx = qx0 - ax
            qpy = qy0 - ay
            den = sx * wy - sy * wx
            num_u = qpx * sy - qpy * sx
            if den != 0:
                t = (qpx * wy - qpy * wx) / den
                u = num_u / den
                if t >= 0 and t <= 1 and u >= 0 and u <= 1:
                    buf[n] = t
                    n += 1
            elif num_u == 0:
                tc0 = (qpx * sx + qpy * sy) / s2
                tc1 = ((qpx + wx) * sx + (qpy + wy) * sy) / s2
                if tc0 >= 0 and tc0 <= 1:
                    buf[n] = tc0
                    n += 1
                if tc1 >= 0 and tc1 <= 1:
                    buf[n] = tc1
                    n += 1
    for i in range(1, n):  # insertion sort: a handful of values
        v = buf[i]
        j = i - 1
        while j >= 0 and buf[j] > v:
            buf[j + 1] = buf[j]
            j -= 1
        buf[j + 1] = v
    return n


@njit(cache=True, fastmath=False, error_model="numpy")
def near(box, k, floor, ceiling, ax, ay, az, sx, sy, sz):  # pragma: no cover - compiled
    """Segment a + t s may touch prism k: boxes meet and heights meet (floor, ceiling); where not,
    nothing of it is inside (``polygons._prefilter``)."""
    ex = ax + sx
    ey = ay + sy
    ez = az + sz
    return not (max(ax, ex) < box[k, 0] or min(ax, ex) > box[k, 1] or max(ay, ey) < box[k, 2]
                or min(ay, ey) > box[k, 3] or max(az, ez) <= floor or min(az, ez) >= ceiling)


@njit(cache=True, fastmath=False, error_model="numpy")
def zone_threat(edges, start, box, k, floor, ceiling, R, ax, ay, az, sx, sy, sz, buf):  # pragma: no cover
    """Threat points and crossing of one segment against prism k: (sum of
    ``THREAT_SCALE R / max(R - depth, THREAT_MIN_DIST_FRAC R)`` over the five samples 0, 1/4, ..,
    1 and the midpoint of every inside sub-interval that lie strictly inside, crossed);
    (0, False) at once when :func:`near` says no."""
    if not near(box, k, floor, ceiling, ax, ay, az, sx, sy, sz):
        return 0.0, False
    e0 = start[k]
    e1 = start[k + 1]
    g = 0.0
    rmin = THREAT_MIN_DIST_FRAC * R
    for q in range(5):
        f = q * 0.25
        pz = az + f * sz
        if pz > floor and pz < ceiling:
            inside, d = point_in(edges, e0, e1, ax + f * sx, ay + f * sy)
            if inside:
                g += THREAT_SCALE * R / max(R - d, rmin)
    crossed = False
    n = breakpoints(edges, e0, e1, ax, ay, sx, sy, buf)
    for i in range(n - 1):
        t0 = buf[i]
        t1 = buf[i + 1]
        if t1 > t0:
            tm = 0.5 * (t0 + t1)
            inside, d = point_in(edges, e0, e1, ax + tm * sx, ay + tm * sy)
            if inside:
                z0 = az + t0 * sz
                z1 = az + t1 * sz
                if min(z0, z1) < ceiling and max(z0, z1) > floor:
                    crossed = True
                zm = az + tm * sz
                if zm > floor and zm < ceiling:
                    g += THREAT_SCALE * R / max(R - d, rmin)
    return g, crossed


@njit(cache=True, fastmath=False, error_model="numpy")
def segment_hits_zone(edges, start, box, k, floor, ceiling, ax, ay, az, sx, sy, sz, buf):  # pragma: no cover
    """The exact crossing test alone (``zone_threat``'s second value without the threat)."""
    if not near(box, k, floor, ceiling, ax, ay, az, sx, sy, sz):
        return False
    e0 = start[k]
    e1 = start[k + 1]
    n = breakpoints(edges, e0, e1, ax, ay, sx, sy, buf)
    for i in range(n - 1):
        t0 = buf[i]
        t1 = buf[i + 1]
        if t1 > t0:
            tm = 0.5 * (t0 + t1)
            inside, d = point_in(edges, e0, e1, ax + tm * sx, ay + tm * sy)
            if inside:
                z0 = az + t0 * sz
                z1 = az + t1 * sz
                if min(z0, z1) < ceiling and max(z0, z1) > floor:
                    return True
    return False


@njit(cache=True, fastmath=False, error_model="numpy")
def area_node(edges, e1, x, y, cell):  # pragma: no cover - compiled
    """Band penalty of one point against the operating area edges[0:e1]:
    ``HEIGHT_PENALTY (1 + outside / cell)`` when it is outside (0 inside or on the boundary)."""
    inside, d = point_in(edges, 0, e1, x, y)
    if inside or d == 0.0:
        return 0.0
    return HEIGHT_PENALTY * (1.0 + d / cell)


@njit(cache=True, fastmath=False, error_model="numpy")
def leaves_area(edges, e1, ax, ay, sx, sy, buf):  # pragma: no cover - compiled
    """Segment a + t s leaves the area edges[0:e1]: some sub-interval's midpoint strictly outside
    (running along the boundary stays in)."""
    n = breakpoints(edges, 0, e1, ax, ay, sx, sy, buf)
    for i in range(n - 1):
        t0 = buf[i]
        t1 = buf[i + 1]
        if t1 > t0:
            tm = 0.5 * (t0 + t1)
            inside, d = point_in(edges, 0, e1, ax + tm * sx, ay + tm * sy)
            if not inside and d > 0.0:
                return True
    return False


@njit(cache=True, fastmath=False, error_model="numpy")
def area_segment(edges, e1, ax, ay, sx, sy, cell, buf):  # pragma: no cover - compiled
    """(band penalty of the seven inner samples 1/8 .. 7/8 outside the area, whether the segment
    leaves it)."""
    pen = 0.0
    for q in range(7):
        f = (q + 1) * 0.125
        pen += area_node(edges, e1, ax + f * sx, ay + f * sy, cell)
    return pen, leaves_area(edges, e1, ax, ay, sx, sy, buf)


@njit(cache=True, fastmath=False, error_model="numpy")
def _seg_point_d2(ax, ay, bx, by, x, y):  # pragma: no cover - compiled
    ex = bx - ax
    ey = by - ay
    l2 = ex * ex + ey * ey
    t = ((x - ax) * ex + (y - ay) * ey) / l2 if l2 > 0 else 0.0
    t = min(max(t, 0.0), 1.0)
    dx = x - (ax + t * ex)
    dy = y - (ay + t * ey)
    return dx * dx + dy * dy


@njit(cache=True, fastmath=False, error_model="numpy")
def near_zone_2d(edges, e0, e1, ax, ay, bx, by, margin):  # pragma: no cover - compiled
    """The horizontal segment a-b comes within ``margin`` [m] of zone edges[e0:e1]'s interior: it
    starts strictly inside, or passes within ``margin`` of the boundary (meets it: distance 0).
    A segment inside a hole and ``margin`` from its wall is clear."""
    inside, _ = point_in(edges, e0, e1, ax, ay)
    if inside:
        return True
    m2 = margin * margin
    for k in range(e0, e1):
        cx = edges[k, 0]
        cy = edges[k, 1]
        dx = edges[k, 2]
        dy = edges[k, 3]
        o1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        o2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
        o3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
        o4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
        if ((o1 > 0) != (o2 > 0)) and ((o3 > 0) != (o4 > 0)) and o1 != 0 and o2 != 0 and o3 != 0 and o4 != 0:
            return True  # proper crossing
        d2 = min(min(_seg_point_d2(ax, ay, bx, by, cx, cy), _seg_point_d2(ax, ay, bx, by, dx, dy)),
                 min(_seg_point_d2(cx, cy, dx, dy, ax, ay), _seg_point_d2(cx, cy, dx, dy, bx, by)))
        if d2 < m2:
            return True
    return False


def scratch(*sets) -> np.ndarray:
    """A breakpoint buffer large enough for the zones of every PolygonSet given."""
    emax = max([s.max_edges for s in sets] + [0])
    return np.empty(2 * emax + 2)


@njit(cache=True, fastmath=False, error_model="numpy")
def signed_distance_kernel(pts, edges, start):  # pragma: no cover - compiled
    """(n, 2) points -> (n, P) signed distance to each zone (negative strictly inside): the
    numba twin of ``polygons.signed_distance_m`` (tests keep them equal)."""
    P = start.shape[0] - 1
    out = np.empty((pts.shape[0], P))
    for i in range(pts.shape[0]):
        for k in range(P):
            inside, d = point_in(edges, start[k], start[k + 1], pts[i, 0], pts[i, 1])
            out[i, k] = -d if inside else d
    return out


@njit(cache=True, fastmath=False, error_model="numpy")
def segment_hits_kernel(a, b, edges, start, box, floor, ceiling, buf):  # pragma: no cover - compiled
    """(n, 3), (n, 3) -> (n, P) exact crossings: the numba twin of ``polygons.segment_polygon_hits``."""
    P = start.shape[0] - 1
    out = np.zeros((a.shape[0], P), dtype=np.bool_)
    for i in range(a.shape[0]):
        for k in range(P):
            out[i, k] = segment_hits_zone(edges, start, box, k, floor[k], ceiling[k], a[i, 0], a[i, 1],
                                          a[i, 2], b[i, 0] - a[i, 0], b[i, 1] - a[i, 1], b[i, 2] - a[i, 2], buf)
    return out
