"""Polygonal-prism no-fly zones and the operating area in the model: flat arrays and the numpy
reference geometry (the numba twins are in :mod:`gcs_planner.model.kernels`).

A zone (:class:`gcs_planner.plan.PolygonZoneM`) is forbidden horizontally inside its outer ring and
outside its holes (the even-odd rule over all its rings' edges), for floor < z < ceiling.  The
operating area is one ring that paths must stay inside (2-D).  Everything a cost, a test or a
metric needs reads a :class:`PolygonSet`, built once per problem:

* ``edges`` (E, 6) ``[ax, ay, bx, by, slope, inv_l2]`` [m, -, 1/m^2], every ring's edges, zone
  after zone, with ``slope = (bx - ax) / (by - ay)`` (0 for a horizontal edge: never used) and
  ``inv_l2 = 1 / |b - a|^2`` computed once, so no loop divides;
* ``start`` (P + 1,) int64: zone k owns ``edges[start[k]:start[k + 1]]``; ``edge_zone`` (E,);
* ``box`` (P, 4) ``x_min, x_max, y_min, y_max`` [m] of each outer ring;
* ``floor`` (P,) [m] (-inf: from the ground), ``ceiling`` (P,) [m] (+inf for the area);
* ``depth`` (P,) [m]: R_k, the largest distance from the boundary of a point inside the zone
  (its inradius, found on a grid refined twice; the threat reads depth against it, see
  ``docs/model.md``).

Exact predicates, the same formulas in the same order as the numba helpers (which are compiled
without fastmath), so both give the same booleans, also for points on edges and vertices:

* a point is *strictly inside* when the even-odd count is odd and its distance to the boundary is
  > 0 (a point on an edge is outside: the zone is open, as a cylinder's wall is);
* a segment *crosses* a zone when, between the parameters where its horizontal projection meets
  the zone's edges, some sub-interval has its midpoint strictly inside and its height range
  overlapping (floor, ceiling) (open: a segment running exactly at the ceiling or along a wall
  does not cross).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from gcs_planner.plan import PolygonZoneM, Ring

__all__ = ["EMPTY", "PolygonSet", "area_set", "points_inside", "polygon_set", "polygon_signed_distance_m",
           "segment_crosses", "segment_exits_area", "segment_polygon_hits", "signed_distance_m"]

SLACK_M, SLACK_REL = 1e-6, 1e-9  # growth of the kernels' conservative filters against rounding [m], [-]
CHUNK = 256  # rows per block in the vectorized tests (bounds the (rows, zones, intervals, edges) temporaries)


@dataclass(frozen=True, slots=True, kw_only=True)
class PolygonSet:
    """Polygon zones (or the operating area) as flat arrays; see the module docstring."""

    edges: np.ndarray  # (E, 6) float64 ax, ay, bx, by [m], slope [-], inv_l2 [1/m^2]
    edge_zone: np.ndarray  # (E,) int64 zone of each edge
    start: np.ndarray  # (P + 1,) int64 first edge of each zone, then E
    box: np.ndarray  # (P, 4) x_min, x_max, y_min, y_max [m]
    floor: np.ndarray  # (P,) bottom [m]; -inf from the ground
    ceiling: np.ndarray  # (P,) top [m]; +inf for the area
    depth: np.ndarray  # (P,) R_k [m], largest inside distance to the boundary
    zones: tuple[PolygonZoneM, ...] = ()  # the zones the arrays were built from (empty for the area)
    ring_m: Ring = ()  # the area's ring (empty for zones)
    loose_box: np.ndarray = None  # type: ignore[assignment]  # (P, 6) see :meth:`loose` (set on construction)
    #: (P, 3) x, y [m] of each box's centre and the radius [m] of the circle about it holding every
    #: vertex, grown by the slack: a segment farther from the centre misses the zone (set on construction)
    circle: np.ndarray = None  # type: ignore[assignment]
    _max_edges: int = 0  # set on construction
    _padded: tuple = ()  # set on construction

    def __post_init__(self) -> None:
        object.__setattr__(self, "_max_edges", int(np.diff(self.start).max()) if self.floor.shape[0] else 0)
        object.__setattr__(self, "_padded", self._build_padded())
        v = np.concatenate([self.box, self.floor[:, None], self.ceiling[:, None]], axis=1)
        grow = SLACK_M + SLACK_REL * np.abs(np.where(np.isfinite(v), v, 0.0))
        object.__setattr__(self, "loose_box", np.ascontiguousarray(
            v + np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0]) * grow))
        c = np.stack([0.5 * (self.box[:, 0] + self.box[:, 1]), 0.5 * (self.box[:, 2] + self.box[:, 3])], axis=1)
        r = np.array([np.linalg.norm(self.edges[self.start[k]:self.start[k + 1], :2] - c[k], axis=1).max()
                      for k in range(self.n)]).reshape(-1)
        r = r + SLACK_M + SLACK_REL * (np.abs(c).max(axis=1, initial=0.0) + r)
        object.__setattr__(self, "circle", np.ascontiguousarray(np.concatenate([c, r[:, None]], axis=1)))

    @property
    def n(self) -> int:
        """P, the number of zones."""
        return int(self.floor.shape[0])

    @property
    def max_edges(self) -> int:
        """The most edges of one zone (0 when empty)."""
        return self._max_edges

    def loose(self) -> np.ndarray:
        """(P, 6) x_min, x_max, y_min, y_max, floor, ceiling grown by ``SLACK_M + SLACK_REL |v|``:
        a point or segment outside it is outside the zone whatever the rounding of its coordinates
        in a fastmath kernel (the kernels skip such pairs before the exact test)."""
        return self.loose_box

    def padded(self) -> tuple[np.ndarray, np.ndarray]:
        """(P, Emax, 6) edges per zone and (P, Emax) validity mask (the padding is masked); built
        once (read-only)."""
        return self._padded

    def _build_padded(self) -> tuple[np.ndarray, np.ndarray]:
        P, emax = self.n, self.max_edges
        out = np.zeros((P, emax, 6))
        mask = np.zeros((P, emax), dtype=bool)
        for k in range(P):
            e = self.edges[self.start[k]:self.start[k + 1]]
            out[k, :len(e)] = e
            mask[k, :len(e)] = True
        out.setflags(write=False)
        mask.setflags(write=False)
        return out, mask


def _ring_edges(ring: Ring) -> np.ndarray:
    """(n, 6) the ring's edges with their slope and inverse squared length (see the module docstring)."""
    a = np.asarray(ring, dtype=float)
    b = np.roll(a, -1, axis=0)
    ex, ey = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(ey != 0, ex / ey, 0.0)
    return np.concatenate([a, b, slope[:, None], (1.0 / (ex * ex + ey * ey))[:, None]], axis=1)


def _build(rings_per_zone: Sequence[Sequence[Ring]], floor: Sequence[float], ceiling: Sequence[float],
           zones: tuple[PolygonZoneM, ...] = (), ring_m: Ring = ()) -> PolygonSet:
    edges = [np.concatenate([_ring_edges(r) for r in rings]) for rings in rings_per_zone]
    counts = [len(e) for e in edges]
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    flat = np.ascontiguousarray(np.concatenate(edges) if edges else np.zeros((0, 6)), dtype=np.float64)
    box = np.array([[np.min(np.asarray(r[0])[:, 0]), np.max(np.asarray(r[0])[:, 0]),
                     np.min(np.asarray(r[0])[:, 1]), np.max(np.asarray(r[0])[:, 1])] for r in rings_per_zone],
                   dtype=np.float64).reshape(-1, 4)
    partial = PolygonSet(edges=flat, edge_zone=np.repeat(np.arange(len(counts)), counts).astype(np.int64),
                         start=start, box=box, floor=np.asarray(floor, dtype=np.float64).reshape(-1),
                         ceiling=np.asarray(ceiling, dtype=np.float64).reshape(-1),
                         depth=np.zeros(len(counts)))
    depth = np.array([_max_depth(partial, k) for k in range(partial.n)], dtype=np.float64)
    return PolygonSet(edges=partial.edges, edge_zone=partial.edge_zone, start=start, box=box, floor=partial.floor,
                      ceiling=partial.ceiling, depth=depth, zones=tuple(zones), ring_m=tuple(ring_m))


def polygon_set(zones: Sequence[PolygonZoneM]) -> PolygonSet:
    """The zones (:class:`~gcs_planner.plan.PolygonZoneM`, rings already cleaned and oriented) as
    one :class:`PolygonSet`."""
    if not zones:
        return EMPTY
    return _build([z.rings() for z in zones], [z.floor_or_ground_m for z in zones], [z.ceiling_m for z in zones],
                  zones=tuple(zones))


def area_set(area_m: Ring) -> PolygonSet:
    """The operating area (one ring, or empty) as a :class:`PolygonSet` of 0 or 1 zone."""
    if not len(area_m):
        return EMPTY
    ring = tuple(map(tuple, area_m))
    return _build([(ring,)], [-math.inf], [math.inf], ring_m=ring)


def _max_depth(ps: PolygonSet, k: int, n: int = 48, rounds: int = 3) -> float:
    """R_k: the largest distance to the boundary of a point strictly inside zone k, on an n x n grid
    over its box, refined ``rounds - 1`` times around the best node (a lower bound of the
    inradius, within a grid cell of it)."""
    x0, x1, y0, y1 = ps.box[k]
    one = _subset(ps, k)
    best = 0.0
    cx, cy, hx, hy = 0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (x1 - x0), 0.5 * (y1 - y0)
    for _ in range(rounds):
        gx, gy = np.meshgrid(np.linspace(cx - hx, cx + hx, n), np.linspace(cy - hy, cy + hy, n))
        pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
        sd = signed_distance_m(pts, one)[:, 0]
        i = int(np.argmin(sd))
        if -sd[i] > best:
            best = float(-sd[i])
            cx, cy = pts[i]
        hx, hy = 2.0 * hx / (n - 1), 2.0 * hy / (n - 1)
    return best if best > 0 else float(max(x1 - x0, y1 - y0) * 1e-3)


def _subset(ps: PolygonSet, k: int) -> PolygonSet:
    e = ps.edges[ps.start[k]:ps.start[k + 1]]
    return PolygonSet(edges=e, edge_zone=np.zeros(len(e), dtype=np.int64), start=np.array([0, len(e)]),
                      box=ps.box[k:k + 1], floor=ps.floor[k:k + 1], ceiling=ps.ceiling[k:k + 1],
                      depth=ps.depth[k:k + 1])


EMPTY = PolygonSet(edges=np.zeros((0, 6)), edge_zone=np.zeros(0, dtype=np.int64), start=np.zeros(1, dtype=np.int64),
                   box=np.zeros((0, 4)), floor=np.zeros(0), ceiling=np.zeros(0), depth=np.zeros(0))


# --------------------------------------------------------------------------- points


def _point_edge_terms(x: np.ndarray, y: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (...,) against edges e (..., 6) broadcast: (crossing flag of the even-odd ray test,
    squared distance to the edge [m^2]).  The formulas of ``kernels.odd_crossings`` and
    ``boundary_d2``."""
    ax, ay, bx, by = e[..., 0], e[..., 1], e[..., 2], e[..., 3]
    cross = ((ay <= y) != (by <= y)) & (x < ax + (y - ay) * e[..., 4])
    ex = bx - ax
    ey = by - ay
    t = ((x - ax) * ex + (y - ay) * ey) * e[..., 5]
    t = np.minimum(np.maximum(t, 0.0), 1.0)
    dx = x - (ax + t * ex)
    dy = y - (ay + t * ey)
    return cross, dx * dx + dy * dy


def _inside_and_distance(x: np.ndarray, y: np.ndarray, ze: np.ndarray, zm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x, y (..., P) points per zone; ze (P, Emax, 4), zm (P, Emax) -> (strictly inside (..., P),
    distance to the boundary (..., P) [m])."""
    cross, d2 = _point_edge_terms(x[..., None], y[..., None], ze)
    odd = np.count_nonzero(cross & zm, axis=-1) % 2 == 1
    d2 = np.where(zm, d2, np.inf).min(axis=-1)
    return odd & (d2 > 0), np.sqrt(d2)


def signed_distance_m(pts_xy: np.ndarray, ps: PolygonSet) -> np.ndarray:
    """(n, 2) points [m] -> (n, P) distance to each zone's boundary [m], negative strictly inside
    (holes are outside their zone)."""
    p = np.asarray(pts_xy, dtype=float).reshape(-1, 2)
    ze, zm = ps.padded()
    out = np.empty((len(p), ps.n))
    for s in range(0, len(p), CHUNK):
        q = p[s:s + CHUNK]
        ins, d = _inside_and_distance(q[:, 0, None], q[:, 1, None], ze, zm)
        out[s:s + CHUNK] = np.where(ins, -d, d)
    return out


def polygon_signed_distance_m(pts_xy: np.ndarray, zone: PolygonZoneM) -> np.ndarray:
    """(n, 2) points [m] -> (n,) exact distance to the zone's boundary [m], negative strictly
    inside the forbidden region (holes are outside it)."""
    return signed_distance_m(pts_xy, polygon_set([zone]))[:, 0]


def points_inside(pts_m: np.ndarray, ps: PolygonSet) -> np.ndarray:
    """(..., 3) points [m] -> (..., P) strictly inside each prism (horizontally and floor < z < ceiling)."""
    p = np.asarray(pts_m, dtype=float)
    flat = p.reshape(-1, 3)
    sd = signed_distance_m(flat[:, :2], ps)
    z = flat[:, 2, None]
    ins = (sd < 0) & (z > ps.floor) & (z < ps.ceiling)
    return ins.reshape(p.shape[:-1] + (ps.n,))


# --------------------------------------------------------------------------- segments


def _breakpoints(ax, ay, sx, sy, ze, zm):
    """Segments (n, 1) a + t s against each zone's edges: ((n, P, K) sorted parameters in [0, 1]
    where the horizontal projection meets an edge (a collinear edge gives its two ends), with 0
    and 1, absent ones +inf (K: the most any (segment, zone) has); (n, P) proper: every meeting a
    strict crossing, the values strictly increasing, none at 1/2).  The formulas of
    ``kernels.breakpoints`` (an edge whose y range is apart from the segment's is skipped)."""
    qx0, qy0 = ze[..., 0], ze[..., 1]  # (P, Emax)
    wx, wy = ze[..., 2] - qx0, ze[..., 3] - qy0
    s2 = (sx * sx + sy * sy)[..., None]  # (n, 1, 1)
    sx3, sy3 = sx[..., None], sy[..., None]
    ax3, ay3 = ax[..., None], ay[..., None]
    qpx = qx0 - ax3
    qpy = qy0 - ay3
    den = sx3 * wy - sy3 * wx
    num_u = qpx * sy3 - qpy * sx3
    num_t = qpx * wy - qpy * wx
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num_t / den
        tc0 = (qpx * sx3 + qpy * sy3) / s2
        tc1 = ((qpx + wx) * sx3 + (qpy + wy) * sy3) / s2
    ylo, yhi = np.minimum(ay, ay + sy)[..., None], np.maximum(ay, ay + sy)[..., None]
    apart = (np.maximum(qy0, ze[..., 3]) < ylo) | (np.minimum(qy0, ze[..., 3]) > yhi)  # y ranges apart: skipped
    ok = zm & (s2 > 0) & ~apart
    # t = num_t / den and u = num_u / den in [0, 1], tested without dividing (as the kernel does)
    pos = (num_t >= 0) & (num_t <= den) & (num_u >= 0) & (num_u <= den)
    neg = (num_t <= 0) & (num_t >= den) & (num_u <= 0) & (num_u >= den)
    strict = np.where(den > 0, (num_t > 0) & (num_t < den) & (num_u > 0) & (num_u < den),
                      (num_t < 0) & (num_t > den) & (num_u < 0) & (num_u > den))
    hit = ok & (den != 0) & np.where(den > 0, pos, neg)
    coll = ok & (den == 0) & (num_u == 0)
    t1 = np.where(hit, t, np.where(coll & (tc0 >= 0) & (tc0 <= 1), tc0, np.inf))
    t2 = np.where(coll & (tc1 >= 0) & (tc1 <= 1), tc1, np.inf)
    n = t1.shape[0]
    ends = np.broadcast_to(np.array([0.0, 1.0]), (n, ze.shape[0], 2))
    T = np.sort(np.concatenate([ends, t1, t2], axis=-1), axis=-1)
    T = T[..., :max(2, int(np.isfinite(T).sum(axis=-1).max()))]  # drop the all-absent tail
    fin = np.isfinite(T)
    with np.errstate(invalid="ignore"):
        rising = np.all(~fin[..., 1:] | (T[..., 1:] > T[..., :-1]), axis=-1)
    proper = ~np.any((hit & ~strict) | coll, axis=-1) & rising & ~np.any(T == 0.5, axis=-1)
    return T, proper


def _intervals(a: np.ndarray, s: np.ndarray, ze: np.ndarray, zm: np.ndarray, bp: tuple | None = None):
    """Segments a (n, 3) + t s (n, 3): per zone the sub-intervals between breakpoints ``bp``
    (``(T, proper)`` of :func:`_breakpoints`, computed when None).  Returns (valid (n, P, K-1),
    t0, t1, tm (n, P, K-1), inside (n, P, K-1) midpoint strictly inside, depth (n, P, K-1)
    midpoint distance to the boundary [m], midpoint off the boundary (n, P, K-1)).  A midpoint's
    even-odd test is its own, or, where the breakpoints are proper, alternates from the test of
    the segment's midpoint 1/2 (as ``kernels.sub_odd``)."""
    T, proper = bp if bp is not None else _breakpoints(a[:, 0, None], a[:, 1, None], s[:, 0, None],
                                                        s[:, 1, None], ze, zm)
    valid = np.isfinite(T[..., 1:]) & (T[..., 1:] > T[..., :-1])
    t0 = np.where(valid, T[..., :-1], 0.0)
    t1 = np.where(valid, T[..., 1:], 0.0)
    tm = 0.5 * (t0 + t1)
    mx = a[:, 0, None, None] + tm * s[:, 0, None, None]
    my = a[:, 1, None, None] + tm * s[:, 1, None, None]
    cross, d2 = _point_edge_terms(mx[..., None], my[..., None], ze[None, :, None])
    odd = np.count_nonzero(cross & zm[None, :, None], axis=-1) % 2 == 1
    d2 = np.where(zm[None, :, None], d2, np.inf).min(axis=-1)
    hx = a[:, 0, None] + 0.5 * s[:, 0, None]  # the segment's midpoint
    hy = a[:, 1, None] + 0.5 * s[:, 1, None]
    hc, _ = _point_edge_terms(hx[..., None], hy[..., None], ze[None])
    half_odd = np.count_nonzero(hc & zm[None], axis=-1) % 2 == 1  # (n, P)
    ih = (T < 0.5).sum(axis=-1) - 1  # the sub-interval holding 1/2
    i = np.arange(T.shape[-1] - 1)
    alt = half_odd[..., None] != (((i - ih[..., None]) & 1) == 1)
    odd = np.where(proper[..., None], alt, odd)
    return valid, t0, t1, tm, odd & (d2 > 0) & valid, np.sqrt(d2), d2 > 0


def segment_polygon_hits(a_m: np.ndarray, b_m: np.ndarray, ps: PolygonSet) -> np.ndarray:
    """Exact test of segments against the prisms: a_m, b_m (..., 3) [m] -> (..., P) True where the
    segment passes through the open interior of the prism (see the module docstring)."""
    a = np.asarray(a_m, dtype=float)
    lead = a.shape[:-1]
    a = a.reshape(-1, 3)
    b = np.asarray(b_m, dtype=float).reshape(-1, 3)
    out = np.zeros((len(a), ps.n), dtype=bool)
    if ps.n == 0:
        return out.reshape(lead + (0,))
    ze, zm = ps.padded()
    for k in range(0, len(a), CHUNK):
        aa, ss = a[k:k + CHUNK], b[k:k + CHUNK] - a[k:k + CHUNK]
        _, t0, t1, _, inside, _, _ = _intervals(aa, ss, ze, zm)
        z0 = aa[:, 2, None, None] + t0 * ss[:, 2, None, None]
        z1 = aa[:, 2, None, None] + t1 * ss[:, 2, None, None]
        overlap = (np.minimum(z0, z1) < ps.ceiling[:, None]) & (np.maximum(z0, z1) > ps.floor[:, None])
        out[k:k + CHUNK] = np.any(inside & overlap, axis=-1) & _prefilter(aa, ss, ps)
    return out.reshape(lead + (ps.n,))


def _prefilter(a: np.ndarray, s: np.ndarray, ps: PolygonSet) -> np.ndarray:
    """(k, P) True where segment a + t s (k, 3) may touch zone k's prism: its box meets the zone's
    box and its height range meets (floor, ceiling).  Where False nothing of the segment is
    inside (the same test as ``kernels.zone_threat``, so both skip the same pairs)."""
    ex, ey, ez = a[:, 0] + s[:, 0], a[:, 1] + s[:, 1], a[:, 2] + s[:, 2]
    x_lo, x_hi = np.minimum(a[:, 0], ex)[:, None], np.maximum(a[:, 0], ex)[:, None]
    y_lo, y_hi = np.minimum(a[:, 1], ey)[:, None], np.maximum(a[:, 1], ey)[:, None]
    z_lo, z_hi = np.minimum(a[:, 2], ez)[:, None], np.maximum(a[:, 2], ez)[:, None]
    b = ps.box
    return ~((x_hi < b[:, 0]) | (x_lo > b[:, 1]) | (y_hi < b[:, 2]) | (y_lo > b[:, 3])
             | (z_hi <= ps.floor) | (z_lo >= ps.ceiling))


def polygon_threat_terms(a_m: np.ndarray, s_m: np.ndarray, ps: PolygonSet, *, fractions: np.ndarray,
                         scale: float, min_frac: float) -> tuple[np.ndarray, np.ndarray]:
    """Threat of segments a + t s (k, 3) [m] against the prisms: (g (k,), crossed (k,) int).

    ``fractions`` (5,) the samples along the segment, ``scale`` and ``min_frac`` the threat's
    ``THREAT_SCALE`` and ``THREAT_MIN_DIST_FRAC`` (``model.costs`` passes its constants).
    ``g`` sums ``THREAT_SCALE R / max(R - depth, THREAT_MIN_DIST_FRAC R)`` over the points strictly
    inside a prism among the five samples 0, 1/4, .., 1 and the midpoint of every inside
    sub-interval (the cylinders' sixth point: for a circle, the middle of the chord is the closest
    point to the axis).  A sample is inside as the sub-interval holding it (its own even-odd test
    when it lies on a breakpoint), at its own distance to the boundary (> 0); ``crossed`` counts
    the zones the segment crosses (the exact test).  The reference of
    ``kernels.zone_threat`` (costs.py weights it like the cylinders)."""
    SAMPLE_FRACTIONS, THREAT_SCALE, THREAT_MIN_DIST_FRAC = np.asarray(fractions, dtype=float), scale, min_frac
    a = np.asarray(a_m, dtype=float).reshape(-1, 3)
    s = np.asarray(s_m, dtype=float).reshape(-1, 3)
    g = np.zeros(len(a))
    crossed = np.zeros(len(a), dtype=np.int64)
    ze, zm = ps.padded()
    R, fl, ce = ps.depth, ps.floor, ps.ceiling
    rmin = THREAT_MIN_DIST_FRAC * R
    for k in range(0, len(a), CHUNK):
        aa, ss = a[k:k + CHUNK], s[k:k + CHUNK]
        bp = _breakpoints(aa[:, 0, None], aa[:, 1, None], ss[:, 0, None], ss[:, 1, None], ze, zm)
        T = bp[0]  # (c, P, K)
        _, t0, t1, tm, inside, dm, _ = _intervals(aa, ss, ze, zm, bp)  # (c, P, K - 1)
        z0 = aa[:, 2, None, None] + t0 * ss[:, 2, None, None]
        z1 = aa[:, 2, None, None] + t1 * ss[:, 2, None, None]
        over = (np.minimum(z0, z1) < ce[:, None]) & (np.maximum(z0, z1) > fl[:, None])
        crossed[k:k + CHUNK] = np.any(inside & over, axis=2).sum(axis=1)
        zmid = aa[:, 2, None, None] + tm * ss[:, 2, None, None]
        mid = inside & (zmid > fl[:, None]) & (zmid < ce[:, None])
        gm = np.where(mid, THREAT_SCALE * R[:, None] / np.maximum(R[:, None] - dm, rmin[:, None]), 0.0).sum(axis=(1, 2))
        # the five samples: inside as their sub-interval (their own test on a breakpoint), depth their own
        g5 = np.zeros(len(aa))
        for f in SAMPLE_FRACTIONS:
            px = aa[:, 0] + f * ss[:, 0]
            py = aa[:, 1] + f * ss[:, 1]
            pz = aa[:, 2] + f * ss[:, 2]
            own, d = _inside_and_distance(px[:, None], py[:, None], ze, zm)  # (c, P)
            on_bp = (T == f).sum(axis=-1) > (1 if f in (0.0, 1.0) else 0)
            below = (T <= f).sum(axis=-1) if f < 1.0 else (T < f).sum(axis=-1)
            held = np.take_along_axis(inside, (below - 1)[..., None], axis=-1)[..., 0] & (d > 0)
            hit = np.where(on_bp, own, held) & (pz[:, None] > fl) & (pz[:, None] < ce)
            g5 += np.where(hit, THREAT_SCALE * R / np.maximum(R - d, rmin), 0.0).sum(axis=1)
        g[k:k + CHUNK] = g5 + gm
    return g, crossed


def segment_crosses(zone: PolygonZoneM, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, 3), (n, 3) segment ends [m] -> (n,) True where the segment crosses the zone's prism:
    the exact test the metrics count."""
    return segment_polygon_hits(a, b, polygon_set([zone]))[..., 0]


def segment_exits_area(a_m: np.ndarray, b_m: np.ndarray, area: PolygonSet) -> np.ndarray:
    """(..., 3) segment ends [m] -> (...) True where the horizontal projection leaves the
    operating area (some sub-interval's midpoint strictly outside; along the boundary is inside).
    All False when there is no area."""
    a = np.asarray(a_m, dtype=float)
    lead = a.shape[:-1]
    if area.n == 0:
        return np.zeros(lead, dtype=bool)
    a = a.reshape(-1, 3)
    b = np.asarray(b_m, dtype=float).reshape(-1, 3)
    ze, zm = area.padded()
    out = np.zeros(len(a), dtype=bool)
    for k in range(0, len(a), CHUNK):
        aa, ss = a[k:k + CHUNK], b[k:k + CHUNK] - a[k:k + CHUNK]
        valid, _, _, _, inside, _, off_edge = _intervals(aa, ss, ze, zm)
        out[k:k + CHUNK] = np.any(valid & ~inside & off_edge, axis=(1, 2))
    return out.reshape(lead)


def track_candidates(ps: PolygonSet, starts_m: np.ndarray, along_unit: np.ndarray, lateral_unit: np.ndarray,
                     step_m: np.ndarray, n_segments: int, slack_m: float = SLACK_M,
                     slack_rel: float = SLACK_REL) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which zones each segment of each UAV can touch, from the encoding alone.

    In UAV m's track frame (``starts_m[m]``, ``along_unit[m]``, ``lateral_unit[m]``) node k lies
    at along-track ``k step_m[m]`` whatever the row (only its lateral offset varies), so segment
    s spans ``[s step, (s + 1) step]`` along the track and can only touch a zone whose outer
    vertices reach that range.  Returns (``frame`` (M, P, 4) each zone's along / lateral range
    ``a_min, a_max, l_min, l_max`` [m] in each UAV's frame, grown by the slack; ``start``
    (M S + 1,) int64 and ``zone`` int64: the candidate zones of segment s of UAV m are
    ``zone[start[m S + s]:start[m S + s + 1]]``).  The kernels test the lateral range against the
    segment's two offsets before the exact test (a skipped pair is one the exact test rejects)."""
    M, P, S = len(starts_m), ps.n, int(n_segments)
    frame = np.zeros((M, P, 4))
    for k in range(P):
        v = ps.edges[ps.start[k]:ps.start[k + 1], :2]  # holes lie inside the outer ring: all vertices bound it
        rel = v[None, :, :] - np.asarray(starts_m, dtype=float)[:, None, :2]
        al = np.einsum("mvi,mi->mv", rel, along_unit)
        la = np.einsum("mvi,mi->mv", rel, lateral_unit)
        frame[:, k] = np.stack([al.min(axis=1), al.max(axis=1), la.min(axis=1), la.max(axis=1)], axis=1)
    grow = slack_m + slack_rel * np.abs(frame)
    frame += grow * np.array([-1.0, 1.0, -1.0, 1.0])
    seg = np.arange(S)
    lo = seg[None, :] * np.asarray(step_m, dtype=float)[:, None]  # (M, S)
    hi = (seg + 1)[None, :] * np.asarray(step_m, dtype=float)[:, None]
    lo = lo - (slack_m + slack_rel * np.abs(lo))
    hi = hi + (slack_m + slack_rel * np.abs(hi))
    ok = (hi[:, :, None] >= frame[:, None, :, 0]) & (lo[:, :, None] <= frame[:, None, :, 1])  # (M, S, P)
    m_i, s_i, z_i = np.nonzero(ok)
    counts = np.bincount(m_i * S + s_i, minlength=M * S)
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return np.ascontiguousarray(frame), start, np.ascontiguousarray(z_i.astype(np.int64))


def closest_boundary_points(pts_xy: np.ndarray, ps: PolygonSet, k: int) -> np.ndarray:
    """(n, 2) points [m] -> (n, 2) the nearest point of zone k's boundary (any of its rings)."""
    p = np.asarray(pts_xy, dtype=float).reshape(-1, 2)
    e = ps.edges[ps.start[k]:ps.start[k + 1]]
    ax, ay, bx, by = (e[:, i][None, :] for i in range(4))
    ex, ey = bx - ax, by - ay
    t = np.clip(((p[:, 0, None] - ax) * ex + (p[:, 1, None] - ay) * ey) * e[:, 5][None, :], 0.0, 1.0)
    qx, qy = ax + t * ex, ay + t * ey  # (n, E)
    j = np.argmin((p[:, 0, None] - qx) ** 2 + (p[:, 1, None] - qy) ** 2, axis=1)
    r = np.arange(len(p))
    return np.stack([qx[r, j], qy[r, j]], axis=1)


def ray_exit_m(p_xy: np.ndarray, direction: np.ndarray, ps: PolygonSet, k: int) -> float:
    """Distance [m] along the horizontal ray from ``p_xy`` (2,) in unit ``direction`` (2,) to where
    it first leaves zone k (0 when it starts outside)."""
    x0, x1, y0, y1 = ps.box[k]
    p = np.asarray(p_xy, dtype=float)
    length = 2.0 * (math.hypot(x1 - x0, y1 - y0) + math.hypot(p[0] - 0.5 * (x0 + x1), p[1] - 0.5 * (y0 + y1))) + 1.0
    one = _subset(ps, k)
    ze, zm = one.padded()
    a = np.array([[p[0], p[1], 0.0]])
    s = np.array([[direction[0] * length, direction[1] * length, 0.0]])
    valid, t0, _, _, inside, _, _ = _intervals(a, s, ze, zm)
    out = valid[0, 0] & ~inside[0, 0]
    return float(t0[0, 0][out].min() * length) if out.any() else length


def area_outside_m(pts_m: np.ndarray, area: PolygonSet) -> np.ndarray:
    """(..., >=2) points [m] -> (...) distance outside the operating area [m] (0 inside or on its
    boundary, and everywhere when there is no area)."""
    p = np.asarray(pts_m, dtype=float)
    if area.n == 0:
        return np.zeros(p.shape[:-1])
    sd = signed_distance_m(p.reshape(-1, p.shape[-1])[:, :2], area)[:, 0]
    return np.maximum(sd, 0.0).reshape(p.shape[:-1])
