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


@njit(cache=True, error_model="numpy", fastmath=True,
      aot="f8[:,::1](f8[:,::1], f8[:,::1], f8[:,::1], f8[:,::1], f8[:,::1], f8[::1], f8, f8[:,::1], f8[:,::1], "
          "f8, f8, f8, f8, f8[::1], f8, f8, f8, f8, f8, f8, f8, b1, i8[:,::1], f8[::1])")
def raw_terms_kernel(X, S, G, au, lu, step, t_s, nfz, grid, gx0, gy0, gdx, gdy, box, zmax, clr,
                     yaw_max, pitch_max, delta, cell, Q, prune, pairs, hi):  # pragma: no cover - compiled
    """(n, 6) raw terms.  With ``prune`` the coordination term of a row inside the bounds
    ``|X| <= hi`` (dim,) sums only the pair-segments ``pairs`` (T, 3) int64 (m, j, s)
    (``costs.pair_segment_candidates``: exact there); without it, or for a row outside the
    bounds, it loops over all pairs and segments."""
    n = X.shape[0]
    M = S.shape[0]
    D = X.shape[1] // (2 * M)
    N = D + 2
    Z = nfz.shape[0]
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
                    h, viol = _violation(grid, gx0, gy0, gdx, gdy, bx0, bx1, by0, by1, zmax, clr, px, py, z)
                    if viol > 0:
                        hgt += HEIGHT_PENALTY * (1.0 + viol / cell)
                    else:
                        hgt += h / cell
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


def all_pair_segments(M: int, N: int) -> np.ndarray:
    """(M (M-1) / 2 * (N-1), 3) every (m, j, s), m < j, lexicographic: the unpruned list."""
    iu, ju = np.triu_indices(M, 1)
    s = np.tile(np.arange(N - 1), iu.size)
    return np.ascontiguousarray(np.stack([np.repeat(iu, N - 1), np.repeat(ju, N - 1), s], axis=1).astype(np.int64))


_NO_PAIRS = np.zeros((0, 3), dtype=np.int64)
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
        np.ascontiguousarray(enc.step_x_m), float(enc.t_s), *_geometry_args(model),
        float(model.yaw_max_deg), float(model.pitch_max_deg),
        float(model.safety_distance_m), float(model.cell_size_m), float(model.coord_penalty),
        prune, np.ascontiguousarray(pairs, dtype=np.int64), hi,
    )



@njit(cache=True, aot="Tuple((f8[::1], f8))(f8[::1], f8, i8, f8, f8[::1], f8[::1], f8[::1], f8[:,::1], f8, "
                      "f8[:,:,::1], f8, f8, f8[::1], f8, f8, f8)")
def lateral_dp_kernel(ygrid, step, D, dy_max, s_xy, au, lu, nfz, margin, others, delta, delta_soft, box, pen,
                      pen_soft, pen_pair):  # pragma: no cover
    """Dynamic programme over the lateral offsets of one UAV (the detour construction).

    ygrid (K,) candidate lateral offsets [m]; nodes n = 0..D+1 at along-track n * step [m], node 0
    and D+1 at offset 0; a transition may change the offset by at most ``dy_max`` [m] (yaw limit).
    Transition cost: horizontal segment length + ``pen`` for every no-fly zone (radius + margin)
    the segment passes through (exact 2-D closest distance) + ``pen_pair`` for every already planned
    UAV (``others`` (J, D+2, 2) ENU) horizontally closer than ``delta`` along the timed segment, or
    ``pen_soft`` if only closer than ``delta_soft`` + ``pen`` if the end node leaves the box.  With
    ``pen_pair < pen`` the programme prefers a horizontal conflict (which a height difference can
    still resolve) to a zone crossing (which nothing but a detour resolves).  Returns the offsets (D,) of the cheapest path and its cost.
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
          "f8, f8[::1], f8, f8)")
def node_violations_kernel(X, S, au, lu, step, t_s, nfz, grid, gx0, gy0, gdx, gdy, box, zmax,
                           clr):  # pragma: no cover - compiled
    """(n, M, D) True where an inner node is outside the height / x-y band or strictly inside a
    no-fly cylinder: ``costs.node_violations`` in one pass (same formulas, same booleans)."""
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
                out[a, m, k] = bad
    return out


def node_violations_numba(model: CostModel, X: np.ndarray) -> np.ndarray:
    """X (n_agents, dim) -> (n_agents, M, D) bool, the fused ``costs.node_violations``."""
    enc = model.enc
    X = np.ascontiguousarray(np.atleast_2d(X), dtype=np.float64)
    return node_violations_kernel(
        X, np.ascontiguousarray(enc.starts_m), np.ascontiguousarray(enc.along_unit),
        np.ascontiguousarray(enc.lateral_unit), np.ascontiguousarray(enc.step_x_m), float(enc.t_s),
        *_geometry_args(model))
