"""Fused numba kernel for the raw cost terms (same values as ``costs.raw_terms_numpy`` to 1e-9).

One pass per agent over UAVs, segments and zones without numpy temporaries.  Serial on purpose:
on this shared 2-core machine ``parallel=True`` (OpenMP layer) was 1.5x faster when idle but 5-10x
slower as soon as another process held a core (threads spin at the barriers), see
``docs/performance.md``.  Compiled lazily on first use and cached on disk
(``cache=True``), so only the very first run on a machine pays the compile time.
"""

from __future__ import annotations

import math

import numpy as np

from gcs_planner.model.costs import CROSSING_PENALTY, HEIGHT_PENALTY, THREAT_MIN_DIST_FRAC, THREAT_SCALE, CostModel
from gcs_planner.optimize.aot import njit  # numba.njit made lazy; ``aot=``: in the ahead-of-time module


@njit(cache=True, inline="always", error_model="numpy", fastmath=True)
def _bilinear(v, x0, y0, dx, dy, x, y):
    ny, nx = v.shape
    fx = min(max((x - x0) / dx, 0.0), nx - 1.0)
    fy = min(max((y - y0) / dy, 0.0), ny - 1.0)
    i = min(int(fx), nx - 2)
    j = min(int(fy), ny - 2)
    tx = fx - i
    ty = fy - j
    return (v[j, i] * (1 - tx) * (1 - ty) + v[j, i + 1] * tx * (1 - ty)
            + v[j + 1, i] * (1 - tx) * ty + v[j + 1, i + 1] * tx * ty)


@njit(cache=True, inline="always", error_model="numpy", fastmath=True)
def _violation(v, x0, y0, dx, dy, bx0, bx1, by0, by1, zmax, clr, x, y, z):
    h = z - _bilinear(v, x0, y0, dx, dy, x, y) - clr
    viol = (max(0.0, -h) + max(0.0, z - zmax) + max(0.0, bx0 - x) + max(0.0, x - bx1)
            + max(0.0, by0 - y) + max(0.0, y - by1))
    return h, viol


@njit(cache=True, inline="always", error_model="numpy", fastmath=True)
def _pair_segment_cost(wp, m, j, s, delta, delta2, Q):
    """Q (1 + (delta - d) / delta) if UAVs m and j come closer than delta [m] during segment s
    (closed-form minimum of the relative motion between the timed nodes), else 0."""
    r0x = wp[m, s, 0] - wp[j, s, 0]
    r0y = wp[m, s, 1] - wp[j, s, 1]
    r0z = wp[m, s, 2] - wp[j, s, 2]
    drx = wp[m, s + 1, 0] - wp[j, s + 1, 0] - r0x
    dry = wp[m, s + 1, 1] - wp[j, s + 1, 1] - r0y
    drz = wp[m, s + 1, 2] - wp[j, s + 1, 2] - r0z
    dd = drx * drx + dry * dry + drz * drz
    u = -(r0x * drx + r0y * dry + r0z * drz) / dd if dd > 0 else 0.0
    u = min(max(u, 0.0), 1.0)
    cx = r0x + u * drx
    cy = r0y + u * dry
    cz = r0z + u * drz
    dm2 = cx * cx + cy * cy + cz * cz
    if dm2 < delta2:
        return Q * (1.0 + (delta - math.sqrt(dm2)) / delta)
    return 0.0


# --------------------------------------------------------------------------- polygon zones
#
# The numba twins of :mod:`gcs_planner.model.polygons` (arguments: a PolygonSet's flat arrays;
# zone k's edges ``edges[start[k]:start[k + 1]]``, (E, 6)).  Compiled **without** fastmath, and
# said so explicitly (``fastmath=False``): numba lets a callee without the option inherit the
# flags of the first (fastmath) kernel that compiles it, and then its FMA-contracted distances
# differ from numpy's in the last bit (seen: 29 of 348 test points).  The even-odd test, the
# distance to the edges and the breakpoints of a segment are the same formulas in the same order
# as the numpy reference, so the stand-alone kernels (``signed_distance_kernel``,
# ``segment_hits_kernel``) give numpy's booleans bit for bit, also for points on edges and
# vertices.  They live in this module because numba keys compiled code on the module's source
# (the JIT cache and the ahead-of-time build's key): a kernel calling helpers of another module
# would keep their old code after they change.


@njit(cache=True, inline="always", error_model="numpy")
def _closest_d2(cx, cy, ax, ay, sx, sy, s2):  # pragma: no cover - compiled
    """Squared horizontal distance [m^2] from (cx, cy) to the segment a + t s, t in [0, 1]
    (``s2 = |s|^2``); inlined with the caller's flags (the kernels' conservative filters)."""
    qx = cx - ax
    qy = cy - ay
    t = (qx * sx + qy * sy) / s2 if s2 > 0 else 0.0
    t = min(max(t, 0.0), 1.0)
    qx -= t * sx
    qy -= t * sy
    return qx * qx + qy * qy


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


@njit(cache=True, error_model="numpy", fastmath=True,
      aot="f8[:,::1](f8[:,::1], f8[:,::1], f8[:,::1], f8[:,::1], f8[:,::1], f8[::1], f8, f8[:,::1], f8[:,::1], "
          "f8, f8, f8, f8, f8[::1], f8, f8, "
          "f8[:,::1], i8[::1], f8[:,::1], f8[::1], f8[::1], f8[::1], f8[:,::1], f8[::1], f8[:,::1], f8[:,::1], "
          "f8[:,:,::1], i8[::1], i8[::1], "
          "f8, f8, f8, f8, f8, b1, i8[:,::1], f8[::1])")
def raw_terms_kernel(X, S, G, au, lu, step, t_s, nfz, grid, gx0, gy0, gdx, gdy, box, zmax, clr,
                     pe, pstart, pbox, pfloor, pceil, pdepth, ae, buf, ploose, pcirc, pframe, pc_start, pc_zone,
                     yaw_max, pitch_max, delta, cell, Q, prune, pairs, hi):  # pragma: no cover - compiled
    """(n, 6) raw terms.  With ``prune`` the coordination term of a row inside the bounds
    ``|X| <= hi`` (dim,) sums only the pair-segments ``pairs`` (T, 3) int64 (m, j, s)
    (``costs.pair_segment_candidates``: exact there); without it, or for a row outside the
    bounds, it loops over all pairs and segments.  ``pe .. pdepth`` the polygon zones and ``ae``
    the operating area's edges as flat arrays (``polygons.PolygonSet``; empty: none), ``buf`` a
    breakpoint buffer (:func:`scratch`), ``ploose`` (P, 6) each zone's box and height
    range grown by a rounding slack: a (segment, zone) pair outside it is skipped here without a
    call (the exact test, the same as numpy's, runs inside ``zone_threat``), and so are those
    farther from ``pcirc`` (P, 3)'s centre than its radius (``PolygonSet.circle``); ``pframe, pc_start,
    pc_zone`` the zones each segment can reach along its track and their lateral ranges
    (``polygons.track_candidates``): only those are looked at."""
    n = X.shape[0]
    M = S.shape[0]
    D = X.shape[1] // (2 * M)
    N = D + 2
    Z = nfz.shape[0]
    NP = pfloor.shape[0]
    ane = ae.shape[0]
    out = np.zeros((n, 6))
    bx0, bx1, by0, by1 = box[0], box[1], box[2], box[3]
    fr = (0.0, 0.25, 0.5, 0.75, 1.0)
    ny, nx = grid.shape
    nxm1 = nx - 1.0
    nym1 = ny - 1.0
    inv_dx = 1.0 / gdx
    inv_dy = 1.0 / gdy
    delta2 = delta * delta
    # slightly below the limits so that rounding never hides an excess the atan would see
    tan_yaw = math.tan(math.radians(yaw_max)) * (1.0 - 1e-12)
    tan_pitch = math.tan(math.radians(pitch_max)) * (1.0 - 1e-12)
    latn = np.zeros((M, N))  # lateral offset of every node [m] (0 at start and goal)
    for a in range(n):
        wp = np.empty((M, N, 3))
        length = 0.0
        threat = 0.0
        yaw_c = 0.0
        pit_c = 0.0
        hgt = 0.0
        for m in range(M):
            lat = 0.0
            z = S[m, 2]
            wp[m, 0, 0] = S[m, 0]
            wp[m, 0, 1] = S[m, 1]
            wp[m, 0, 2] = S[m, 2]
            prev_lat = 0.0
            prev_z = S[m, 2]
            for k in range(1, N):
                if k < N - 1:
                    base = (m * D + (k - 1)) * 2
                    lat = lat + X[a, base] * t_s
                    z = z + X[a, base + 1]
                    along = k * step[m]
                    px = S[m, 0] + along * au[m, 0] + lat * lu[m, 0]
                    py = S[m, 1] + along * au[m, 1] + lat * lu[m, 1]
                    wp[m, k, 0] = px
                    wp[m, k, 1] = py
                    wp[m, k, 2] = z
                    latn[m, k] = lat
                    h, viol = _violation(grid, gx0, gy0, gdx, gdy, bx0, bx1, by0, by1, zmax, clr, px, py, z)
                    if viol > 0:
                        hgt += HEIGHT_PENALTY * (1.0 + viol / cell)
                    else:
                        hgt += h / cell
                    if ane > 0:
                        hgt += area_node(ae, ane, px, py, cell)
                    cur_lat = lat
                    cur_z = z
                else:
                    wp[m, k, 0] = G[m, 0]
                    wp[m, k, 1] = G[m, 1]
                    wp[m, k, 2] = G[m, 2]
                    cur_lat = 0.0
                    cur_z = G[m, 2]
                dlat = abs(cur_lat - prev_lat)
                dzz = abs(cur_z - prev_z)
                if dlat > tan_yaw * step[m]:  # atan only where the limit is exceeded
                    yaw = math.degrees(math.atan(dlat / step[m]))
                    if yaw > yaw_max:
                        yaw_c += yaw - yaw_max
                hz = math.sqrt(step[m] * step[m] + dlat * dlat)
                if dzz > tan_pitch * hz:
                    pit = math.degrees(math.atan(dzz / hz))
                    if pit > pitch_max:
                        pit_c += pit - pitch_max
                prev_lat = cur_lat
                prev_z = cur_z
            # segments: length, inner-sample height band, threat
            for s in range(N - 1):
                ax = wp[m, s, 0]
                ay = wp[m, s, 1]
                az = wp[m, s, 2]
                sx = wp[m, s + 1, 0] - ax
                sy = wp[m, s + 1, 1] - ay
                sz = wp[m, s + 1, 2] - az
                ls = math.sqrt(sx * sx + sy * sy + sz * sz)
                length += ls
                # Seven inner samples 1/8 .. 7/8 of the band check (penalty only), written as one
                # branch-free loop of 8 lanes (the 8th, the end node, masked out) so LLVM
                # vectorises it with gathers: 1.3x faster than a branchy loop of 7 with the
                # same values (docs/performance.md).
                acc = 0.0
                for q in range(8):
                    f = (q + 1) * 0.125
                    px = ax + f * sx
                    py = ay + f * sy
                    pz = az + f * sz
                    fx = min(max((px - gx0) * inv_dx, 0.0), nxm1)
                    fy = min(max((py - gy0) * inv_dy, 0.0), nym1)
                    ii = min(int(fx), nx - 2)
                    jj = min(int(fy), ny - 2)
                    tx = fx - ii
                    ty = fy - jj
                    terr = (grid[jj, ii] * (1 - tx) * (1 - ty) + grid[jj, ii + 1] * tx * (1 - ty)
                            + grid[jj + 1, ii] * (1 - tx) * ty + grid[jj + 1, ii + 1] * tx * ty)
                    viol = (max(0.0, terr + clr - pz) + max(0.0, pz - zmax) + max(0.0, bx0 - px)
                            + max(0.0, px - bx1) + max(0.0, by0 - py) + max(0.0, py - by1))
                    acc += HEIGHT_PENALTY * (1.0 + viol / cell) if (viol > 0.0 and q < 7) else 0.0
                hgt += acc
                s2 = sx * sx + sy * sy
                g = 0.0
                hits = 0
                for i in range(Z):
                    cx = nfz[i, 0]
                    cy = nfz[i, 1]
                    r = nfz[i, 2]
                    top = nfz[i, 3]
                    dmin = r * THREAT_MIN_DIST_FRAC
                    # bounding-box reject: the segment cannot come within r of the axis
                    if min(ax, ax + sx) - r > cx or max(ax, ax + sx) + r < cx:
                        continue
                    if min(ay, ay + sy) - r > cy or max(ay, ay + sy) + r < cy:
                        continue
                    r2 = r * r
                    ex = cx - ax
                    ey = cy - ay
                    t = (ex * sx + ey * sy) / s2 if s2 > 0 else 0.0
                    t = min(max(t, 0.0), 1.0)
                    ex -= t * sx
                    ey -= t * sy
                    dc2 = ex * ex + ey * ey
                    if dc2 >= r2:  # the closest point is outside: so are the five samples
                        continue
                    if az + t * sz < top:
                        g += THREAT_SCALE * r / max(math.sqrt(dc2), dmin)
                        hits += 1
                    for q in range(5):
                        f = fr[q]
                        px = ax + f * sx - cx
                        py = ay + f * sy - cy
                        d2 = px * px + py * py
                        if d2 < r2 and az + f * sz < top:
                            g += THREAT_SCALE * r / max(math.sqrt(d2), dmin)
                threat += ls / cell / 5.0 * g + CROSSING_PENALTY * hits
                if NP > 0:
                    gp = 0.0
                    hp = 0
                    ex_ = ax + sx
                    ey_ = ay + sy
                    ez_ = az + sz
                    l_lo = min(latn[m, s], latn[m, s + 1])
                    l_hi = max(latn[m, s], latn[m, s + 1])
                    cb = m * (N - 1) + s
                    for c in range(pc_start[cb], pc_start[cb + 1]):
                        k = pc_zone[c]
                        if l_hi < pframe[m, k, 2] or l_lo > pframe[m, k, 3]:
                            continue
                        if (max(ax, ex_) < ploose[k, 0] or min(ax, ex_) > ploose[k, 1] or max(ay, ey_) < ploose[k, 2]
                                or min(ay, ey_) > ploose[k, 3] or max(az, ez_) <= ploose[k, 4]
                                or min(az, ez_) >= ploose[k, 5]):
                            continue
                        if _closest_d2(pcirc[k, 0], pcirc[k, 1], ax, ay, sx, sy, s2) > pcirc[k, 2] * pcirc[k, 2]:
                            continue  # misses the circle about the zone
                        # separating axes of the segment (its normal, its direction) against the
                        # zone's vertices, with a rounding slack: the segment's line passes beside it
                        sl1 = abs(sx) + abs(sy)
                        tol = 1e-6 * sl1 + 1e-9 * sl1 * (pcirc[k, 2] + abs(pcirc[k, 0] - ax) + abs(pcirc[k, 1] - ay))
                        n_lo = np.inf
                        n_hi = -np.inf
                        a_lo = np.inf
                        a_hi = -np.inf
                        for e in range(pstart[k], pstart[k + 1]):
                            rx = pe[e, 0] - ax
                            ry = pe[e, 1] - ay
                            pn = sx * ry - sy * rx
                            pa = sx * rx + sy * ry
                            n_lo = min(n_lo, pn)
                            n_hi = max(n_hi, pn)
                            a_lo = min(a_lo, pa)
                            a_hi = max(a_hi, pa)
                        if n_lo > tol or n_hi < -tol or a_hi < -tol or a_lo > s2 + tol:
                            continue
                        gk, ck = zone_threat(pe, pstart[k], pstart[k + 1], pfloor[k], pceil[k], pdepth[k], ax, ay,
                                             az, sx, sy, sz, buf)
                        gp += gk
                        if ck:
                            hp += 1
                    threat += ls / cell / 5.0 * gp + CROSSING_PENALTY * hp
                if ane > 0:
                    pen, left = area_segment(ae, ane, ax, ay, sx, sy, cell, buf)
                    hgt += pen
                    if left:
                        threat += CROSSING_PENALTY
        coord = 0.0
        inside = prune  # the pruned list is exact only for rows inside the decision bounds
        if prune:
            for i in range(X.shape[1]):
                if abs(X[a, i]) > hi[i]:
                    inside = False
                    break
        if inside:
            for t in range(pairs.shape[0]):
                coord += _pair_segment_cost(wp, pairs[t, 0], pairs[t, 1], pairs[t, 2], delta, delta2, Q)
        else:
            for m in range(M):
                for j in range(m + 1, M):
                    for s in range(N - 1):
                        coord += _pair_segment_cost(wp, m, j, s, delta, delta2, Q)
        out[a, 0] = length / cell
        out[a, 1] = threat
        out[a, 2] = yaw_c
        out[a, 3] = pit_c
        out[a, 4] = hgt
        out[a, 5] = coord
    return out


def _geometry_args(model: CostModel) -> tuple:
    """The kernels' shared arguments after the encoding: zones (Z, 4), the terrain grid and its
    placement, the x/y box, z_max and the clearance."""
    g = model.grid
    return (np.ascontiguousarray(model.nfz, dtype=np.float64).reshape(-1, 4), g.values_m, g.x0_m, g.y0_m,
            g.dx_m, g.dy_m, np.asarray(model.box_m, dtype=np.float64), float(model.alt_max_m),
            float(model.clearance_m))


def _polygon_args(model: CostModel) -> tuple:
    """The kernels' polygon arguments: the zones' edges, start, box, floor, ceiling, depth, the
    area's edges, a breakpoint buffer and the grown boxes (``PolygonSet.loose``)."""
    ps, ar = model.polygons, model.area
    return (ps.edges, ps.start, ps.box, ps.floor, ps.ceiling, ps.depth, ar.edges, scratch(ps, ar), ps.loose(),
            ps.circle)


def _track_args(model: CostModel) -> tuple:
    """(frame, start, zone) of ``polygons.track_candidates`` for the model's encoding: the copy
    ``build_problem`` made (``CostModel.poly_track``) when it fits the zones, else computed."""
    enc = model.enc
    if model.polygons.n == 0:
        return _NO_TRACK
    pt = model.poly_track
    if pt is None or pt[0].shape != (enc.n_uav, model.polygons.n, 4):
        from gcs_planner.model.polygons import track_candidates

        pt = track_candidates(model.polygons, enc.starts_m, enc.along_unit, enc.lateral_unit, enc.step_x_m,
                              enc.n_nodes - 1)
    return pt


def dp_polygon_args(model: CostModel, pcost: np.ndarray | None = None) -> tuple:
    """The detour programme's polygon arguments: the zones' edges, start, box, the cost per
    transition near each zone ``pcost`` (P,) [m] (default 0: every zone ignored), the area's
    edges and a breakpoint buffer."""
    ps, ar = model.polygons, model.area
    if pcost is None:
        pcost = np.zeros(ps.n)
    return (ps.edges, ps.start, ps.box, np.ascontiguousarray(pcost, dtype=np.float64), ar.edges, scratch(ps, ar),
            ps.circle)


def all_pair_segments(M: int, N: int) -> np.ndarray:
    """(M (M-1) / 2 * (N-1), 3) every (m, j, s), m < j, lexicographic: the unpruned list."""
    iu, ju = np.triu_indices(M, 1)
    s = np.tile(np.arange(N - 1), iu.size)
    return np.ascontiguousarray(np.stack([np.repeat(iu, N - 1), np.repeat(ju, N - 1), s], axis=1).astype(np.int64))


_NO_PAIRS = np.zeros((0, 3), dtype=np.int64)
_NO_TRACK = (np.zeros((0, 0, 4)), np.zeros(1, dtype=np.int64), np.zeros(0, dtype=np.int64))
_NO_BOUNDS = np.zeros(0)

#: the coordination term uses the pruned pair list from this many UAVs on.  Below, the all-pairs
#: loop is as fast (5 UAVs: 88 of 110 pair-segments survive the pruning) and keeps the exact
#: summation of the earlier kernel (fastmath vectorises that loop, so a pruned sum of the same
#: terms can differ in the last bit, and the paper scenarios' plans would change)
PAIR_PRUNE_MIN_UAV = 8


def raw_terms_numba(model: CostModel, X: np.ndarray, pairs: np.ndarray | None = None) -> np.ndarray:
    """X (n_agents, dim) -> (n_agents, 6) raw terms, fused kernel.  ``pairs`` (T, 3) (m, j, s)
    forces the pruned coordination loop over that list; by default ``model.pair_candidates`` is
    used from ``PAIR_PRUNE_MIN_UAV`` UAVs on (all pairs below, or when it is None)."""
    enc = model.enc
    X = np.ascontiguousarray(np.atleast_2d(X), dtype=np.float64)
    prune = pairs is not None
    if pairs is None and model.pair_candidates is not None and enc.n_uav >= PAIR_PRUNE_MIN_UAV:
        pairs, prune = model.pair_candidates, True
    if prune:
        hi = np.ascontiguousarray(enc.bounds()[:, 1])  # the box is symmetric: |X| <= hi
    else:
        pairs, hi = _NO_PAIRS, _NO_BOUNDS
    return raw_terms_kernel(
        X, np.ascontiguousarray(enc.starts_m), np.ascontiguousarray(enc.goals_m),
        np.ascontiguousarray(enc.along_unit), np.ascontiguousarray(enc.lateral_unit),
        np.ascontiguousarray(enc.step_x_m), float(enc.t_s), *_geometry_args(model), *_polygon_args(model),
        *_track_args(model), float(model.yaw_max_deg), float(model.pitch_max_deg),
        float(model.safety_distance_m), float(model.cell_size_m), float(model.coord_penalty),
        prune, np.ascontiguousarray(pairs, dtype=np.int64), hi,
    )



@njit(cache=True, aot="Tuple((f8[::1], f8))(f8[::1], f8, i8, f8, f8[::1], f8[::1], f8[::1], f8[:,::1], f8, "
                      "f8[:,:,::1], f8, f8, f8[::1], f8, f8, f8, "
                      "f8[:,::1], i8[::1], f8[:,::1], f8[::1], f8[:,::1], f8[::1], f8[:,::1])")
def lateral_dp_kernel(ygrid, step, D, dy_max, s_xy, au, lu, nfz, margin, others, delta, delta_soft, box, pen,
                      pen_soft, pen_pair, pe, pstart, pbox, pcost, ae, buf, pcirc):  # pragma: no cover
    """Dynamic programme over the lateral offsets of one UAV (the detour construction).

    ygrid (K,) candidate lateral offsets [m]; nodes n = 0..D+1 at along-track n * step [m], node 0
    and D+1 at offset 0; a transition may change the offset by at most ``dy_max`` [m] (yaw limit).
    Transition cost: horizontal segment length + ``pen`` for every no-fly zone (radius + margin)
    the segment passes through (exact 2-D closest distance) + ``pen_pair`` for every already planned
    UAV (``others`` (J, D+2, 2) ENU) horizontally closer than ``delta`` along the timed segment, or
    ``pen_soft`` if only closer than ``delta_soft`` + ``pen`` if the end node leaves the box.  With
    ``pen_pair < pen`` the programme prefers a horizontal conflict (which a height difference can
    still resolve) to a zone crossing (which nothing but a detour resolves).  Polygon zones
    ``pe, pstart, pbox, pcirc`` (``polygons.PolygonSet``) cost ``pcost[k]`` per transition that comes
    within ``margin`` of zone k's interior (``near_zone_2d``; 0: the zone is
    ignored, passed under); leaving the operating area ``ae`` (its edges; empty: none), by the
    segment or its end node, costs ``pen``.  Returns the offsets (D,) of the cheapest path and its cost.
    """
    K = ygrid.shape[0]
    Z = nfz.shape[0]
    J = others.shape[0]
    INF = 1e300
    cost = np.full((D + 2, K), INF)
    back = np.zeros((D + 2, K), dtype=np.int64)
    # node 0: only offset 0 (index k0)
    k0 = 0
    best = INF
    for k in range(K):
        if abs(ygrid[k]) < best:
            best = abs(ygrid[k])
            k0 = k
    cost[0, k0] = 0.0
    # node positions (D + 2, K): node 0 and D + 1 sit at offset 0 whatever k
    px = np.empty((D + 2, K))
    py = np.empty((D + 2, K))
    for n in range(D + 2):
        for k in range(K):
            yk = ygrid[k] if 0 < n < D + 1 else 0.0
            px[n, k] = s_xy[0] + n * step * au[0] + yk * lu[0]
            py[n, k] = s_xy[1] + n * step * au[1] + yk * lu[1]
    zone = np.empty(Z, dtype=np.int64)
    near_j = np.empty(J, dtype=np.int64)
    NP = pcost.shape[0]
    pzone = np.empty(NP, dtype=np.int64)
    ane = ae.shape[0]
    for n in range(D + 1):
        last = n + 1 == D + 1
        # zones that can touch some segment of this stage: their circle meets the box of the
        # stage's nodes (a segment lies in the box of its ends)
        lo_x = min(px[n].min(), px[n + 1].min())
        hi_x = max(px[n].max(), px[n + 1].max())
        lo_y = min(py[n].min(), py[n + 1].min())
        hi_y = max(py[n].max(), py[n + 1].max())
        nz = 0
        for i in range(Z):
            rr = nfz[i, 2] + margin
            if (nfz[i, 0] + rr >= lo_x and nfz[i, 0] - rr <= hi_x and nfz[i, 1] + rr >= lo_y
                    and nfz[i, 1] - rr <= hi_y):
                zone[nz] = i
                nz += 1
        npz = 0
        for i in range(NP):
            if (pcost[i] > 0 and pbox[i, 1] + margin >= lo_x and pbox[i, 0] - margin <= hi_x
                    and pbox[i, 3] + margin >= lo_y and pbox[i, 2] - margin <= hi_y):
                pzone[npz] = i
                npz += 1
        # the planned UAVs that can come within delta_soft during this stage for some transition:
        # separating axes (this track's direction and its normal) on the relative positions at
        # both ends, hull over all offsets; the others never score here (exact, same cost)
        nj = 0
        for j in range(J):
            near = True
            for axis in range(2):
                ux = au[0] if axis == 0 else lu[0]
                uy = au[1] if axis == 0 else lu[1]
                lo = INF
                hi = -INF
                for e in range(2):
                    o = ux * others[j, n + e, 0] + uy * others[j, n + e, 1]
                    for k in range(K):
                        pr = ux * px[n + e, k] + uy * py[n + e, k] - o
                        lo = min(lo, pr)
                        hi = max(hi, pr)
                if lo >= delta_soft + 1e-3 or hi <= -delta_soft - 1e-3:
                    near = False
                    break
            if near:
                near_j[nj] = j
                nj += 1
        for ka in range(K):
            ca = cost[n, ka]
            if ca >= INF:
                continue
            ya = ygrid[ka] if n > 0 else 0.0
            ax = px[n, ka]
            ay = py[n, ka]
            for kb in range(K):
                if last and kb != k0:
                    continue
                yb = ygrid[kb] if not last else 0.0
                if abs(yb - ya) > dy_max:
                    continue
                bx = px[n + 1, kb]
                by = py[n + 1, kb]
                sx = bx - ax
                sy = by - ay
                s2 = sx * sx + sy * sy
                c = math.sqrt(s2)
                for q in range(nz):
                    i = zone[q]
                    rr = nfz[i, 2] + margin
                    # box reject first: the segment's box must meet the zone's
                    if min(ax, bx) - rr > nfz[i, 0] or max(ax, bx) + rr < nfz[i, 0]:
                        continue
                    if min(ay, by) - rr > nfz[i, 1] or max(ay, by) + rr < nfz[i, 1]:
                        continue
                    ex = nfz[i, 0] - ax
                    ey = nfz[i, 1] - ay
                    t = (ex * sx + ey * sy) / s2 if s2 > 0 else 0.0
                    t = min(max(t, 0.0), 1.0)
                    ex -= t * sx
                    ey -= t * sy
                    if ex * ex + ey * ey < rr * rr:
                        c += pen
                for q in range(nj):
                    j = near_j[q]
                    r0x = ax - others[j, n, 0]
                    r0y = ay - others[j, n, 1]
                    drx = bx - others[j, n + 1, 0] - r0x
                    dry = by - others[j, n + 1, 1] - r0y
                    dd = drx * drx + dry * dry
                    u = -(r0x * drx + r0y * dry) / dd if dd > 0 else 0.0
                    u = min(max(u, 0.0), 1.0)
                    qx = r0x + u * drx
                    qy = r0y + u * dry
                    q2 = qx * qx + qy * qy
                    if q2 < delta * delta:
                        c += pen_pair
                    elif q2 < delta_soft * delta_soft:
                        c += pen_soft
                if bx < box[0] or bx > box[1] or by < box[2] or by > box[3]:
                    c += pen
                for q in range(npz):
                    i = pzone[q]
                    if (min(ax, bx) - margin > pbox[i, 1] or max(ax, bx) + margin < pbox[i, 0]
                            or min(ay, by) - margin > pbox[i, 3] or max(ay, by) + margin < pbox[i, 2]):
                        continue
                    rq = pcirc[i, 2] + margin
                    if _closest_d2(pcirc[i, 0], pcirc[i, 1], ax, ay, sx, sy, s2) >= rq * rq:
                        continue  # clear of the circle about the zone, by the margin
                    if near_zone_2d(pe, pstart[i], pstart[i + 1], ax, ay, bx, by, margin):
                        c += pcost[i]
                if ane > 0:
                    inside_b, d_b = point_in(ae, 0, ane, bx, by)
                    if (not inside_b and d_b > 0.0) or leaves_area(ae, ane, ax, ay, sx, sy, buf):
                        c += pen
                if ca + c < cost[n + 1, kb]:
                    cost[n + 1, kb] = ca + c
                    back[n + 1, kb] = ka
    out = np.zeros(D)
    k = k0
    for n in range(D + 1, 1, -1):
        k = back[n, k]
        out[n - 2] = ygrid[k]
    return out, cost[D + 1, k0]


@njit(cache=True, error_model="numpy", fastmath=True,
      aot="b1[:,:,::1](f8[:,::1], f8[:,::1], f8[:,::1], f8[:,::1], f8[::1], f8, f8[:,::1], f8[:,::1], f8, f8, f8, "
          "f8, f8[::1], f8, f8, "
          "f8[:,::1], i8[::1], f8[:,::1], f8[::1], f8[::1], f8[::1], f8[:,::1], f8[::1], f8[:,::1], f8[:,::1])")
def node_violations_kernel(X, S, au, lu, step, t_s, nfz, grid, gx0, gy0, gdx, gdy, box, zmax,
                           clr, pe, pstart, pbox, pfloor, pceil, pdepth, ae, buf,
                           ploose, pcirc):  # pragma: no cover - compiled
    """(n, M, D) True where an inner node is outside the height / x-y band, strictly inside a
    no-fly cylinder or polygon prism, or outside the operating area: ``costs.node_violations`` in
    one pass (same formulas, same booleans)."""
    n = X.shape[0]
    M = S.shape[0]
    D = X.shape[1] // (2 * M)
    Z = nfz.shape[0]
    out = np.zeros((n, M, D), dtype=np.bool_)
    for a in range(n):
        for m in range(M):
            lat = 0.0
            z = S[m, 2]
            for k in range(D):
                base = (m * D + k) * 2
                lat = lat + X[a, base] * t_s
                z = z + X[a, base + 1]
                along = (k + 1) * step[m]
                px = S[m, 0] + along * au[m, 0] + lat * lu[m, 0]
                py = S[m, 1] + along * au[m, 1] + lat * lu[m, 1]
                h, viol = _violation(grid, gx0, gy0, gdx, gdy, box[0], box[1], box[2], box[3], zmax,
                                     clr, px, py, z)
                bad = viol > 0
                if not bad:
                    for i in range(Z):
                        dx = px - nfz[i, 0]
                        dy = py - nfz[i, 1]
                        if dx * dx + dy * dy < nfz[i, 2] * nfz[i, 2] and z < nfz[i, 3]:
                            bad = True
                            break
                if not bad:
                    for i in range(pfloor.shape[0]):
                        if px < ploose[i, 0] or px > ploose[i, 1] or py < ploose[i, 2] or py > ploose[i, 3]:
                            continue  # outside its box: outside it
                        if z > pfloor[i] and z < pceil[i]:
                            inside, _ = point_in(pe, pstart[i], pstart[i + 1], px, py)
                            if inside:
                                bad = True
                                break
                if not bad and ae.shape[0] > 0:
                    bad = area_node(ae, ae.shape[0], px, py, 1.0) > 0.0
                out[a, m, k] = bad
    return out


def node_violations_numba(model: CostModel, X: np.ndarray) -> np.ndarray:
    """X (n_agents, dim) -> (n_agents, M, D) bool, the fused ``costs.node_violations``."""
    enc = model.enc
    X = np.ascontiguousarray(np.atleast_2d(X), dtype=np.float64)
    return node_violations_kernel(
        X, np.ascontiguousarray(enc.starts_m), np.ascontiguousarray(enc.along_unit),
        np.ascontiguousarray(enc.lateral_unit), np.ascontiguousarray(enc.step_x_m), float(enc.t_s),
        *_geometry_args(model), *_polygon_args(model))

