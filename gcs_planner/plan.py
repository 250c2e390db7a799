"""`Plan`: the one object between planning and everything downstream (export, simulation, flight).

Frame: local ENU in metres anchored at the scenario's geodetic origin ``origin``:
x east [m], y north [m], z up [m] above the origin's altitude (so AMSL = origin.alt_m + z).
Vehicle ``i`` (0-based) is flown as MAVLink system id ``i + 1`` unless ``sysids`` says otherwise.

This module is pure (no I/O); reading and writing the result JSON lives in ``plan_file``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs_planner.errors import PlanFileError


@dataclass(frozen=True, slots=True, kw_only=True)
class GeoOrigin:
    """Geodetic anchor of the local ENU frame."""

    lat_deg: float  # WGS-84 latitude [deg]
    lon_deg: float  # WGS-84 longitude [deg]
    alt_m: float  # altitude AMSL of the frame's z = 0 [m]


@dataclass(frozen=True, slots=True, kw_only=True)
class NoFlyZoneM:
    """A vertical cylinder in the local ENU frame: forbidden below ``height_m``."""

    x_m: float  # centre east [m]
    y_m: float  # centre north [m]
    radius_m: float  # [m]
    height_m: float  # top of the cylinder above the frame's z = 0 [m]


Ring = tuple[tuple[float, float], ...]  # (x_m east, y_m north) vertices in the plan's ENU frame, no repeated
#                                        closing vertex, at least 3 vertices


def ring_area_m2(ring: Ring | np.ndarray) -> float:
    """Signed area of a ring [m^2] (shoelace): > 0 counter-clockwise, < 0 clockwise."""
    p = np.asarray(ring, dtype=float).reshape(-1, 2)
    if len(p) < 3:
        return 0.0
    q = np.roll(p, -1, axis=0)
    return 0.5 * float(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))


def clean_ring(points: Any) -> Ring:
    """``points`` [[x, y], ...] as a :data:`Ring`: floats, a repeated closing vertex and consecutive
    duplicates dropped.  Raises ValueError (a message without the key) when it is not a list of
    finite [x, y] pairs, has fewer than 3 distinct vertices or no area."""
    if isinstance(points, (str, bytes)) or not hasattr(points, "__len__"):
        raise ValueError(f"must be an array of [x, y] points, got {type(points).__name__}")
    out: list[tuple[float, float]] = []
    for k, pt in enumerate(points):
        if (isinstance(pt, (str, bytes)) or not hasattr(pt, "__len__") or len(pt) != 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) for v in pt)):
            raise ValueError(f"point {k} must be [x, y] (two numbers), got {pt!r}")
        try:
            xy = (float(pt[0]), float(pt[1]))
        except OverflowError:
            raise ValueError(f"point {k} holds a number too large for a float") from None
        if not (math.isfinite(xy[0]) and math.isfinite(xy[1])):
            raise ValueError(f"point {k} must be finite, got {pt!r}")
        if not out or xy != out[-1]:
            out.append(xy)
    while len(out) > 1 and out[-1] == out[0]:
        out.pop()
    if len(out) < 3:
        raise ValueError(f"needs at least 3 distinct points, got {len(out)}")
    d = np.asarray(out) - out[0]
    if not np.any(d[1, 0] * d[2:, 1] - d[1, 1] * d[2:, 0]):
        raise ValueError("has no area (its points are collinear)")
    return tuple(out)


def oriented_ring(ring: Ring, ccw: bool) -> Ring:
    """``ring`` turned counter-clockwise (``ccw``) or clockwise."""
    return ring if (ring_area_m2(ring) > 0) == ccw else tuple(reversed(ring))


def points_in_ring(pts_xy: np.ndarray, ring: Ring | np.ndarray) -> np.ndarray:
    """(n, 2) points [m] -> (n,) True strictly inside ``ring`` (even-odd ray test; a point on an
    edge may go either way, callers that care test the boundary distance)."""
    p = np.asarray(pts_xy, dtype=float).reshape(-1, 2)
    a = np.asarray(ring, dtype=float).reshape(-1, 2)
    b = np.roll(a, -1, axis=0)
    x, y = p[:, 0, None], p[:, 1, None]
    up = (a[:, 1] <= y) != (b[:, 1] <= y)  # the edge straddles the horizontal line through the point
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return np.count_nonzero(up & (x < xc), axis=1) % 2 == 1


def _orient(ax, ay, bx, by, cx, cy):
    return np.sign((bx - ax) * (cy - ay) - (by - ay) * (cx - ax))


def _on_box(ax, ay, bx, by, cx, cy):
    """c within the bounding box of segment a-b (for collinear c: on the segment)."""
    return ((np.minimum(ax, bx) <= cx) & (cx <= np.maximum(ax, bx))
            & (np.minimum(ay, by) <= cy) & (cy <= np.maximum(ay, by)))


def _edges_touch(p: np.ndarray, q: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Closed segments p[i]-q[i] and p[j]-q[j] share a point (exact orientation predicates)."""
    a, b, c, d = p[i], q[i], p[j], q[j]
    o1 = _orient(a[:, 0], a[:, 1], b[:, 0], b[:, 1], c[:, 0], c[:, 1])
    o2 = _orient(a[:, 0], a[:, 1], b[:, 0], b[:, 1], d[:, 0], d[:, 1])
    o3 = _orient(c[:, 0], c[:, 1], d[:, 0], d[:, 1], a[:, 0], a[:, 1])
    o4 = _orient(c[:, 0], c[:, 1], d[:, 0], d[:, 1], b[:, 0], b[:, 1])
    hit = (o1 * o2 < 0) & (o3 * o4 < 0)
    hit |= (o1 == 0) & _on_box(a[:, 0], a[:, 1], b[:, 0], b[:, 1], c[:, 0], c[:, 1])
    hit |= (o2 == 0) & _on_box(a[:, 0], a[:, 1], b[:, 0], b[:, 1], d[:, 0], d[:, 1])
    hit |= (o3 == 0) & _on_box(c[:, 0], c[:, 1], d[:, 0], d[:, 1], a[:, 0], a[:, 1])
    hit |= (o4 == 0) & _on_box(c[:, 0], c[:, 1], d[:, 0], d[:, 1], b[:, 0], b[:, 1])
    return hit


def rings_problem(rings: tuple[Ring, ...] | list[Ring]) -> str | None:
    """Why the rings (outer first, then holes) do not form a valid polygon, or None.

    Valid: every ring simple (no edge touches another except its two neighbours at their shared
    vertex, no spike doubling back), no two rings touching, every hole strictly inside the outer
    ring and outside every other hole.  Exact predicates; edges are tested block-wise after a
    sweep along x and a bounding-box filter (a 4000-vertex star: 0.3 s on the shared 2-core machine)."""
    ring_id = np.concatenate([np.full(len(r), k) for k, r in enumerate(rings)])
    pos = np.concatenate([np.arange(len(r)) for r in rings])
    size = np.array([len(r) for r in rings])[ring_id]
    p = np.concatenate([np.asarray(r, dtype=float) for r in rings])
    q = np.concatenate([np.roll(np.asarray(r, dtype=float), -1, axis=0) for r in rings])
    # a spike: consecutive edges collinear and doubling back
    nxt = np.concatenate([np.roll(np.arange(len(r)), -1) for r in rings]) + np.repeat(
        np.cumsum([0] + [len(r) for r in rings[:-1]]), [len(r) for r in rings])
    e1, e2 = q - p, q[nxt] - p[nxt]
    spike = (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] == 0) & (np.sum(e1 * e2, axis=1) < 0)
    if spike.any():
        k = int(np.argmax(spike))
        return _where(rings, ring_id[k], f"doubles back on itself at point {pos[nxt[k]]}")
    # sweep along x: edges sorted by their west end; a block of edges is tested against the edges
    # after it whose west end is not east of the block's east end, after a bounding-box filter
    order = np.argsort(np.minimum(p[:, 0], q[:, 0]), kind="stable")
    p, q, ring_id, pos, size = p[order], q[order], ring_id[order], pos[order], size[order]
    lo, hi = np.minimum(p, q), np.maximum(p, q)
    E = len(p)
    block = 64
    for s in range(0, E, block):
        i = np.arange(s, min(E, s + block))
        u = int(np.searchsorted(lo[:, 0], hi[i, 0].max(), side="right"))
        j = np.arange(s, max(u, s))
        ov = ((lo[None, j, 0] <= hi[i, None, 0]) & (lo[None, j, 1] <= hi[i, None, 1])
              & (lo[i, None, 1] <= hi[None, j, 1]) & (j[None, :] > i[:, None]))  # each pair once
        ii, jj = np.nonzero(ov)
        ii, jj = i[ii], j[jj]
        same = ring_id[ii] == ring_id[jj]
        d = (pos[jj] - pos[ii]) % size[ii]
        neighbours = same & ((d == 1) | (d == size[ii] - 1))
        ii, jj = ii[~neighbours], jj[~neighbours]
        if ii.size:
            touch = _edges_touch(p, q, ii, jj)
            if touch.any():
                k = int(np.argmax(touch))
                a, b = ii[k], jj[k]
                if ring_id[a] == ring_id[b]:
                    return _where(rings, ring_id[a], f"is not simple: edge {pos[a]} meets edge {pos[b]}")
                return (f"{_ring_name(ring_id[a])} and {_ring_name(ring_id[b])} touch or cross "
                        f"(edge {pos[a]} meets edge {pos[b]})")
    outer = rings[0]
    for h, hole in enumerate(rings[1:], start=1):
        if not points_in_ring(np.asarray(hole[:1]), outer)[0]:
            return f"hole {h - 1} is not inside the outer ring"
        for g, other in enumerate(rings[1:], start=1):
            if g != h and points_in_ring(np.asarray(hole[:1]), other)[0]:
                return f"hole {h - 1} lies inside hole {g - 1}"
    return None


def _ring_name(k: int) -> str:
    return "the outer ring" if k == 0 else f"hole {k - 1}"


def _where(rings: Any, k: int, what: str) -> str:
    return f"{_ring_name(int(k))} {what}"


@dataclass(frozen=True, slots=True, kw_only=True)
class PolygonZoneM:
    """A vertical polygonal prism: forbidden inside ``outer_m`` (and outside every hole of
    ``holes_m``), for frame z in [floor_m, ceiling_m].

    Construction cleans the rings (:func:`clean_ring`) and orients them (outer counter-clockwise,
    holes clockwise); it checks the numbers, not the topology (:func:`rings_problem`, which the
    scenario and the result-file reader run)."""

    outer_m: Ring  # counter-clockwise (normalised on construction)
    holes_m: tuple[Ring, ...] = ()  # clockwise (normalised), each strictly inside outer_m
    floor_m: float | None = None  # bottom of the prism [m, frame z]; None = from the ground
    ceiling_m: float  # top of the prism [m, frame z]
    name: str = ""  # for messages, figures and fence names

    def __post_init__(self) -> None:
        try:
            outer = oriented_ring(clean_ring(self.outer_m), ccw=True)
        except ValueError as exc:
            raise PlanFileError(f"outer_m {exc}", key="polygons") from None
        if isinstance(self.holes_m, (str, bytes)) or not hasattr(self.holes_m, "__len__"):
            raise PlanFileError("holes_m must be an array of rings", key="polygons")
        holes = []
        for k, h in enumerate(self.holes_m):
            try:
                holes.append(oriented_ring(clean_ring(h), ccw=False))
            except ValueError as exc:
                raise PlanFileError(f"holes_m[{k}] {exc}", key="polygons") from None
        top = _finite_number(self.ceiling_m, "ceiling_m")
        bottom = None if self.floor_m is None else _finite_number(self.floor_m, "floor_m")
        if bottom is not None and not top > bottom:
            raise PlanFileError(f"ceiling_m {top} must be above floor_m {bottom}", key="polygons")
        if not isinstance(self.name, str):
            raise PlanFileError(f"name must be a string, got {self.name!r}", key="polygons")
        object.__setattr__(self, "outer_m", outer)
        object.__setattr__(self, "holes_m", tuple(holes))
        object.__setattr__(self, "ceiling_m", top)
        object.__setattr__(self, "floor_m", bottom)

    @property
    def floor_or_ground_m(self) -> float:
        """The bottom as a number: ``floor_m``, or -inf from the ground."""
        return -math.inf if self.floor_m is None else self.floor_m

    def rings(self) -> tuple[Ring, ...]:
        """The outer ring, then the holes."""
        return (self.outer_m, *self.holes_m)

    def label(self, k: int) -> str:
        """``name`` or ``polygon K`` for messages."""
        return self.name or f"polygon {k}"


def _finite_number(v: Any, name: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise PlanFileError(f"{name} must be a number, got {v!r}", key="polygons")
    f = float(v)
    if not math.isfinite(f):
        raise PlanFileError(f"{name} must be finite, got {v!r}", key="polygons")
    return f


@dataclass(frozen=True, slots=True, kw_only=True)
class Plan:
    """A planned, synchronized multi-vehicle mission.

    Shapes: M vehicles, N = D + 2 nodes per vehicle (start, D intermediate nodes, goal).
    """

    scenario_name: str
    origin: GeoOrigin
    waypoints_m: np.ndarray  # (M, N, 3) ENU positions [m]; [:, 0] starts, [:, -1] goals
    times_s: np.ndarray  # (N,) shared node times on the plan clock [s]; 0 at take-off (a replan starts at its time)
    nfz: tuple[NoFlyZoneM, ...] = ()  # cylinders
    polygons: tuple[PolygonZoneM, ...] = ()  # polygonal prisms, beside the cylinders
    area_m: Ring = ()  # the operating area (inclusion polygon, counter-clockwise); empty = none
    safety_distance_m: float = 0.0  # minimum separation between vehicles [m]
    speed_min_mps: float = 0.0  # vehicle airspeed range [m/s]
    speed_max_mps: float = 0.0
    sysids: tuple[int, ...] = ()  # MAVLink system id per vehicle; empty -> 1..M
    algorithm: str = ""
    algorithm_params: dict[str, Any] = field(default_factory=dict)
    seed: int | None = None
    n_agents: int = 0
    n_iter: int = 0
    nfev: int = 0  # rows evaluated
    runtime_s: float = 0.0  # optimizer wall time [s]
    fitness: float = float("nan")
    costs: dict[str, float] = field(default_factory=dict)  # weighted-sum terms, unweighted values
    metrics: dict[str, Any] = field(default_factory=dict)  # see gcs_planner.model.metrics
    convergence_best: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (nit,)
    convergence_mean: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (nit,)
    success: bool = True
    message: str = ""
    scenario: dict[str, Any] = field(default_factory=dict)  # the scenario as plain data (TOML tree)

    def __post_init__(self) -> None:
        wp = np.asarray(self.waypoints_m, dtype=float)
        t = np.asarray(self.times_s, dtype=float)
        if wp.ndim != 3 or wp.shape[2] != 3 or wp.shape[1] < 2:
            raise PlanFileError(f"waypoints_m must be (M, N>=2, 3), got {wp.shape}", key="waypoints_m")
        if t.shape != (wp.shape[1],):
            raise PlanFileError(
                f"times_s must have one entry per node ({wp.shape[1]}), got {t.shape}", key="times_s"
            )
        if not np.all(np.isfinite(wp)) or not np.all(np.isfinite(t)):
            raise PlanFileError("waypoints and times must be finite", key="waypoints_m")
        if np.any(np.diff(t) <= 0):
            raise PlanFileError("times_s must increase strictly", key="times_s")
        if self.sysids and len(self.sysids) != wp.shape[0]:
            raise PlanFileError("one sysid per vehicle", key="sysids")
        polygons = tuple(self.polygons)
        if any(not isinstance(z, PolygonZoneM) for z in polygons):
            raise PlanFileError("polygons must be PolygonZoneM objects", key="polygons")
        area: Ring = ()
        if len(self.area_m):
            try:
                area = oriented_ring(clean_ring(self.area_m), ccw=True)
            except ValueError as exc:
                raise PlanFileError(str(exc), key="area_m") from None
        object.__setattr__(self, "waypoints_m", wp)
        object.__setattr__(self, "times_s", t)
        object.__setattr__(self, "polygons", polygons)
        object.__setattr__(self, "area_m", area)

    @property
    def n_vehicles(self) -> int:
        return int(self.waypoints_m.shape[0])

    @property
    def vehicle_sysids(self) -> tuple[int, ...]:
        return self.sysids or tuple(range(1, self.n_vehicles + 1))

    @property
    def arrival_time_s(self) -> float:
        return float(self.times_s[-1])

    def leg_speeds_mps(self) -> np.ndarray:
        """(M, N-1) ground speed on each leg [m/s] so every vehicle keeps the shared timestamps."""
        seg = np.linalg.norm(np.diff(self.waypoints_m, axis=1), axis=2)
        return seg / np.diff(self.times_s)[None, :]

    def position_at(self, t_s: float | np.ndarray) -> np.ndarray:
        """Planned positions at time(s) ``t_s`` by linear interpolation along the legs.

        Returns (M, 3) for a scalar time, (M, T, 3) for a (T,) array; clamped to [0, arrival].
        """
        t = np.clip(np.asarray(t_s, dtype=float), self.times_s[0], self.times_s[-1])
        scalar = t.ndim == 0
        t = np.atleast_1d(t)
        k = np.clip(np.searchsorted(self.times_s, t, side="right") - 1, 0, len(self.times_s) - 2)
        t0 = self.times_s[k]
        u = ((t - t0) / (self.times_s[k + 1] - t0))[None, :, None]
        p = self.waypoints_m[:, k, :] * (1 - u) + self.waypoints_m[:, k + 1, :] * u
        return p[:, 0, :] if scalar else p


def split_zones(zones: Any) -> tuple[tuple[NoFlyZoneM, ...], tuple[PolygonZoneM, ...]]:
    """A mixed sequence of :class:`NoFlyZoneM` and :class:`PolygonZoneM` (what a replan, the live
    loop's zone set or a zone event holds) -> (cylinders, polygons), each in its order.  A (Z, 4)
    array is cylinders (x_m, y_m, radius_m, height_m)."""
    if isinstance(zones, np.ndarray):
        arr = np.asarray(zones, dtype=float).reshape(-1, 4)
        return tuple(NoFlyZoneM(x_m=float(a), y_m=float(b), radius_m=float(r), height_m=float(h))
                     for a, b, r, h in arr), ()
    cyl, poly = [], []
    for z in zones:
        if isinstance(z, PolygonZoneM):
            poly.append(z)
        elif isinstance(z, NoFlyZoneM):
            cyl.append(z)
        else:
            raise TypeError(f"a zone must be a NoFlyZoneM or a PolygonZoneM, got {type(z).__name__}")
    return tuple(cyl), tuple(poly)


def nfz_array(zones: Any) -> np.ndarray:
    """(Z, 4) x_m, y_m, radius_m, height_m of the cylinders among ``zones`` (polygons skipped)."""
    cyl, _ = split_zones(zones)
    return np.array([[z.x_m, z.y_m, z.radius_m, z.height_m] for z in cyl], dtype=float).reshape(-1, 4)
