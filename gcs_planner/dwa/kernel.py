"""Fused numba kernel for the DWA: rollout + obstacle / zone / path terms in one pass per sample.

Same values as the numpy path of :func:`gcs_planner.dwa.raw_terms` (to rounding; tested), without
the (samples x steps x obstacles) temporaries: about ten times faster.  Serial on purpose (the
machine is shared; see ``gcs_planner.model.kernels``).  Compiled lazily on first use and cached
on disk (``cache=True``).

The rollout is the plant's own recursion (:func:`gcs_planner.dwa.vehicle_model.step` under a constant
command): the velocity error keeps its direction, its magnitude shrinks by
``dt * min(|e| / tau, a_max)`` per step (horizontal and vertical separately), and the position
integrates the mean of old and new velocity.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
from numba import njit
from numba.core import config as _numba_config

from gcs_planner.model import kernels as _model_kernels
from gcs_planner.optimize.numba_cache import configure as _configure_numba_cache

_configure_numba_cache()  # before the first @njit: cache in the user's folder, not the package
#: the model's polygon test (``model.kernels.point_in``), as numba's dispatcher
point_in = getattr(_model_kernels.point_in, "dispatcher", _model_kernels.point_in)
# numba keys a cached kernel on its own file only: this module's kernels call point_in of
# model/kernels.py, so they cache in a folder named after that file's source too (else, after a
# change there, they would keep running its old code); restored after the last @njit below
_CACHE_BASE = str(_numba_config.CACHE_DIR)
_numba_config.CACHE_DIR = str(Path(_CACHE_BASE) / (
    "model-" + hashlib.sha1(Path(_model_kernels.__file__).read_bytes()).hexdigest()[:12]))


@njit(cache=True, error_model="numpy")
def raw_terms_kernel(p0, v0, cmds, a_h, a_z, tau, dt, n, obs_p0, obs_v, r_eff2, soft, zones, ks, ref_pts,
                     seg_a, seg_b, traj, pe, pstart, pfloor, pceil, pnear, radius):
    """Per sample s (S = cmds.shape[0]): fills traj[s] (n+1, 3) and returns
    (ttc (S,) [s] or inf, hit (S,) int index of the obstacle of that first conflict or -1,
    clearance (S,) sum over obstacles of the soft intrusion [m] >= 0, worst_gap (S,) smallest zone-wall gap [m] or inf,
    track (S,) mean cross-track at steps ks [m], sync (S,) mean distance to ref_pts at steps ks [m]).

    obs_p0, obs_v (K, 3): obstacle positions / velocities; r_eff2 (K, n+1): squared conflict radius
    per step; soft (K,): clearance radius.  zones (Z, 4): x, y, radius + vehicle radius, top.
    ks (T',) int steps for the path terms; ref_pts (T', 3); seg_a, seg_b (G, 3) path legs.
    pe, pstart, pfloor, pceil: polygon prisms (``model.polygons.PolygonSet`` arrays); pnear (P',)
    the ones to test; their gap is the signed distance to the boundary minus ``radius`` [m].
    """
    s_n = cmds.shape[0]
    k_n = obs_p0.shape[0]
    z_n = zones.shape[0]
    g_n = seg_a.shape[0]
    t_n = ks.shape[0]
    ttc = np.full(s_n, np.inf)
    hit = np.full(s_n, -1, dtype=np.int64)
    clear = np.zeros(s_n)
    worst = np.full(s_n, np.inf)
    track = np.zeros(s_n)
    sync = np.zeros(s_n)
    min_d2 = np.empty(k_n)
    seg_l2 = np.empty(g_n)
    for g in range(g_n):
        dx = seg_b[g, 0] - seg_a[g, 0]
        dy = seg_b[g, 1] - seg_a[g, 1]
        dz = seg_b[g, 2] - seg_a[g, 2]
        seg_l2[g] = max(dx * dx + dy * dy + dz * dz, 1e-12)
    decay = 1.0 - dt / tau
    for s in range(s_n):
        cx, cy, cz = cmds[s, 0], cmds[s, 1], cmds[s, 2]
        ex, ey, ez = cx - v0[0], cy - v0[1], cz - v0[2]
        eh = math.sqrt(ex * ex + ey * ey)
        inv = 1.0 / max(eh, 1e-12)
        ux, uy = ex * inv, ey * inv
        uz = 1.0 if ez > 0 else (-1.0 if ez < 0 else 0.0)
        ezm = abs(ez)
        x, y, z = p0[0], p0[1], p0[2]
        vx, vy, vz = v0[0], v0[1], v0[2]
        traj[s, 0, 0] = x
        traj[s, 0, 1] = y
        traj[s, 0, 2] = z
        for j in range(k_n):
            min_d2[j] = np.inf
        hit_k = -1
        hit_j = -1
        kk = 0
        for k in range(n + 1):
            if k > 0:
                # plant step: error magnitudes shrink (linear while saturated, then geometric)
                if eh / tau > a_h:
                    eh = max(eh - a_h * dt, 0.0)
                else:
                    eh = eh * decay if dt < tau else 0.0
                if ezm / tau > a_z:
                    ezm = max(ezm - a_z * dt, 0.0)
                else:
                    ezm = ezm * decay if dt < tau else 0.0
                nvx, nvy, nvz = cx - eh * ux, cy - eh * uy, cz - ezm * uz
                x += 0.5 * (vx + nvx) * dt
                y += 0.5 * (vy + nvy) * dt
                z += 0.5 * (vz + nvz) * dt
                vx, vy, vz = nvx, nvy, nvz
                traj[s, k, 0] = x
                traj[s, k, 1] = y
                traj[s, k, 2] = z
            t = k * dt
            for j in range(k_n):
                dx = x - (obs_p0[j, 0] + obs_v[j, 0] * t)
                dy = y - (obs_p0[j, 1] + obs_v[j, 1] * t)
                dz = z - (obs_p0[j, 2] + obs_v[j, 2] * t)
                d2 = dx * dx + dy * dy + dz * dz
                if d2 < min_d2[j]:
                    min_d2[j] = d2
                if hit_k < 0 and d2 < r_eff2[j, k]:
                    hit_k = k
                    hit_j = j
            for j in range(z_n):
                if z < zones[j, 3]:
                    gap = math.hypot(x - zones[j, 0], y - zones[j, 1]) - zones[j, 2]
                    if gap < worst[s]:
                        worst[s] = gap
            for q in range(pnear.shape[0]):
                j = pnear[q]
                if z > pfloor[j] and z < pceil[j]:
                    inside, d = point_in(pe, pstart[j], pstart[j + 1], x, y)
                    gap = (-d if inside else d) - radius
                    if gap < worst[s]:
                        worst[s] = gap
            if kk < t_n and ks[kk] == k:
                dx = x - ref_pts[kk, 0]
                dy = y - ref_pts[kk, 1]
                dz = z - ref_pts[kk, 2]
                sync[s] += math.sqrt(dx * dx + dy * dy + dz * dz)
                best = np.inf
                for g in range(g_n):
                    ax, ay, az = x - seg_a[g, 0], y - seg_a[g, 1], z - seg_a[g, 2]
                    bx, by, bz = seg_b[g, 0] - seg_a[g, 0], seg_b[g, 1] - seg_a[g, 1], seg_b[g, 2] - seg_a[g, 2]
                    u = min(max((ax * bx + ay * by + az * bz) / seg_l2[g], 0.0), 1.0)
                    ax -= u * bx
                    ay -= u * by
                    az -= u * bz
                    d2 = ax * ax + ay * ay + az * az
                    if d2 < best:
                        best = d2
                track[s] += math.sqrt(best)
                kk += 1
        if hit_k >= 0:
            ttc[s] = hit_k * dt
            hit[s] = hit_j
        c = 0.0
        for j in range(k_n):
            c += max(0.0, soft[j] - math.sqrt(min_d2[j]))
        clear[s] = c
        if t_n > 0:
            sync[s] /= t_n
            track[s] /= t_n
    return ttc, hit, clear, worst, track, sync


_numba_config.CACHE_DIR = _CACHE_BASE  # after the last @njit of this module
