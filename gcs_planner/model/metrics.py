"""Exact metrics of any timed multi-UAV path (the paper's Tables 2-3 and the constraint checks).

Input: waypoints (M, N, 3) ENU [m] with shared node times (N,) [s].  Unlike the costs (five samples
per segment), these are proofs:

* no-fly-zone crossings: exact segment-versus-vertical-cylinder test (2-D segment-circle
  intersection interval, then the segment's height over that interval against the top), each
  listed with how deep it reaches into the circle (``nfz_crossing_list``), and the
  exact segment-versus-polygonal-prism test (``model.polygons.segment_polygon_hits``: the
  sub-intervals between the edge crossings, each inside or outside, heights against the floor
  and the ceiling); leaving the operating area (``area_exits``) likewise;
* conflicts: minimum distance between two UAVs along the continuous timed segments (within one
  common time interval the relative motion is linear: the closed-form minimum of a quadratic);
* terrain clearance: sampled densely along every segment (every ``sample_step_m``);
* altitude, yaw and pitch (relative to each UAV's start -> goal direction, as in the model) and leg
  speeds against the limits.

Everything returns plain Python (JSON-able) values.  Vectorized over UAVs, segments and zones.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gcs_planner.model.polygons import EMPTY, PolygonSet, segment_exits_area, segment_polygon_hits, signed_distance_m

EPS = 1e-9  # tolerance on limits [m, deg, m/s]
MAX_SAMPLES_PER_SEGMENT = 4096


def segment_cylinder_hits(a_m: np.ndarray, b_m: np.ndarray, nfz: np.ndarray) -> np.ndarray:
    """Exact test of segments against vertical cylinders (from the ground up to their top).

    a_m, b_m (..., 3) segment ends [m]; nfz (Z, 4) x_m, y_m, radius_m, height_m.
    Returns (..., Z) True where the segment passes through the open interior of the cylinder
    (a segment tangent to the wall or running exactly at the top height is not a crossing).
    """
    a = np.asarray(a_m, dtype=float)[..., None, :]
    b = np.asarray(b_m, dtype=float)[..., None, :]
    nfz = np.asarray(nfz, dtype=float).reshape(-1, 4)
    s = b - a
    px = a[..., 0] - nfz[:, 0]
    py = a[..., 1] - nfz[:, 1]
    qa = s[..., 0] ** 2 + s[..., 1] ** 2
    qb = 2.0 * (px * s[..., 0] + py * s[..., 1])
    qc = px * px + py * py - nfz[:, 2] ** 2
    disc = qb * qb - 4.0 * qa * qc
    vertical = qa <= 1e-18
    with np.errstate(invalid="ignore", divide="ignore"):
        sq = np.sqrt(np.maximum(disc, 0.0))
        t1 = np.where(vertical, 0.0, (-qb - sq) / (2.0 * np.where(vertical, 1.0, qa)))
        t2 = np.where(vertical, 1.0, (-qb + sq) / (2.0 * np.where(vertical, 1.0, qa)))
    lo = np.maximum(t1, 0.0)
    hi = np.minimum(t2, 1.0)
    horiz = np.where(vertical, qc < 0.0, (disc > 0.0) & (lo < hi))
    z_lo = a[..., 2] + lo * s[..., 2]
    z_hi = a[..., 2] + hi * s[..., 2]
    return horiz & (np.minimum(z_lo, z_hi) < nfz[:, 3])


def segment_zone_depth_m(a_m: np.ndarray, b_m: np.ndarray, nfz: np.ndarray) -> np.ndarray:
    """How far segments reach into vertical cylinders, horizontally: radius minus the 2-D distance
    from the zone's axis to the segment [m] (positive inside the circle).

    a_m, b_m (..., 3) (or (..., 2)) segment ends [m]; nfz (Z, 4).  Returns (..., Z)."""
    a = np.asarray(a_m, dtype=float)[..., None, :2]
    b = np.asarray(b_m, dtype=float)[..., None, :2]
    nfz = np.asarray(nfz, dtype=float).reshape(-1, 4)
    s = b - a
    e = nfz[:, :2] - a
    ss = np.sum(s * s, axis=-1)
    t = np.clip(np.sum(e * s, axis=-1) / np.where(ss > 0, ss, 1.0), 0.0, 1.0)
    d = e - t[..., None] * s
    return nfz[:, 2] - np.sqrt(np.sum(d * d, axis=-1))


def pairwise_min_distance(waypoints_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum distance of every UAV pair within every common time interval.

    waypoints (M, N, 3) with shared node times.  Returns (i, j, dmin) with i, j (P,) the pair
    indices (i < j) and dmin (P, N-1) [m] the exact minimum of |p_i(t) - p_j(t)| over each interval.
    """
    wp = np.asarray(waypoints_m, dtype=float)
    iu, ju = np.triu_indices(wp.shape[0], 1)
    rel = wp[iu] - wp[ju]  # (P, N, 3)
    r0 = rel[:, :-1]
    dr = rel[:, 1:] - r0
    dd = np.sum(dr * dr, axis=2)
    u = np.clip(-np.sum(r0 * dr, axis=2) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    c = r0 + u[..., None] * dr
    return iu, ju, np.sqrt(np.sum(c * c, axis=2))


def evaluate_metrics(
    waypoints_m: np.ndarray,
    times_s: np.ndarray,
    *,
    nfz: np.ndarray,
    terrain=None,
    clearance_m: float = 0.0,
    alt_max_m: float = float("inf"),
    yaw_max_deg: float = 90.0,
    pitch_max_deg: float = 90.0,
    safety_distance_m: float = 0.0,
    speed_min_mps: float = 0.0,
    speed_max_mps: float = float("inf"),
    cell_size_m: float = 1.0,
    sample_step_m: float | None = None,
    polygons: PolygonSet = EMPTY,
    area: PolygonSet = EMPTY,
) -> dict[str, Any]:
    """All metrics of one multi-UAV path.

    waypoints (M, N, 3) ENU [m]; times (N,) [s]; nfz (Z, 4); ``terrain`` has ``height_m(x, y)``
    (None: flat at 0).  Terrain clearance is sampled every ``sample_step_m`` (default one cell).
    ``polygons`` the polygonal-prism zones, ``area`` the operating area
    (:mod:`gcs_planner.model.polygons`; empty: none).  ``nfz_crossings`` counts the (UAV,
    segment, zone) crossings of cylinders and prisms together; ``nfz_zones_entered`` indexes the
    cylinders, ``polygon_zones_entered`` the prisms.
    """
    wp = np.asarray(waypoints_m, dtype=float)
    t = np.asarray(times_s, dtype=float)
    nfz = np.asarray(nfz, dtype=float).reshape(-1, 4)
    M, N, _ = wp.shape
    A = wp[:, :-1]
    B = wp[:, 1:]
    seg = B - A
    seg_len = np.linalg.norm(seg, axis=2)  # (M, S)
    length = seg_len.sum(axis=1)

    # no-fly zones
    hits = segment_cylinder_hits(A, B, nfz) if nfz.shape[0] else np.zeros((M, N - 1, 0), dtype=bool)
    phits = segment_polygon_hits(A, B, polygons)  # (M, S, P)
    crossings_per_uav = hits.sum(axis=(1, 2)) + phits.sum(axis=(1, 2))
    zones_entered = [sorted(set(np.nonzero(hits[m])[1].tolist())) for m in range(M)]
    polygons_entered = [sorted(set(np.nonzero(phits[m])[1].tolist())) for m in range(M)]
    exits = segment_exits_area(A, B, area)  # (M, S)
    crossing_list = []
    if hits.any():
        h_m, h_s, h_z = np.nonzero(hits)
        depth = segment_zone_depth_m(A[h_m, h_s], B[h_m, h_s], nfz)[np.arange(h_m.size), h_z]
        crossing_list = [{"uav": int(m), "segment": int(s), "zone": int(z), "depth_m": float(d),
                          "radius_m": float(nfz[z, 2])} for m, s, z, d in zip(h_m, h_s, h_z, depth)]
    if phits.any():  # polygon prisms: depth = deepest of 33 samples along the segment, inside the polygon
        p_m, p_s, p_z = np.nonzero(phits)
        f = np.linspace(0.0, 1.0, 33)
        pts = A[p_m, p_s, None, :2] + f[None, :, None] * (B[p_m, p_s, None, :2] - A[p_m, p_s, None, :2])
        sd = signed_distance_m(pts.reshape(-1, 2), polygons).reshape(p_m.size, f.size, -1)
        depth = np.maximum(-sd[np.arange(p_m.size), :, p_z].min(axis=1), 0.0)
        crossing_list += [{"uav": int(m), "segment": int(s), "zone": int(z), "polygon": True, "depth_m": float(d),
                           "radius_m": float("nan")} for m, s, z, d in zip(p_m, p_s, p_z, depth)]

    # conflicts along the continuous segments
    if M > 1:
        iu, ju, dmin = pairwise_min_distance(wp)
        bad = dmin < safety_distance_m
        k_pair, k_seg = np.nonzero(bad)
        conflict_list = [
            {"uav_a": int(iu[p]), "uav_b": int(ju[p]), "segment": int(s), "t0_s": float(t[s]),
             "min_distance_m": float(dmin[p, s])} for p, s in zip(k_pair, k_seg)
        ]
        conflicts_per_uav = np.zeros(M, dtype=int)
        np.add.at(conflicts_per_uav, iu[k_pair], 1)
        np.add.at(conflicts_per_uav, ju[k_pair], 1)
        min_sep = float(dmin.min())
        n_conflicts = int(bad.sum())
        n_conflict_pairs = int(np.any(bad, axis=1).sum())
    else:
        conflict_list, conflicts_per_uav, min_sep, n_conflicts, n_conflict_pairs = [], np.zeros(M, int), float("inf"), 0, 0

    # terrain clearance, sampled densely
    step = float(sample_step_m or cell_size_m)
    k = int(np.clip(np.ceil(seg_len.max() / step) if seg_len.size else 1, 1, MAX_SAMPLES_PER_SEGMENT))
    f = np.linspace(0.0, 1.0, k + 1)
    P = A[:, :, None, :] + f[None, None, :, None] * seg[:, :, None, :]  # (M, S, k+1, 3)
    ground = np.zeros(P.shape[:3]) if terrain is None else np.asarray(terrain.height_m(P[..., 0], P[..., 1]), float)
    above = P[..., 2] - ground
    clear_bad = np.any(above < clearance_m - EPS, axis=2)  # (M, S)
    ground_bad = np.any(above < -EPS, axis=2)
    alt_bad = wp[..., 2] > alt_max_m + EPS  # nodes (segments are linear: nodes bound them)

    # yaw / pitch relative to each UAV's start -> goal direction
    d = wp[:, -1, :2] - wp[:, 0, :2]
    nrm = np.linalg.norm(d, axis=1, keepdims=True)
    u = np.where(nrm > 0, d / np.where(nrm > 0, nrm, 1.0), np.array([1.0, 0.0]))
    along = np.einsum("msk,mk->ms", seg[..., :2], u)
    lateral = seg[..., 1] * u[:, None, 0] - seg[..., 0] * u[:, None, 1]
    yaw = np.degrees(np.arctan2(np.abs(lateral), along))
    horiz = np.hypot(seg[..., 0], seg[..., 1])
    pitch = np.degrees(np.arctan2(np.abs(seg[..., 2]), horiz))
    dt = np.diff(t)
    speed = seg_len / dt[None, :]
    speed_bad = (speed > speed_max_mps + EPS) | (speed < speed_min_mps - EPS)

    n_cross = int(crossings_per_uav.sum())
    out: dict[str, Any] = {
        "n_uav": int(M),
        "n_nodes": int(N),
        "path_length_m": length.tolist(),
        "path_length_total_m": float(length.sum()),
        "path_length_mean_m": float(length.mean()),
        "path_length_mean_cells": float(length.mean() / cell_size_m),
        "nfz_crossings": n_cross,
        "nfz_crossings_per_uav": crossings_per_uav.astype(int).tolist(),
        "nfz_zones_entered": zones_entered,
        "polygon_crossings": int(phits.sum()),
        "polygon_zones_entered": polygons_entered,
        "area_exits": int(exits.sum()),
        "area_exits_per_uav": exits.sum(axis=1).astype(int).tolist(),
        "nfz_crossing_list": crossing_list[:50],
        "conflicts": n_conflicts,
        "conflict_pairs": n_conflict_pairs,
        "conflicts_per_uav": conflicts_per_uav.astype(int).tolist(),
        "conflict_list": conflict_list[:50],
        "min_separation_m": min_sep,
        "terrain_violations": int(clear_bad.sum()),
        "terrain_violations_per_uav": clear_bad.sum(axis=1).astype(int).tolist(),
        "ground_collisions": int(ground_bad.sum()),
        "min_clearance_m": float(above.min()),
        "altitude_violations": int(alt_bad.sum()),
        "altitude_violations_per_uav": alt_bad.sum(axis=1).astype(int).tolist(),
        "yaw_violations": int((yaw > yaw_max_deg + EPS).sum()),
        "yaw_violations_per_uav": (yaw > yaw_max_deg + EPS).sum(axis=1).astype(int).tolist(),
        "pitch_violations": int((pitch > pitch_max_deg + EPS).sum()),
        "pitch_violations_per_uav": (pitch > pitch_max_deg + EPS).sum(axis=1).astype(int).tolist(),
        "max_yaw_deg": float(yaw.max()),
        "max_pitch_deg": float(pitch.max()),
        "speed_violations": int(speed_bad.sum()),
        "leg_speed_min_mps": float(speed.min()),
        "leg_speed_max_mps": float(speed.max()),
        "arrival_time_s": float(t[-1] - t[0]),
        "feasible": bool(n_cross == 0 and n_conflicts == 0 and not exits.any()),
    }
    out["constraints_ok"] = bool(
        out["feasible"] and out["terrain_violations"] == 0 and out["altitude_violations"] == 0
        and out["yaw_violations"] == 0 and out["pitch_violations"] == 0
    )
    return out
