"""numba twins of :mod:`gcs_planner.model.polygons` for the fused kernels (cost, repair, DWA).

Compiled **without** fastmath, on purpose, and said so explicitly (``fastmath=False``): numba
lets a callee without the option inherit the flags of the first (fastmath) kernel that compiles
it, and then its FMA-contracted distances differ from numpy's in the last bit.  The even-odd test, the distance to the edges and the
breakpoints of a segment are the same formulas in the same order as the numpy reference, so both
give the same booleans bit for bit, also for points on edges and vertices; a fastmath caller that
inlined them could contract or reorder and flip a point lying on an edge.  The kernels call them
(not inlined) once per (segment, zone) whose boxes overlap.

Arguments are the flat arrays of a :class:`~gcs_planner.model.polygons.PolygonSet`: ``edges``
(E, 6), zone k's edges ``edges[start[k]:start[k + 1]]``.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
from numba import njit

from gcs_planner.model.costs import HEIGHT_PENALTY, THREAT_MIN_DIST_FRAC, THREAT_SCALE
from gcs_planner.optimize.numba_cache import configure as _configure_numba_cache

_configure_numba_cache()

#: a digest of this module's source: the cache folder of the kernels that call these helpers
SOURCE_STAMP = hashlib.sha1(Path(__file__).read_bytes()).hexdigest()[:12]


def salt_cache_dir() -> str:
    """Point numba's cache at a sub-folder named after this module's source, for the kernels the
    calling module decorates next; returns the folder it was (for :func:`restore_cache_dir` after
    them).  numba keys a cached kernel on its own source file only: a kernel of another module
    calling these helpers would keep running their old code after they changed (seen: the fused
    cost kernel kept an earlier ``zone_threat``).  With the folder salted, a change here gives
    those kernels a fresh cache."""
    from numba.core import config

    base = str(config.CACHE_DIR)
    config.CACHE_DIR = str(Path(base) / f"polygons-{SOURCE_STAMP}")
    return base


def restore_cache_dir(base: str) -> None:
    """Undo :func:`salt_cache_dir` (the next module's kernels cache in the usual folder)."""
    from numba.core import config

    config.CACHE_DIR = base


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def odd_crossings(edges, e0, e1, x, y):  # pragma: no cover - compiled
    """The even-odd ray test alone: an odd number of the edges edges[e0:e1] cross the ray east of
    (x, y) (the edge's precomputed slope: no division)."""
    odd = False
    for k in range(e0, e1):
        ay = edges[k, 1]
        by = edges[k, 3]
        if (ay <= y) != (by <= y):
            if x < edges[k, 0] + (y - ay) * edges[k, 4]:
                odd = not odd
    return odd


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def boundary_d2(edges, e0, e1, x, y):  # pragma: no cover - compiled
    """Squared distance [m^2] from (x, y) to the nearest of the edges edges[e0:e1]."""
    best = np.inf
    for k in range(e0, e1):
        ax = edges[k, 0]
        ay = edges[k, 1]
        ex = edges[k, 2] - ax
        ey = edges[k, 3] - ay
        t = ((x - ax) * ex + (y - ay) * ey) * edges[k, 5]
        t = min(max(t, 0.0), 1.0)
        dx = x - (ax + t * ex)
        dy = y - (ay + t * ey)
        d2 = dx * dx + dy * dy
        if d2 < best:
            best = d2
    return best


@njit(cache=True, fastmath=False, error_model="numpy")
def point_in(edges, e0, e1, x, y):  # pragma: no cover - compiled
    """(strictly inside the rings edges[e0:e1], distance to their boundary [m]) of point (x, y)."""
    d2 = boundary_d2(edges, e0, e1, x, y)
    return odd_crossings(edges, e0, e1, x, y) and d2 > 0.0, math.sqrt(d2)


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def inside_depth(edges, e0, e1, x, y):  # pragma: no cover - compiled
    """The distance [m] from (x, y) to the boundary when strictly inside, else -1 (the distance
    computed only for inside points: ``point_in``'s values, cheaper for the many outside ones)."""
    if not odd_crossings(edges, e0, e1, x, y):
        return -1.0
    d2 = boundary_d2(edges, e0, e1, x, y)
    return math.sqrt(d2) if d2 > 0.0 else -1.0


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def breakpoints(edges, e0, e1, ax, ay, sx, sy, buf):  # pragma: no cover - compiled
    """Sorted parameters in [0, 1] of segment (ax, ay) + t (sx, sy) where it meets an edge of
    edges[e0:e1] (a collinear edge: its two ends), with 0 and 1, into ``buf``.  Returns (how many,
    proper: every meeting a strict crossing of both (no vertex, no touch, no collinear edge), the
    values strictly increasing and none at 1/2, the even-odd test of the segment's midpoint).
    When proper, the sub-intervals alternate inside / outside from the one holding 1/2
    (:func:`sub_odd`).  An edge whose y range is apart from the segment's is skipped (it meets
    neither the segment nor the midpoint's ray)."""
    buf[0] = 0.0
    buf[1] = 1.0
    n = 2
    proper = True
    mid_odd = False
    s2 = sx * sx + sy * sy
    ylo = min(ay, ay + sy)
    yhi = max(ay, ay + sy)
    pxm = ax + 0.5 * sx
    pym = ay + 0.5 * sy
    for k in range(e0, e1):
        qy0 = edges[k, 1]
        qy1 = edges[k, 3]
        if max(qy0, qy1) < ylo or min(qy0, qy1) > yhi:
            continue
        qx0 = edges[k, 0]
        if (qy0 <= pym) != (qy1 <= pym):
            if pxm < qx0 + (pym - qy0) * edges[k, 4]:
                mid_odd = not mid_odd
        if s2 > 0:
            wx = edges[k, 2] - qx0
            wy = qy1 - qy0
            qpx = qx0 - ax
            qpy = qy0 - ay
            den = sx * wy - sy * wx
            num_u = qpx * sy - qpy * sx
            if den != 0:
                num_t = qpx * wy - qpy * wx
                # t = num_t / den and u = num_u / den in [0, 1], tested without dividing
                if den > 0:
                    hit = num_t >= 0 and num_t <= den and num_u >= 0 and num_u <= den
                    strict = num_t > 0 and num_t < den and num_u > 0 and num_u < den
                else:
                    hit = num_t <= 0 and num_t >= den and num_u <= 0 and num_u >= den
                    strict = num_t < 0 and num_t > den and num_u < 0 and num_u > den
                if hit:
                    buf[n] = num_t / den
                    n += 1
                    if not strict:
                        proper = False
            elif num_u == 0:
                proper = False
                tc0 = (qpx * sx + qpy * sy) / s2
                tc1 = ((qpx + wx) * sx + (qpy + wy) * sy) / s2
                if tc0 >= 0 and tc0 <= 1:
                    buf[n] = tc0
                    n += 1
                if tc1 >= 0 and tc1 <= 1:
                    buf[n] = tc1
                    n += 1
    if n > 2:
        for i in range(1, n):  # insertion sort: a handful of values
            v = buf[i]
            j = i - 1
            while j >= 0 and buf[j] > v:
                buf[j + 1] = buf[j]
                j -= 1
            buf[j + 1] = v
        for i in range(1, n):
            if not buf[i] > buf[i - 1] or buf[i] == 0.5:
                proper = False
    return n, proper, mid_odd


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def half_index(buf, n):  # pragma: no cover - compiled
    """The sub-interval holding t = 1/2 (for a proper set of breakpoints: 1/2 is none of them)."""
    ih = -1
    for j in range(n):
        if buf[j] < 0.5:
            ih += 1
    return ih


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def sub_odd(edges, e0, e1, ax, ay, sx, sy, buf, i, proper, mid_odd, ih):  # pragma: no cover - compiled
    """The even-odd test of sub-interval i's midpoint: by alternation from the one holding 1/2
    when the breakpoints are proper, else its own test."""
    if proper:
        return mid_odd != (((i - ih) & 1) == 1)
    tm = 0.5 * (buf[i] + buf[i + 1])
    return odd_crossings(edges, e0, e1, ax + tm * sx, ay + tm * sy)


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def near(box, k, floor, ceiling, ax, ay, az, sx, sy, sz):  # pragma: no cover - compiled
    """Segment a + t s may touch prism k: boxes meet and heights meet (floor, ceiling); where not,
    nothing of it is inside (``polygons._prefilter``)."""
    ex = ax + sx
    ey = ay + sy
    ez = az + sz
    return not (max(ax, ex) < box[k, 0] or min(ax, ex) > box[k, 1] or max(ay, ey) < box[k, 2]
                or min(ay, ey) > box[k, 3] or max(az, ez) <= floor or min(az, ez) >= ceiling)


@njit(cache=True, fastmath=False, error_model="numpy")
def zone_threat(edges, e0, e1, floor, ceiling, R, ax, ay, az, sx, sy, sz, buf):  # pragma: no cover
    """Threat points and crossing of one segment against the prism of edges[e0:e1]: (sum of
    ``THREAT_SCALE R / max(R - depth, THREAT_MIN_DIST_FRAC R)`` over the five samples 0, 1/4, ..,
    1 and the midpoint of every inside sub-interval that lie strictly inside, crossed).  The
    caller skips the pairs whose boxes are apart (:meth:`PolygonSet.loose`: nothing of them is
    inside); two arrays only, so the call from the fused kernel stays cheap.

    A sample's inside status is its sub-interval's (the midpoint's even-odd test), its own test
    only when it lies on a breakpoint; its depth is its own distance to the boundary (> 0).  One
    pass over the zone's edges finds the breakpoints and the midpoint of the whole segment's
    test, which is all a segment meeting no edge needs.  ``buf`` holds 2 (2 E + 2) values (the
    breakpoints, then the sub-intervals' depths).  The reference is
    ``polygons.polygon_threat_terms``, the same formulas in the same order."""
    rmin = THREAT_MIN_DIST_FRAC * R
    n, proper, mid_odd = breakpoints(edges, e0, e1, ax, ay, sx, sy, buf)
    pxm = ax + 0.5 * sx
    pym = ay + 0.5 * sy
    g = 0.0
    crossed = False
    if n == 2:  # the segment meets no edge: all of it inside or all outside, as its midpoint
        if not mid_odd:
            return 0.0, False
        d2m = boundary_d2(edges, e0, e1, pxm, pym)  # the midpoint is the sample at 1/2
        if not d2m > 0.0:
            return 0.0, False
        if min(az, az + sz) < ceiling and max(az, az + sz) > floor:
            crossed = True
        for q in range(5):
            f = q * 0.25
            pz = az + f * sz
            if pz > floor and pz < ceiling:
                d2 = d2m if q == 2 else boundary_d2(edges, e0, e1, ax + f * sx, ay + f * sy)
                if d2 > 0.0:
                    g += THREAT_SCALE * R / max(R - math.sqrt(d2), rmin)
        zm = az + 0.5 * sz
        if zm > floor and zm < ceiling:
            g += THREAT_SCALE * R / max(R - math.sqrt(d2m), rmin)
        return g, crossed
    ih = half_index(buf, n) if proper else 0
    off = buf.shape[0] // 2
    for i in range(n - 1):
        t0 = buf[i]
        t1 = buf[i + 1]
        buf[off + i] = -1.0
        if t1 > t0 and sub_odd(edges, e0, e1, ax, ay, sx, sy, buf, i, proper, mid_odd, ih):
            tm = 0.5 * (t0 + t1)
            d2 = boundary_d2(edges, e0, e1, ax + tm * sx, ay + tm * sy)
            d = math.sqrt(d2) if d2 > 0.0 else -1.0
            buf[off + i] = d
            if d >= 0.0:
                z0 = az + t0 * sz
                z1 = az + t1 * sz
                if min(z0, z1) < ceiling and max(z0, z1) > floor:
                    crossed = True
                zm = az + tm * sz
                if zm > floor and zm < ceiling:
                    g += THREAT_SCALE * R / max(R - d, rmin)
    i = 0  # merge walk: the samples (ascending) against the sorted breakpoints
    for q in range(5):
        f = q * 0.25
        if q < 4:
            while i + 1 < n and buf[i + 1] <= f:
                i += 1  # buf[i] <= f < buf[i + 1]
        else:
            while i + 1 < n and buf[i + 1] < f:
                i += 1  # buf[i] < 1 <= buf[i + 1]
        pz = az + f * sz
        if not (pz > floor and pz < ceiling):
            continue
        same = 0  # breakpoints equal to f (the artificial 0 and 1 included)
        for j in range(n):
            if buf[j] == f:
                same += 1
        if same > (1 if (q == 0 or q == 4) else 0):  # on a breakpoint: its own test
            d = inside_depth(edges, e0, e1, ax + f * sx, ay + f * sy)
        elif buf[off + i] >= 0.0:
            d2 = boundary_d2(edges, e0, e1, ax + f * sx, ay + f * sy)
            d = math.sqrt(d2) if d2 > 0.0 else -1.0
        else:
            d = -1.0
        if d >= 0.0:
            g += THREAT_SCALE * R / max(R - d, rmin)
    return g, crossed


@njit(cache=True, fastmath=False, error_model="numpy")
def segment_hits_zone(edges, start, box, k, floor, ceiling, ax, ay, az, sx, sy, sz, buf):  # pragma: no cover
    """The exact crossing test alone (``zone_threat``'s second value without the threat)."""
    if not near(box, k, floor, ceiling, ax, ay, az, sx, sy, sz):
        return False
    e0 = start[k]
    e1 = start[k + 1]
    n, proper, mid_odd = breakpoints(edges, e0, e1, ax, ay, sx, sy, buf)
    ih = half_index(buf, n) if proper else 0
    for i in range(n - 1):
        t0 = buf[i]
        t1 = buf[i + 1]
        if t1 > t0 and sub_odd(edges, e0, e1, ax, ay, sx, sy, buf, i, proper, mid_odd, ih):
            z0 = az + t0 * sz
            z1 = az + t1 * sz
            if min(z0, z1) < ceiling and max(z0, z1) > floor:
                tm = 0.5 * (t0 + t1)
                if boundary_d2(edges, e0, e1, ax + tm * sx, ay + tm * sy) > 0.0:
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
    n, proper, mid_odd = breakpoints(edges, 0, e1, ax, ay, sx, sy, buf)
    ih = half_index(buf, n) if proper else 0
    for i in range(n - 1):
        t0 = buf[i]
        t1 = buf[i + 1]
        if t1 > t0 and not sub_odd(edges, 0, e1, ax, ay, sx, sy, buf, i, proper, mid_odd, ih):
            tm = 0.5 * (t0 + t1)
            if boundary_d2(edges, 0, e1, ax + tm * sx, ay + tm * sy) > 0.0:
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
    if odd_crossings(edges, e0, e1, ax, ay):
        return True  # inside (or on the boundary: within the margin anyway)
    m2 = margin * margin
    lo_x = min(ax, bx) - margin
    hi_x = max(ax, bx) + margin
    lo_y = min(ay, by) - margin
    hi_y = max(ay, by) + margin
    for k in range(e0, e1):
        cx = edges[k, 0]
        cy = edges[k, 1]
        dx = edges[k, 2]
        dy = edges[k, 3]
        if max(cx, dx) < lo_x or min(cx, dx) > hi_x or max(cy, dy) < lo_y or min(cy, dy) > hi_y:
            continue  # the edge's box is more than the margin away from the segment's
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
    """A breakpoint buffer large enough for the zones of every PolygonSet given: 2 (2 Emax + 2)
    values."""
    emax = max([s.max_edges for s in sets] + [0])
    return np.empty(2 * (2 * emax + 2))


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
