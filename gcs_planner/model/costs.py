"""Cost terms of the paper (eq. 6-18), vectorized over the whole population.

All terms are computed from the decoded waypoints in metres and reported in the paper's units:
lengths in cells (``cell_size_m``), angles in degrees.  One row of the raw-term array is
``[length, threat, yaw, pitch, height, coord]`` (see :data:`RAW_TERMS`); the paper's four terms are
``length``, ``threat``, ``chara = yaw + pitch + height`` and ``coord``, and the fitness (eq. 18) is
``w1 length + w2 threat + w3 chara + w4 coord``.  Every equation as implemented, and every reading
of an ambiguous one, is written down in ``docs/model.md``.

Two implementations give the same values (tested to 1e-9): :func:`raw_terms_numpy` (reference,
pure numpy, no loops over agents, UAVs, segments or zones) and the fused numba kernel in
:mod:`gcs_planner.model.kernels`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs_planner.model.encoding import Encoding
from gcs_planner.model.polygons import (EMPTY, PolygonSet, area_outside_m, points_inside, polygon_threat_terms,
                                        segment_exits_area)

RAW_TERMS = ("length", "threat", "yaw", "pitch", "height", "coord")
TERMS = ("length", "threat", "chara", "coord")  # eq. 18 order (the MP-GWO components)

SAMPLE_FRACTIONS = np.array([0.0, 0.25, 0.5, 0.75, 1.0])  # eq. 8: five points per segment
BAND_FRACTIONS = np.arange(1, 8) / 8.0  # inner points per segment where the height band is checked
THREAT_MIN_DIST_FRAC = 0.05  # distance to a zone axis floored at this fraction of the radius
THREAT_SCALE = 10.0  # the "10" of the flattened eq. 8, read as 10 r_i / d
CROSSING_PENALTY = 1.0e4  # per segment and zone it enters (closest point inside): the constraint (d)
HEIGHT_PENALTY = 1.0e3  # "inf" of eq. 14 made finite: cost per node out of the band [cells]
BAND_MARGIN_CELLS = 0.5  # the costs keep this extra clearance [cells] for the chord between samples
GRID_MAX_NODES = 513  # terrain resampled on at most this many nodes per axis for the cost


@dataclass(frozen=True, slots=True, kw_only=True)
class HeightGrid:
    """Terrain resampled on a regular grid, bilinear, clamped at the edges (used by the costs so
    the numpy path and the numba kernel read the same heights)."""

    x0_m: float  # west edge [m]
    y0_m: float  # south edge [m]
    dx_m: float  # node spacing east [m]
    dy_m: float  # node spacing north [m]
    values_m: np.ndarray  # (ny, nx) terrain height [m]

    def height_m(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Bilinear height at any same-shaped x, y [m]."""
        v = self.values_m
        ny, nx = v.shape
        fx = np.clip((np.asarray(x_m, dtype=float) - self.x0_m) / self.dx_m, 0.0, nx - 1.0)
        fy = np.clip((np.asarray(y_m, dtype=float) - self.y0_m) / self.dy_m, 0.0, ny - 1.0)
        i = np.minimum(fx.astype(np.intp), nx - 2)
        j = np.minimum(fy.astype(np.intp), ny - 2)
        tx = fx - i
        ty = fy - j
        return (v[j, i] * (1 - tx) * (1 - ty) + v[j, i + 1] * tx * (1 - ty)
                + v[j + 1, i] * (1 - tx) * ty + v[j + 1, i + 1] * tx * ty)


def sample_terrain(terrain, x_min_m: float, x_max_m: float, y_min_m: float, y_max_m: float,
                   spacing_m: float) -> HeightGrid:
    """Resample ``terrain.height_m`` on a grid covering the box (at most GRID_MAX_NODES per axis)."""
    nx = int(min(GRID_MAX_NODES, max(2, np.ceil((x_max_m - x_min_m) / spacing_m) + 1)))
    ny = int(min(GRID_MAX_NODES, max(2, np.ceil((y_max_m - y_min_m) / spacing_m) + 1)))
    xs = np.linspace(x_min_m, x_max_m, nx)
    ys = np.linspace(y_min_m, y_max_m, ny)
    if hasattr(terrain, "height_grid_m"):  # analytic terrain: a separable product
        vals = np.asarray(terrain.height_grid_m(xs, ys), dtype=float).reshape(ny, nx)
    else:
        gx, gy = np.meshgrid(xs, ys)
        vals = np.asarray(terrain.height_m(gx, gy), dtype=float).reshape(ny, nx)
    return HeightGrid(x0_m=float(x_min_m), y0_m=float(y_min_m), dx_m=float(xs[1] - xs[0]),
                      dy_m=float(ys[1] - ys[0]), values_m=np.ascontiguousarray(vals, dtype=np.float64))


@dataclass(frozen=True, slots=True, kw_only=True)
class CostModel:
    """Everything the fitness needs, precomputed from a scenario."""

    enc: Encoding
    nfz: np.ndarray  # (Z, 4) x_m, y_m, radius_m, height_m
    grid: HeightGrid
    box_m: tuple[float, float, float, float]  # x_min, x_max, y_min, y_max [m]
    alt_max_m: float  # z_max [m]
    clearance_m: float  # Δh [m] as used by the costs (the scenario's plus BAND_MARGIN_CELLS)
    yaw_max_deg: float  # ψ_max [deg]
    pitch_max_deg: float  # φ_max [deg]
    safety_distance_m: float  # δ_uav [m]
    cell_size_m: float  # length unit of the reported costs [m]
    weights: tuple[float, float, float, float]  # w1..w4 of eq. 18
    coord_penalty: float  # Q of eq. 17
    #: (T, 3) int64 (m, j, s) with m < j, lexicographic: the pair-segments whose UAVs can come
    #: within ``safety_distance_m`` for some row inside the decision bounds
    #: (:func:`pair_segment_candidates`); None = all pairs and segments
    pair_candidates: np.ndarray | None = None
    polygons: PolygonSet = EMPTY  # the polygonal-prism zones (model/polygons.py), beside the cylinders
    area: PolygonSet = EMPTY  # the operating area (0 or 1 ring): outside is forbidden
    #: ``polygons.track_candidates`` of (polygons, enc): which zones each segment can reach (the
    #: fused kernel's filter; None: computed when needed)
    poly_track: tuple | None = None

    # ---------------------------------------------------------------- helpers
    def node_violation_m(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Height above the clearance floor h = z - z_min(x, y) - Δh [m] and the band violation
        max(0, -h) + max(0, z - z_max) + distance outside the x/y box [m], same shape as x."""
        h = z - self.grid.height_m(x, y) - self.clearance_m
        x0, x1, y0, y1 = self.box_m
        viol = (np.maximum(0.0, -h) + np.maximum(0.0, z - self.alt_max_m)
                + np.maximum(0.0, x0 - x) + np.maximum(0.0, x - x1)
                + np.maximum(0.0, y0 - y) + np.maximum(0.0, y - y1))
        return h, viol

    def in_zone(self, p: np.ndarray) -> np.ndarray:
        """(..., 3) points -> (...) True where strictly inside some no-fly cylinder or polygon
        prism, or outside the operating area."""
        out = np.zeros(p.shape[:-1], dtype=bool)
        if self.nfz.shape[0]:
            d2 = (p[..., None, 0] - self.nfz[:, 0]) ** 2 + (p[..., None, 1] - self.nfz[:, 1]) ** 2
            out |= np.any((d2 < self.nfz[:, 2] ** 2) & (p[..., None, 2] < self.nfz[:, 3]), axis=-1)
        if self.polygons.n:
            out |= points_inside(p, self.polygons).any(axis=-1)
        if self.area.n:
            out |= area_outside_m(p, self.area) > 0
        return out


def raw_terms_numpy(model: CostModel, X: np.ndarray) -> np.ndarray:
    """Reference implementation: X (n_agents, dim) -> (n_agents, 6) raw terms (:data:`RAW_TERMS`),
    each summed over UAVs."""
    enc = model.enc
    cell = model.cell_size_m
    X = np.atleast_2d(np.asarray(X, dtype=float))
    n = X.shape[0]
    wp = enc.decode(X)  # (n, M, N, 3)
    lat, z = enc.local(X)  # (n, M, N)
    A = wp[:, :, :-1, :]
    seg = wp[:, :, 1:, :] - A  # (n, M, S, 3)
    ls = np.sqrt(np.sum(seg * seg, axis=3))  # (n, M, S) [m]
    out = np.zeros((n, 6))
    out[:, 0] = ls.sum(axis=(1, 2)) / cell

    # flight characteristics: yaw / pitch excess [deg] (eq. 9-12), local frame
    step = enc.step_x_m[None, :, None]
    dlat = np.diff(lat, axis=2)
    dz = np.diff(z, axis=2)
    yaw = np.degrees(np.arctan(np.abs(dlat) / step))
    pitch = np.degrees(np.arctan(np.abs(dz) / np.hypot(step, dlat)))
    out[:, 2] = np.maximum(0.0, yaw - model.yaw_max_deg).sum(axis=(1, 2))
    out[:, 3] = np.maximum(0.0, pitch - model.pitch_max_deg).sum(axis=(1, 2))

    # height (eq. 13-14): (z - z_min - Δh) at the D nodes inside the band, a large finite penalty
    # outside; the band is also checked (penalty only) at seven inner points per segment
    inner = wp[:, :, 1:-1, :]
    h, viol = model.node_violation_m(inner[..., 0], inner[..., 1], inner[..., 2])
    node_cost = np.where(viol > 0, HEIGHT_PENALTY * (1.0 + viol / cell), h / cell)
    mid = A[:, :, :, None, :] + BAND_FRACTIONS[None, None, None, :, None] * seg[:, :, :, None, :]
    _, vmid = model.node_violation_m(mid[..., 0], mid[..., 1], mid[..., 2])
    mid_cost = np.where(vmid > 0, HEIGHT_PENALTY * (1.0 + vmid / cell), 0.0)
    out[:, 4] = node_cost.sum(axis=(1, 2)) + mid_cost.sum(axis=(1, 2, 3))

    # threat (eq. 8): five points per segment plus the segment's closest point to each zone axis
    Z = model.nfz.shape[0]
    if Z:
        cx, cy, r, top = (model.nfz[:, k] for k in range(4))
        P = A[:, :, :, None, :] + SAMPLE_FRACTIONS[None, None, None, :, None] * seg[:, :, :, None, :]
        dx = P[..., None, 0] - cx
        dy = P[..., None, 1] - cy
        d = np.sqrt(dx * dx + dy * dy)  # (n, M, S, 5, Z)
        inside = (d < r) & (P[..., None, 2] < top)
        g = np.where(inside, THREAT_SCALE * r / np.maximum(d, THREAT_MIN_DIST_FRAC * r), 0.0).sum(axis=(3, 4))
        sx = seg[..., 0, None]
        sy = seg[..., 1, None]
        s2 = sx * sx + sy * sy
        ax = cx - A[..., 0, None]
        ay = cy - A[..., 1, None]
        t = np.clip((ax * sx + ay * sy) / np.where(s2 > 0, s2, 1.0), 0.0, 1.0)  # (n, M, S, Z)
        ex = ax - t * sx
        ey = ay - t * sy
        dc = np.sqrt(ex * ex + ey * ey)
        zc = A[..., 2, None] + t * seg[..., 2, None]
        hit = (dc < r) & (zc < top)
        gc = np.where(hit, THREAT_SCALE * r / np.maximum(dc, THREAT_MIN_DIST_FRAC * r), 0.0).sum(axis=3)
        out[:, 1] = (ls / cell / 5.0 * (g + gc)).sum(axis=(1, 2)) + CROSSING_PENALTY * hit.sum(axis=(1, 2, 3))
    if model.polygons.n:  # prisms: the same reading with depth against R_k (docs/model.md)
        gp, crossed = polygon_threat_terms(A.reshape(-1, 3), seg.reshape(-1, 3), model.polygons,
                                           fractions=SAMPLE_FRACTIONS, scale=THREAT_SCALE,
                                           min_frac=THREAT_MIN_DIST_FRAC)
        out[:, 1] += ((ls.reshape(-1) / cell / 5.0 * gp).reshape(n, -1).sum(axis=1)
                      + CROSSING_PENALTY * crossed.reshape(n, -1).sum(axis=1))
    if model.area.n:  # outside the operating area: the band penalty at the same points, a crossing per exit
        on = area_outside_m(inner, model.area)
        om = area_outside_m(mid, model.area)
        out[:, 4] += (np.where(on > 0, HEIGHT_PENALTY * (1.0 + on / cell), 0.0).sum(axis=(1, 2))
                      + np.where(om > 0, HEIGHT_PENALTY * (1.0 + om / cell), 0.0).sum(axis=(1, 2, 3)))
        out[:, 1] += CROSSING_PENALTY * segment_exits_area(A, wp[:, :, 1:, :], model.area).sum(axis=(1, 2))

    # coordination (eq. 16-17): Q per pair and segment closer than δ at the same time, along the
    # continuous timed segments (closed-form minimum of the relative motion)
    M = enc.n_uav
    if M > 1:
        iu, ju = np.triu_indices(M, 1)
        rel = wp[:, iu] - wp[:, ju]  # (n, P, N, 3)
        r0 = rel[:, :, :-1]
        dr = rel[:, :, 1:] - r0
        dd = np.sum(dr * dr, axis=3)
        u = np.clip(-np.sum(r0 * dr, axis=3) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
        cl = r0 + u[..., None] * dr
        dmin = np.sqrt(np.sum(cl * cl, axis=3))
        delta = model.safety_distance_m
        hit = dmin < delta
        out[:, 5] = np.where(hit, model.coord_penalty * (1.0 + (delta - dmin) / delta), 0.0).sum(axis=(1, 2))
    return out


PAIR_BOUND_MARGIN_M = 1.0e-3  # slack of the pair pruning against rounding of the decoded positions [m]


def node_boxes(enc: Encoding) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where each node can be for a row inside the decision bounds: ``centre`` (M, N, 2) ENU [m]
    (the node at lateral offset 0), ``half_lat`` (M, N) [m] (|lateral offset| <= k V_y,max t_s at
    node k, 0 at start and goal), ``z_lo``, ``z_hi`` (M, N) [m] (z_0 +- k dz_max; start and goal
    exact).  Node k lies on the lateral segment ``centre +- half_lat * lateral_unit``."""
    M, N = enc.n_uav, enc.n_nodes
    k = np.arange(N, dtype=float)
    centre = enc.starts_m[:, None, :2] + (k[None, :] * enc.step_x_m[:, None])[..., None] * enc.along_unit[:, None, :]
    centre[:, -1] = enc.goals_m[:, :2]
    half = k[None, :] * (enc.vy_max_mps * enc.t_s)[:, None]
    half[:, 0] = half[:, -1] = 0.0
    dz = k[None, :] * enc.dz_max_m[:, None]
    z_lo = enc.starts_m[:, 2, None] - dz
    z_hi = enc.starts_m[:, 2, None] + dz
    z_lo[:, -1] = z_hi[:, -1] = enc.goals_m[:, 2]
    assert centre.shape == (M, N, 2)
    return centre, half, z_lo, z_hi


def pair_segment_candidates(enc: Encoding, safety_distance_m: float) -> np.ndarray:
    """(T, 3) int64 rows (m, j, s), m < j, in lexicographic order: every pair-segment that can
    score in the coordination term for some row inside the decision bounds.

    Exact pruning by separating axes: over segment s the relative position of m and j is a convex
    combination of the relative positions at nodes s and s + 1, each in a set known from the bounds
    (:func:`node_boxes`).  If the projection of both sets on one axis (east, north, m's or j's
    track direction, up) stays at least ``safety_distance_m`` (+ ``PAIR_BOUND_MARGIN_M``) away
    from 0 on the same side, the distance stays >= the safety distance for the whole segment and
    the term is exactly 0.  For a formation translated along parallel tracks the along-track axis
    separates every pair whose slots differ along the track by more than the safety distance, so
    the list grows with the fleet, not with its pairs."""
    M, N = enc.n_uav, enc.n_nodes
    if M < 2:
        return np.zeros((0, 3), dtype=np.int64)
    centre, half, z_lo, z_hi = node_boxes(enc)
    iu, ju = np.triu_indices(M, 1)
    lim = float(safety_distance_m) + PAIR_BOUND_MARGIN_M
    axes = np.stack([np.broadcast_to([1.0, 0.0], (iu.size, 2)), np.broadcast_to([0.0, 1.0], (iu.size, 2)),
                     enc.along_unit[iu], enc.along_unit[ju]], axis=1)  # (P, 4, 2)
    lu = enc.lateral_unit
    sep = np.zeros((iu.size, N - 1), dtype=bool)
    for a in range(axes.shape[1]):
        ax = axes[:, a, None, :]  # (P, 1, 2)
        ci = np.sum(centre[iu] * ax, axis=2)  # (P, N)
        cj = np.sum(centre[ju] * ax, axis=2)
        spread = (half[iu] * np.abs(np.sum(lu[iu][:, None, :] * ax, axis=2))
                  + half[ju] * np.abs(np.sum(lu[ju][:, None, :] * ax, axis=2)))
        lo = ci - cj - spread  # (P, N) relative projection interval per node
        hi = ci - cj + spread
        seg_lo = np.minimum(lo[:, :-1], lo[:, 1:])
        seg_hi = np.maximum(hi[:, :-1], hi[:, 1:])
        sep |= (seg_lo >= lim) | (seg_hi <= -lim)
    lo = z_lo[iu] - z_hi[ju]
    hi = z_hi[iu] - z_lo[ju]
    sep |= (np.minimum(lo[:, :-1], lo[:, 1:]) >= lim) | (np.maximum(hi[:, :-1], hi[:, 1:]) <= -lim)
    p, s = np.nonzero(~sep)  # row-major: lexicographic in (pair, segment), pairs in triu order
    return np.ascontiguousarray(np.stack([iu[p], ju[p], s], axis=1).astype(np.int64))


def combine(raw: np.ndarray) -> np.ndarray:
    """(n, 6) raw terms -> (n, 4) [length, threat, chara, coord]."""
    out = np.empty((raw.shape[0], 4))
    out[:, 0] = raw[:, 0]
    out[:, 1] = raw[:, 1]
    np.add(raw[:, 2], raw[:, 3], out=out[:, 2])  # chara = (yaw + pitch) + height, in that order
    out[:, 2] += raw[:, 4]
    out[:, 3] = raw[:, 5]
    return out


def weighted(model: CostModel, comps: np.ndarray) -> np.ndarray:
    """(n, 4) components -> (n,) fitness of eq. 18."""
    return comps @ np.asarray(model.weights, dtype=float)


def node_violations(model: CostModel, X: np.ndarray) -> np.ndarray:
    """(n_agents, M, D) True where an intermediate node violates a constraint: inside a no-fly
    zone or outside the height / x-y band (used by the MP-GWO repair)."""
    wp = model.enc.decode(X)[:, :, 1:-1, :]
    _, viol = model.node_violation_m(wp[..., 0], wp[..., 1], wp[..., 2])
    return (viol > 0) | model.in_zone(wp)
