"""Repair of a planned row that ends with a no-fly-zone crossing or a conflict (issue 22).

The planner's stages (construction, optimizer, polish) minimise the fitness, in which a crossing
or a conflict is a large but finite penalty; now and then the best row keeps one (a 49 m wide
window between two zones that the construction's 94 m lateral grid steps over; two UAVs of a V
that share a lane 247.6 m apart against a 250 m safety distance, where 36 m of height would do).
This module finds those violations with the exact metrics and moves the nodes they touch:

* :func:`violations` lists them from :meth:`Problem.metrics` (the same exact checks the plan
  reports: ``nfz_crossing_list`` and ``conflict_list``), with how much each one misses by;
* :func:`separation_polish` is a local search aimed at them: for every violating segment, the
  lateral offset of each of its inner nodes on a fine grid over the yaw-feasible range, the
  segment and its neighbourhood shifted sideways, and (for the UAVs of a conflict and for low
  zones) the heights of those nodes raised or lowered by steps up to the band; one batch of
  candidates per round, evaluated by the fitness, the best few checked exactly, kept only if the
  violations go down (fewer, else shallower, else a lower fitness at the same count);
* :func:`describe` says which UAVs, zone and segment, and by how many metres;
* :func:`repair_row` is the planner's repair stage: the aimed search, then (if a violation is
  left) a bounded number of restarts of the planner's own stages that the caller passes in.

Pure: no I/O; the randomness is the caller's Generator (only for tie-free candidate order).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

LATERAL_GRID = 97  # candidate offsets per lateral move (spacing ~ 35 m over a 3.4 km range)
REFINE_GRID = 24  # and around the node's current offset, within +- REFINE_SPAN grid spacings
REFINE_SPAN = 2.0
HEIGHT_STEPS_M = (10.0, 20.0, 35.0, 50.0, 75.0, 110.0, 160.0, 230.0, 320.0)  # +- each
SHIFT_SPAN = 1  # a "stretch" move shifts the nodes within this many of the segment's ends
MAX_TARGETS = 8  # violations aimed at per round (the deepest first)
CHECK_BEST = 8  # candidates of a round checked with the exact metrics (lowest fitness first)
ROUNDS = 4  # rounds of separation_polish


@dataclass(frozen=True, slots=True, kw_only=True)
class Violation:
    """One crossing or conflict of a path set, from the exact metrics."""

    kind: str  # "crossing" (a segment enters a zone) or "conflict" (two UAVs too close)
    uavs: tuple[int, ...]  # 0-based UAV indices: (u,) for a crossing, (a, b) for a conflict
    segment: int  # 0-based segment (0 = start -> node 1, D = node D -> goal)
    zone: int  # 0-based index into the zones (scenario order) for a crossing; -1 for a conflict
    miss_m: float  # crossing: how deep the segment goes into the zone, horizontally [m];
    # conflict: the safety distance minus the closest approach [m]
    distance_m: float  # conflict: closest approach [m]; crossing: the zone's radius [m] (NaN: a polygon)
    polygon: bool = False  # a crossing of polygon zone ``zone`` (scenario order of ``nfz_polygon``)

    def as_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "uavs": list(self.uavs), "segment": self.segment, "zone": self.zone,
                "miss_m": self.miss_m, "distance_m": self.distance_m, "polygon": self.polygon}


def violations_of_metrics(met: dict[str, Any], safety_distance_m: float) -> list[Violation]:
    """The violations listed in a metrics dict (``evaluate_metrics``), deepest first."""
    out = [Violation(kind="crossing", uavs=(int(c["uav"]),), segment=int(c["segment"]), zone=int(c["zone"]),
                     miss_m=float(c["depth_m"]), distance_m=float(c["radius_m"]), polygon=bool(c.get("polygon", False)))
           for c in met.get("nfz_crossing_list", [])]
    out += [Violation(kind="conflict", uavs=(int(c["uav_a"]), int(c["uav_b"])), segment=int(c["segment"]),
                      zone=-1, miss_m=float(safety_distance_m - c["min_distance_m"]),
                      distance_m=float(c["min_distance_m"]))
            for c in met.get("conflict_list", [])]
    return sorted(out, key=lambda v: (v.kind != "crossing", -v.miss_m))


def violations(problem: Any, x: np.ndarray) -> tuple[list[Violation], dict[str, Any]]:
    """(violations, metrics) of row ``x`` (dim,) by the exact metrics of ``problem``."""
    met = problem.metrics(problem.decode(np.asarray(x, dtype=float)[None])[0])
    return violations_of_metrics(met, float(problem.model.safety_distance_m)), met


def severity(v: list[Violation]) -> tuple[int, int, float]:
    """Sort key of a violation list, lower is better: (crossings, conflicts, total miss [m])."""
    return (sum(1 for a in v if a.kind == "crossing"), sum(1 for a in v if a.kind == "conflict"),
            float(sum(a.miss_m for a in v)))


def describe(v: list[Violation], n_segments: int, sysids: tuple[int, ...] | None = None,
             limit: int = 3) -> str:
    """One line: which UAVs (by sysid, UAV i = sysid i + 1 unless ``sysids``), zone
    (``nfz[k]``, scenario order) and segment (1-based, of ``n_segments``), and by how much."""
    def sid(i: int) -> int:
        return sysids[i] if sysids else i + 1

    parts = []
    for a in v[:limit]:
        seg = f"segment {a.segment + 1} of {n_segments}"
        if a.kind == "crossing":
            name = f"nfz_polygon[{a.zone}]" if a.polygon else f"nfz[{a.zone}]"
            parts.append(f"sysid {sid(a.uavs[0])} enters {name} by {a.miss_m:.1f} m ({seg})")
        else:
            parts.append(f"sysid {sid(a.uavs[0])} and {sid(a.uavs[1])} pass {a.distance_m:.1f} m apart, "
                         f"{a.miss_m:.1f} m inside the safety distance ({seg})")
    more = f"; and {len(v) - limit} more" if len(v) > limit else ""
    return "; ".join(parts) + more


def _lateral_range(lat: np.ndarray, n: int, dy: float) -> tuple[float, float]:
    """Offsets of node n (inner) that keep both its segments within the yaw limit."""
    lo = max(lat[n - 1], lat[n + 1]) - dy
    hi = min(lat[n - 1], lat[n + 1]) + dy
    return lo, hi


def candidates(problem: Any, x: np.ndarray, targets: list[Violation]) -> np.ndarray:
    """Rows ``(k, dim)`` around ``x`` aimed at ``targets`` (see the module docstring), clipped."""
    enc = problem.enc
    D, N = enc.n_nodes_inner, enc.n_nodes
    lat0, z0 = enc.local(np.asarray(x, dtype=float)[None])
    lat0, z0 = lat0[0], z0[0]  # (M, N)
    dy_all = enc.vy_max_mps * enc.t_s * (1.0 - 1e-9)  # (M,) lateral step the yaw limit allows [m]
    lats: list[np.ndarray] = []
    zs: list[np.ndarray] = []
    moved: list[np.ndarray] = []  # (M, N) nodes moved sideways (their height follows the terrain)

    def push(u: int, nodes: list[int], lat_new: np.ndarray | None, dz: float = 0.0) -> None:
        L, Z = lat0.copy(), z0.copy()
        mv = np.zeros(L.shape, dtype=bool)
        if lat_new is not None:
            L[u, nodes] = lat_new
            mv[u, nodes] = True
        if dz:
            Z[u, nodes] += dz
        lats.append(L)
        zs.append(Z)
        moved.append(mv)

    seen: set[tuple[int, int, str]] = set()
    for v in targets:
        inner = [n for n in (v.segment, v.segment + 1) if 1 <= n <= D]
        for u in v.uavs:
            if (u, v.segment, v.kind) in seen:
                continue
            seen.add((u, v.segment, v.kind))
            dy = float(dy_all[u])
            lat = lat0[u]
            for n in inner:  # one node on a grid over its yaw-feasible range, finer near it
                lo, hi = _lateral_range(lat, n, dy)
                if hi <= lo:
                    continue
                near = REFINE_SPAN * (hi - lo) / (LATERAL_GRID - 1)
                for g in np.concatenate([np.linspace(lo, hi, LATERAL_GRID),
                                         np.clip(lat[n] + np.linspace(-near, near, REFINE_GRID), lo, hi)]):
                    push(u, [n], np.array([g]))
            for span in (0, SHIFT_SPAN):  # the segment (and its neighbourhood) shifted sideways
                nodes = [n for n in range(v.segment - span, v.segment + 2 + span) if 1 <= n <= D]
                if not nodes:
                    continue
                a, b = nodes[0], nodes[-1]
                # yaw: the segments into the first and out of the last moved node bound the shift
                lo = max(lat[a - 1] - lat[a], lat[b + 1] - lat[b]) - dy
                hi = min(lat[a - 1] - lat[a], lat[b + 1] - lat[b]) + dy
                for d in np.linspace(lo, hi, LATERAL_GRID) if hi > lo else ():
                    push(u, nodes, lat[nodes] + d)
            for nodes in ([n] for n in inner):  # heights: a conflict's pair, a low zone
                for h in HEIGHT_STEPS_M:
                    for sign in (1.0, -1.0):
                        push(u, nodes, None, sign * h)
            if len(inner) == 2:
                for h in HEIGHT_STEPS_M:
                    for sign in (1.0, -1.0):
                        push(u, inner, None, sign * h)
    if not lats:
        return np.empty((0, enc.dim))
    L, Z = np.stack(lats), np.stack(zs)
    Z = _lift_over_terrain(problem, L, Z, np.stack(moved))
    X = enc.encode_local(L, Z)
    b = enc.bounds()
    slack = 1e-9 * np.maximum(b[:, 1] - b[:, 0], 1.0)
    inside = np.all((X >= b[:, 0] - slack) & (X <= b[:, 1] + slack), axis=1)
    return enc.clip(X[inside])  # a height step past the box would shift every later node: dropped


def _lift_over_terrain(problem: Any, lat: np.ndarray, z: np.ndarray, moved: np.ndarray) -> np.ndarray:
    """Heights (k, M, N) with every ``moved`` node raised (never lowered) to the highest
    clearance floor under its two segments plus 2 cells, as the construction sets them, capped
    at the ceiling: a node moved sideways onto a hill would otherwise cost the height penalty."""
    if not moved.any():
        return z
    enc, model = problem.enc, problem.model
    along = np.arange(enc.n_nodes, dtype=float)[None, :] * enc.step_x_m[:, None]  # (M, N)
    xy = (enc.starts_m[None, :, None, :2] + along[None, :, :, None] * enc.along_unit[None, :, None, :]
          + lat[..., None] * enc.lateral_unit[None, :, None, :])  # (k, M, N, 2)
    f = np.linspace(0.0, 1.0, 9)
    P = xy[:, :, :-1, None, :] + f[None, None, None, :, None] * np.diff(xy, axis=2)[:, :, :, None, :]
    floor = model.grid.height_m(P[..., 0], P[..., 1]).max(axis=3) + model.clearance_m  # (k, M, S)
    need = np.maximum(floor[:, :, :-1], floor[:, :, 1:]) + 2.0 * model.cell_size_m  # inner nodes
    out = z.copy()
    inner = out[:, :, 1:-1]
    lift = moved[:, :, 1:-1] & (inner < need)
    inner[lift] = np.minimum(need[lift], model.alt_max_m)
    return out


def separation_polish(problem: Any, x: np.ndarray, fx: float, *, rounds: int = ROUNDS,
                      max_rows: int | None = None) -> tuple[np.ndarray, float, int, list[Violation]]:
    """Aimed local search on the violations of ``x`` (module docstring).

    Returns (best row, its fitness, rows evaluated, its violations).  A row replaces the current
    one only if its exact violations are fewer (then shallower), or equal with a lower fitness, so
    the result is never worse than ``x`` by :func:`severity`.  ``max_rows`` bounds the rows."""
    x = np.asarray(x, dtype=float).copy()
    v, _ = violations(problem, x)
    rows = 0
    for _ in range(rounds):
        if not v:
            break
        cand = candidates(problem, x, v[:MAX_TARGETS])
        if max_rows is not None:
            cand = cand[: max(0, max_rows - rows)]
        if cand.shape[0] == 0:
            break
        f = problem.fun(cand)
        rows += cand.shape[0]
        best = None
        for j in np.argsort(f, kind="stable")[:CHECK_BEST]:
            vj, _ = violations(problem, cand[j])
            key = (severity(vj), float(f[j]))
            if best is None or key < best[0]:
                best = (key, j, vj)
        assert best is not None
        if (best[0][0], best[0][1]) >= (severity(v), fx):
            break  # no candidate made it better: another round would try the same moves
        x, fx, v = cand[best[1]].copy(), float(best[0][1]), best[2]
    return x, fx, rows, v


#: a restart of the planner's stages: ``restart(first UAVs, rng) -> (row, fitness, rows evaluated)``
Restart = Callable[[tuple[int, ...], np.random.Generator], tuple[np.ndarray, float, int]]


@dataclass(frozen=True, slots=True, kw_only=True)
class RepairOutcome:
    """What :func:`repair_row` did; ``record()`` is the plan's ``metrics["repair"]``."""

    x: np.ndarray  # (dim,) the repaired row (the input when nothing was better)
    fun: float  # its fitness
    rows: int  # rows evaluated by the repair (all of them counted in the plan's nfev)
    restarts: int  # restarts run
    before: list[Violation]  # the violations of the input row
    after: list[Violation]  # the violations of the returned row (empty: feasible)
    wall_s: float  # [s]

    def record(self, n_segments: int) -> dict[str, Any]:
        return {"needed": bool(self.before), "feasible_after": not self.after, "rows": self.rows,
                "restarts": self.restarts, "wall_s": self.wall_s,
                "before": describe(self.before, n_segments) if self.before else "",
                "after": describe(self.after, n_segments) if self.after else ""}


def repair_row(problem: Any, x: np.ndarray, fx: float, rng: np.random.Generator, *,
               restart: Restart | None = None, restarts: int = 1,
               max_rows: int | None = None) -> RepairOutcome:
    """The planner's repair stage for a row with violations (``docs/model.md``):

    1. :func:`separation_polish` on ``x``;
    2. while a violation is left, at most ``restarts`` times: ``restart(violators, rng')`` (the
       planner's construction with the violating UAVs planned first, a shorter optimizer run with
       a fresh stream, the polish), then :func:`separation_polish` on its row;

    the row with the lowest :func:`severity`, then fitness, is returned.  ``max_rows`` bounds
    each :func:`separation_polish` call.  A row without violations is returned untouched."""
    import time

    t0 = time.perf_counter()
    x = np.asarray(x, dtype=float)
    before, _ = violations(problem, x)
    if not before:
        return RepairOutcome(x=x, fun=float(fx), rows=0, restarts=0, before=[], after=[], wall_s=0.0)
    bx, bf, rows, bv = separation_polish(problem, x, fx, max_rows=max_rows)
    done = 0
    while bv and restart is not None and done < restarts:
        first = tuple(dict.fromkeys(u for v in bv for u in v.uavs))
        rx, rf, r_rows = restart(first, rng.spawn(1)[0])
        rx, rf, p_rows, rv = separation_polish(problem, rx, rf, max_rows=max_rows)
        rows += r_rows + p_rows
        done += 1
        if (severity(rv), rf) < (severity(bv), bf):
            bx, bf, bv = rx, rf, rv
    return RepairOutcome(x=bx, fun=float(bf), rows=rows, restarts=done, before=before, after=bv,
                         wall_s=time.perf_counter() - t0)
