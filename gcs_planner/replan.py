"""In-flight global replanning: ``replan(plan, state, zones) -> Replan`` (pure core).

When a no-fly zone appears during a flight (or the DWA cannot follow the path), the remaining
joint formation is planned again from where the vehicles are, with the planner's own model
(:mod:`gcs_planner.model`: timestamp encoding, eq. 18 costs, separation penalty) and its staged
NI-GWO (:mod:`gcs_planner.planner`), on the new zone set:

1. **Escape** (a zone that contains a vehicle already): that vehicle first leaves it by the
   shortest way -- radially out through the nearest wall, or straight up over the top if that
   is shorter and under ``alt_max_m`` -- to ``escape_margin_m`` beyond it, at ``ESCAPE_SPEED``
   of the top speed.  The replan then starts when the last escaping vehicle is out
   (``t1 = t + t_escape``); the other vehicles keep their velocity for that time (or hold if
   that would enter a zone).  Without an escape ``t1 = t``.
2. **Remaining problem**: starts = the vehicles' positions at ``t1``, goals = the plan's goals,
   ``D' = clip(remaining inner nodes + 1, REPLAN_MIN_NODES, max(D, REPLAN_MIN_NODES))`` inner
   nodes, shared timestamp ``t_s' = (arrival - t1) / (D' + 1)`` (the planned arrival is kept)
   clipped into the common timestamp range of the remaining straight tracks (a later arrival
   only if the speeds force it).  When that range is empty (a vehicle much closer to its goal
   than the others), the speed floor is lowered to what the short track needs (a multirotor
   can fly slower; a fixed wing would loiter) and ``params['replan']['speed_min_mps']`` says so.
   Vehicles already at their goal (``active`` False, or within ``ARRIVED_M`` horizontally) are
   not replanned: they hold their goal in the new plan.
3. **Warm start**: the old plan's remaining path resampled at the new node times and encoded
   in the new segmentation (lateral offset and height per node), its MP-GWO repair and noisy
   copies of it, next to the planner's detour constructions (:func:`gcs_planner.planner.seeded_rows`)
   on the new zones, seed the initial population; NI-GWO with ``REPLAN_BUDGET`` and the
   planner's polish follow.  An unchanged plan is its own warm start, so a small change gives
   a small detour: only the nodes the new zone disturbs move far.
4. **Result**: a :class:`~gcs_planner.plan.Plan` whose first node is every vehicle's position
   at ``t`` and whose ``times_s`` continue the plan clock (``times_s[0] == t``), then the escape
   node (if any) and the optimized remainder; ``nfz`` is the new zone set; ``metrics`` /
   ``success`` / ``fitness`` are those of the optimized remainder (from ``t1``: the escape leg
   crosses its zone by design).  ``algorithm_params['replan']`` records the reason, the start
   time, the escapes and the budget.

Pure: no I/O, no clock other than ``time.perf_counter`` for the runtime, one seeded Generator.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import numpy as np

from gcs_planner.errors import FlightError, GcsPlannerError
from gcs_planner.plan import NoFlyZoneM, Plan, PolygonZoneM, split_zones

__all__ = ["REPLAN_BUDGET", "Replan", "ReplanError", "ReplanState", "escape_points", "replan", "replan_event",
           "vehicles_in_zones", "zones_array", "plan_world"]

REPLAN_BUDGET = (60, 25)  # NI-GWO agents x iterations of a replan (the plan's default is 245 x 60)
REPLAN_MIN_NODES = 3  # inner nodes of the remaining problem at least (room for a detour)
WARM_FRACTION = 0.3  # share of the initial population seeded from the warm start (copies with noise)
WARM_NOISE = 0.01  # std of the warm copies' noise, as a fraction of each variable's range
ESCAPE_SPEED = 0.5  # escape at this fraction of the top speed [-]
ARRIVED_M = 1.0  # a vehicle this close to its goal horizontally is not replanned [m]


class ReplanError(FlightError):
    """The remaining formation cannot be replanned (a goal inside a new zone, nothing left to fly)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ReplanState:
    """Where the fleet is when the replan starts.  M vehicles (the plan's order)."""

    pos_m: np.ndarray  # (M, 3) positions, plan ENU [m]
    vel_mps: np.ndarray  # (M, 3) velocities, plan ENU [m/s]
    t_plan_s: float  # plan clock [s]
    active: np.ndarray | None = None  # (M,) bool: still flying to its goal (None = all)

    def __post_init__(self) -> None:
        p = np.asarray(self.pos_m, dtype=float).reshape(-1, 3)
        v = np.asarray(self.vel_mps, dtype=float).reshape(-1, 3)
        if p.shape != v.shape or not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
            raise ValueError(f"ReplanState: pos (M,3) and vel (M,3) must be finite and agree: {p.shape} {v.shape}")
        if not math.isfinite(self.t_plan_s):
            raise ValueError("ReplanState.t_plan_s must be finite")
        object.__setattr__(self, "pos_m", p)
        object.__setattr__(self, "vel_mps", v)
        if self.active is not None:
            a = np.asarray(self.active, dtype=bool).reshape(-1)
            if a.shape != (p.shape[0],):
                raise ValueError("ReplanState.active must be (M,)")
            object.__setattr__(self, "active", a)


@dataclass(frozen=True, slots=True, kw_only=True)
class Replan:
    """One replan: the new plan and how it was made."""

    plan: Plan
    reason: str
    t_plan_s: float  # plan time of the state it started from [s]
    runtime_s: float  # wall time of the whole replan [s]
    fitness: float  # eq. 18 of the optimized remainder
    escapes: tuple[int, ...] = ()  # sysids that started inside a zone and leave it first
    params: dict[str, Any] = field(default_factory=dict)


Zones = Sequence[NoFlyZoneM | PolygonZoneM] | np.ndarray  # a zone set: cylinders and polygons, or a (Z, 4) array


def zones_array(zones: Zones) -> np.ndarray:
    """(Z, 4) x_m, y_m, radius_m, height_m of the cylinders among ``zones`` (or an array)."""
    if isinstance(zones, np.ndarray):
        return np.asarray(zones, dtype=float).reshape(-1, 4)
    cyl, _ = split_zones(zones)
    return np.array([[z.x_m, z.y_m, z.radius_m, z.height_m] for z in cyl], dtype=float).reshape(-1, 4)


def _polygons(zones: Zones) -> tuple[PolygonZoneM, ...]:
    return () if isinstance(zones, np.ndarray) else split_zones(zones)[1]


def vehicles_in_zones(pos_m: np.ndarray, zones: Zones, margin_m: float = 0.0) -> np.ndarray:
    """(M,) index of the first zone (grown by ``margin_m``) containing each position, -1 if none.
    Indices count the cylinders first, then the polygons (``Z + k`` is polygon k)."""
    p = np.asarray(pos_m, dtype=float).reshape(-1, 3)
    z = zones_array(zones)
    polys = _polygons(zones)
    cols = []
    if z.shape[0]:
        r = np.hypot(p[:, None, 0] - z[None, :, 0], p[:, None, 1] - z[None, :, 1])
        cols.append((r < z[None, :, 2] + margin_m) & (p[:, None, 2] < z[None, :, 3] + margin_m))
    if polys:
        from gcs_planner.model.polygons import polygon_set, signed_distance_m

        ps = polygon_set(polys)
        sd = signed_distance_m(p[:, :2], ps)
        cols.append((sd < margin_m) & (p[:, None, 2] > ps.floor - margin_m) & (p[:, None, 2] < ps.ceiling + margin_m))
    if not cols:
        return np.full(p.shape[0], -1)
    inside = np.concatenate(cols, axis=1)
    return np.where(inside.any(axis=1), np.argmax(inside, axis=1), -1)


def _zone_label(zones: Zones, k: int) -> str:
    z = zones_array(zones).shape[0]
    if k < z:
        return f"no-fly zone {k}"
    return f"polygon zone {_polygons(zones)[k - z].label(k - z)}"


def escape_points(pos_m: np.ndarray, zones: Zones, *, margin_m: float, alt_max_m: float = math.inf,
                  heading: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The shortest way out of the zones: (points (M, 3), inside (M,) bool).

    A vehicle inside a cylinder goes radially out through the nearest wall to ``margin_m`` beyond
    it (``heading`` (M, 2) breaks the tie at the very centre), inside a polygon prism to
    ``margin_m`` beyond the nearest point of its boundary (a hole's wall included: the hole is
    free), or straight up to ``margin_m`` over the top when that is shorter and stays under
    ``alt_max_m``; repeated (at most 4 times) while the point lands in another zone.  Vehicles
    outside every zone keep their position."""
    p = np.asarray(pos_m, dtype=float).reshape(-1, 3).copy()
    z = zones_array(zones)
    polys = _polygons(zones)
    ps = None
    if polys:
        from gcs_planner.model.polygons import closest_boundary_points, polygon_set

        ps = polygon_set(polys)
    inside0 = vehicles_in_zones(p, zones) >= 0
    for _ in range(4):
        k = vehicles_in_zones(p, zones)
        if not np.any(k >= 0):
            break
        for i in np.nonzero(k >= 0)[0]:
            if k[i] >= z.shape[0]:  # a polygon prism
                kp = int(k[i]) - z.shape[0]
                q = closest_boundary_points(p[i, None, :2], ps, kp)[0]
                d = q - p[i, :2]
                n = float(np.hypot(*d)) or 1.0
                out_h = n + margin_m
                out_v = ps.ceiling[kp] + margin_m - p[i, 2]
                if out_v < out_h and ps.ceiling[kp] + margin_m <= alt_max_m:
                    p[i, 2] = ps.ceiling[kp] + margin_m
                else:
                    p[i, :2] = q + d / n * margin_m
                continue
            zx, zy, zr, zh = z[k[i]]
            d = p[i, :2] - (zx, zy)
            n = float(np.hypot(*d))
            if n < 1e-6:
                d = np.asarray(heading[i], float) if heading is not None else np.array([1.0, 0.0])
                n = float(np.hypot(*d)) or 1.0
            out_h = zr + margin_m - n
            out_v = zh + margin_m - p[i, 2]
            if out_v < out_h and zh + margin_m <= alt_max_m:
                p[i, 2] = zh + margin_m
            else:
                p[i, :2] = (zx, zy) + d / n * (zr + margin_m)
    return p, inside0


def _clear_exit(p: np.ndarray, exit0: np.ndarray, others: np.ndarray, zones: Zones, margin_m: float,
                safety_m: float) -> np.ndarray:
    """The shortest way out of the zone around ``p`` (3,) whose exit point also keeps 1.2 x
    ``safety_m`` from ``others`` (K, 3) and is in no zone: the nearest exit ``exit0`` if it does,
    else the exit through the wall in the closest direction that does (every 15 deg around)."""
    def ok(q: np.ndarray) -> bool:
        far = others.shape[0] == 0 or np.linalg.norm(others - q, axis=1).min() >= 1.2 * safety_m
        return bool(far and vehicles_in_zones(q, zones)[0] < 0)

    if ok(exit0):
        return exit0
    k = int(vehicles_in_zones(p, zones)[0])
    zarr = zones_array(zones)
    if k < 0:
        return exit0
    if k >= zarr.shape[0]:  # a polygon: along the ray in each direction to where it leaves, + margin
        from gcs_planner.model.polygons import polygon_set, ray_exit_m

        ps = polygon_set(_polygons(zones))
        kp = k - zarr.shape[0]
        base = math.atan2(exit0[1] - p[1], exit0[0] - p[0])
        best, best_d = exit0, math.inf
        for a in base + np.radians(np.arange(15.0, 181.0, 15.0))[:, None] * np.array([1.0, -1.0]):
            for ang in a:
                u = np.array([math.cos(ang), math.sin(ang)])
                d = ray_exit_m(p[:2], u, ps, kp) + margin_m
                q = np.array([p[0] + d * u[0], p[1] + d * u[1], p[2]])
                if d < best_d and ok(q):
                    best, best_d = q, d
        return best
    zx, zy, zr, _ = zarr[k]
    base = math.atan2(exit0[1] - zy, exit0[0] - zx)
    best, best_d = exit0, math.inf
    for a in base + np.radians(np.arange(15.0, 181.0, 15.0))[:, None] * np.array([1.0, -1.0]):
        for ang in a:
            q = np.array([zx + (zr + margin_m) * math.cos(ang), zy + (zr + margin_m) * math.sin(ang), p[2]])
            d = float(np.linalg.norm(q - p))
            if d < best_d and ok(q):
                best, best_d = q, d
    return best


class _World:
    """What the planning model needs of a scenario (``SCENARIO_API``) for a plan without one:
    flat terrain at z = 0, a box around the plan with room for detours, the plan's speeds and
    separation, 60 deg yaw / 30 deg pitch limits, the default weights."""

    def __init__(self, plan: Plan):
        from gcs_planner.scenario import Bounds, CostWeights, VehicleLimits
        from gcs_planner.scenario.terrain import AnalyticTerrain

        wp = plan.waypoints_m
        lo, hi = wp[..., :2].min(axis=(0, 1)), wp[..., :2].max(axis=(0, 1))
        pad = max(50.0, 0.5 * float(np.max(hi - lo)))
        self.name = plan.scenario_name
        self.origin = plan.origin
        self.source = f"<plan:{plan.scenario_name}>"
        self.bounds = Bounds(x_min_m=float(lo[0] - pad), x_max_m=float(hi[0] + pad),
                             y_min_m=float(lo[1] - pad), y_max_m=float(hi[1] + pad))
        self.terrain = AnalyticTerrain()
        z_min = float(wp[..., 2].min())
        v_max = plan.speed_max_mps if plan.speed_max_mps > 0 else 1.5 * float(plan.leg_speeds_mps().max())
        self.limits = VehicleLimits(
            speed_min_mps=plan.speed_min_mps if plan.speed_min_mps > 0 else 0.05 * v_max, speed_max_mps=v_max,
            yaw_max_deg=60.0, pitch_max_deg=30.0, alt_max_m=float(wp[..., 2].max()) + 50.0,
            clearance_m=max(0.0, 0.5 * z_min), safety_distance_m=plan.safety_distance_m)
        self.weights = CostWeights()
        self.cell_size_m = 1.0
        self.n_waypoints = plan.waypoints_m.shape[1] - 2
        self.nfz = plan.nfz
        self.area_m = plan.area_m

    def to_dict(self) -> dict[str, Any]:
        return {}


def plan_world(plan: Plan) -> Any:
    """The scenario to replan ``plan`` in: its embedded scenario tree rebuilt (terrain, bounds,
    limits, weights), or :class:`_World` when the plan carries none (or it no longer validates)."""
    if plan.scenario:
        from gcs_planner.scenario import Scenario

        tree = dict(plan.scenario)
        tree["nfz"] = []  # the zones come with each replan (a new zone may cover a start slot)
        tree.pop("nfz_polygon", None)
        try:
            return Scenario.from_dict(tree, f"<plan:{plan.scenario_name}>")
        except GcsPlannerError:
            pass
    return _World(plan)


class _Remaining:
    """The remaining problem as a scenario: ``world`` with other starts, goals, zones and D."""

    def __init__(self, world: Any, starts: np.ndarray, goals: np.ndarray, zones: np.ndarray, n_inner: int,
                 limits: Any, polygons: tuple[PolygonZoneM, ...] = ()):
        self._world, self._starts, self._goals, self._zones = world, starts, goals, zones
        self._polygons = polygons
        self.n_waypoints, self.limits = n_inner, limits

    def __getattr__(self, name: str) -> Any:
        return getattr(self._world, name)

    def starts_m(self) -> np.ndarray:
        return self._starts

    def goals_m(self) -> np.ndarray:
        return self._goals

    def nfz_array(self) -> np.ndarray:
        return self._zones

    def plan_polygons(self) -> tuple[PolygonZoneM, ...]:
        return self._polygons

    def to_dict(self) -> dict[str, Any]:
        tree = self._world.to_dict()
        if tree:
            tree["nfz"] = [{"x_m": float(a), "y_m": float(b), "radius_m": float(r), "height_m": float(h)}
                           for a, b, r, h in self._zones]
            tree.pop("nfz_polygon", None)
            if self._polygons:
                from gcs_planner.scenario.schema import polygon_table

                tree["nfz_polygon"] = [polygon_table(z) for z in self._polygons]
        return tree


def _timing(lengths: np.ndarray, n_inner: int, t_left_s: float, limits: Any) -> tuple[float, float]:
    """(t_s', speed floor used) for the remaining tracks (see the module docstring, step 2)."""
    from gcs_planner.model.encoding import common_timestamp_range

    v_min = float(limits.speed_min_mps)
    lo, hi = common_timestamp_range(lengths, n_inner, v_min, float(limits.speed_max_mps))
    if lo > hi:  # a short track cannot be flown as slowly as the long ones need: lower the floor
        v_min = 0.999 * float(np.min(lengths)) / (lo * (n_inner + 1))
        hi = lo / 0.999
    want = t_left_s / (n_inner + 1)
    return float(np.clip(want, lo, hi)), v_min


def replan(plan: Plan, state: ReplanState, zones: Zones, *, reason: str = "zone",
           world: Any = None, n_agents: int | None = None, n_iter: int | None = None,
           seed: int | np.random.Generator | None = 0, escape_margin_m: float | None = None) -> Replan:
    """Replan the rest of ``plan`` from ``state`` with the zone set ``zones`` (the full set, old and
    new: cylinders and polygon prisms; the plan's operating area is kept).  ``world`` is :func:`plan_world` of the flight's first plan (built here when None: build
    it once per flight, it resamples the terrain).  ``n_agents`` x ``n_iter`` default to
    :data:`REPLAN_BUDGET`.  Raises :class:`ReplanError` when a goal of a vehicle still flying lies
    inside a zone or no vehicle is left to replan.  See the module docstring for the steps."""
    from gcs_planner.model.problem import build_problem
    from gcs_planner.optimize import minimize
    from gcs_planner.planner import _polish, seeded_rows

    t_start = time.perf_counter()
    M = plan.n_vehicles
    if state.pos_m.shape[0] != M:
        raise ValueError(f"replan: state has {state.pos_m.shape[0]} vehicles, plan {M}")
    world = world if world is not None else plan_world(plan)
    zarr = zones_array(zones)
    polys = _polygons(zones)
    zones = zones if isinstance(zones, np.ndarray) else (*split_zones(zones)[0], *polys)  # cylinders, then polygons
    lim = world.limits
    safety = float(plan.safety_distance_m or lim.safety_distance_m)
    margin = float(escape_margin_m) if escape_margin_m is not None else max(2.0, 0.5 * safety)
    t0 = float(state.t_plan_s)
    goals = plan.waypoints_m[:, -1].copy()
    active = np.ones(M, dtype=bool) if state.active is None else state.active.copy()
    active &= np.linalg.norm(goals[:, :2] - state.pos_m[:, :2], axis=1) > ARRIVED_M
    if not active.any():
        raise ReplanError("replan: every vehicle is at its goal; nothing left to replan")
    bad_goal = vehicles_in_zones(goals, zones)
    if np.any(bad_goal[active] >= 0):
        i = int(np.nonzero(active & (bad_goal >= 0))[0][0])
        raise ReplanError(f"replan: vehicle sysid {plan.vehicle_sysids[i]}: its goal is inside "
                          f"{_zone_label(zones, int(bad_goal[i]))} of the new set; keeping the current plan")

    # 1. escape
    v_top = float(plan.speed_max_mps or lim.speed_max_mps)
    heading = state.vel_mps[:, :2] + 1e-3 * (goals[:, :2] - state.pos_m[:, :2])
    exit_p, inside = escape_points(state.pos_m, zones, margin_m=margin, alt_max_m=float(lim.alt_max_m),
                                   heading=heading)
    inside &= active
    starts = state.pos_m.copy()
    t1 = t0
    if inside.any():
        t_esc = max(0.5, float(np.max(np.linalg.norm(exit_p[inside] - state.pos_m[inside], axis=1)))
                    / (ESCAPE_SPEED * v_top))
        t1 = t0 + t_esc
        starts = state.pos_m + state.vel_mps * t_esc
        into = vehicles_in_zones(starts, zones, margin) >= 0
        starts[into | ~active] = state.pos_m[into | ~active]  # hold rather than fly into a zone
        for i in np.nonzero(inside)[0]:  # out the nearest wall unless a neighbour is there: the next nearest
            starts[i] = _clear_exit(state.pos_m[i], exit_p[i], np.delete(starts, i, axis=0), zones, margin, safety)

    # 2. remaining problem
    idx = np.nonzero(active)[0]
    D = plan.waypoints_m.shape[1] - 2
    n_left = int(np.sum(plan.times_s[1:-1] > t1))
    n_inner = int(np.clip(n_left + 1, REPLAN_MIN_NODES, max(D, REPLAN_MIN_NODES)))
    lengths = np.linalg.norm(goals[idx, :2] - starts[idx, :2], axis=1)
    t_s, v_floor = _timing(lengths, n_inner, plan.arrival_time_s - t1, lim)
    sub_lim = replace(lim, speed_min_mps=v_floor) if v_floor < lim.speed_min_mps else lim
    sub = _Remaining(world, starts[idx], goals[idx], zarr, n_inner, sub_lim, polys)
    problem = build_problem(sub, t_s=t_s)

    # 3. warm start + staged NI-GWO
    n_agents = int(n_agents or REPLAN_BUDGET[0])
    n_iter = int(n_iter or REPLAN_BUDGET[1])
    rng = np.random.default_rng(seed)
    rng_init, rng_opt, rng_pol, rng_warm = rng.spawn(4)
    t_nodes = t1 + problem.times_s  # (N',) plan-clock times of the remaining problem's nodes
    old = plan.position_at(t_nodes)[idx]  # (M', N', 3) the old remaining path at the new node times
    warm = problem.encode(old[None])  # (1, dim), clipped
    warm_rep = problem.repair(warm)
    constructed, info = seeded_rows(problem, n_agents, rng_init)
    b = problem.bounds
    k_warm = max(1, int(round(WARM_FRACTION * n_agents)) - 2)
    noisy = np.clip(warm_rep + rng_warm.standard_normal((k_warm, warm.shape[1])) * (WARM_NOISE * (b[:, 1] - b[:, 0])),
                    b[:, 0], b[:, 1])
    init = np.vstack([warm, warm_rep, noisy, constructed])[:n_agents]
    res = minimize(problem.fun, problem.bounds, method="ni-gwo", n_agents=n_agents, maxiter=n_iter, rng=rng_opt,
                   init=init, components=problem.components, fitness_of=problem.fitness_of, repair=problem.repair)
    x, fx, nfev = np.asarray(res.x, dtype=float), float(res.fun), int(res.nfev)
    x, fx, extra = _polish(problem, x, fx, rng_pol)
    nfev += extra
    runtime = time.perf_counter() - t_start
    params = {"replan": {
        "reason": reason, "t_plan_s": t0, "t_start_s": t1, "escapes": [int(plan.vehicle_sysids[i]) for i in
                                                                      np.nonzero(inside)[0]],
        "replanned": [int(plan.vehicle_sysids[i]) for i in idx], "n_inner": n_inner, "t_s": t_s,
        "speed_min_mps": v_floor, "warm_fitness": float(problem.fun(warm_rep)[0]),
        "warm_fitness_raw": float(problem.fun(warm)[0]), "constructions": info["constructions"],
        "previous_algorithm": plan.algorithm, "previous_fitness": plan.fitness}}
    params.update(dict(res.params or {}))
    sub_plan = problem.to_plan(x, res, algorithm="ni-gwo", seed=seed if isinstance(seed, int) else None,
                               n_agents=n_agents, n_iter=int(res.nit), nfev=nfev, runtime_s=runtime, params=params)

    # 4. the whole new plan on the continuous plan clock
    sub_wp = sub_plan.waypoints_m  # (M', N', 3), node 0 = starts at t1
    k0 = 1 if inside.any() else 0  # the escape leg: node 0 at t0, then the remainder from t1
    times = np.concatenate([[t0], t_nodes]) if k0 else t_nodes.copy()
    wp = np.empty((M, len(times), 3))
    wp[:] = goals[:, None, :]  # vehicles not replanned hold their goal
    wp[idx, k0:] = sub_wp
    wp[:, 0] = state.pos_m
    new = replace(sub_plan, waypoints_m=wp, times_s=times, sysids=plan.vehicle_sysids,
                  nfz=tuple(NoFlyZoneM(x_m=float(a), y_m=float(b_), radius_m=float(r), height_m=float(h))
                            for a, b_, r, h in zarr),
                  polygons=polys, area_m=plan.area_m or sub_plan.area_m,
                  speed_min_mps=plan.speed_min_mps, speed_max_mps=plan.speed_max_mps,
                  safety_distance_m=plan.safety_distance_m or sub_plan.safety_distance_m,
                  scenario=sub.to_dict() or dict(plan.scenario),
                  message=f"replan ({reason}) at t = {t0:.1f} s: {sub_plan.message}")
    return Replan(plan=new, reason=reason, t_plan_s=t0, runtime_s=time.perf_counter() - t_start, fitness=fx,
                  escapes=tuple(int(plan.vehicle_sysids[i]) for i in np.nonzero(inside)[0]),
                  params=params["replan"])


def replan_event(rp: Replan, *, n: int, path: str | None = None) -> dict[str, Any]:
    """The flight-record event of one replan (plain JSON types): kind "replan" fields."""
    return {"n": n, "reason": rp.reason, "t_start_s": rp.params.get("t_start_s", rp.t_plan_s),
            "runtime_s": round(rp.runtime_s, 4), "fitness": rp.fitness, "feasible": bool(rp.plan.success),
            "escapes": list(rp.escapes), "arrival_s": rp.plan.arrival_time_s,
            "n_zones": len(rp.plan.nfz) + len(rp.plan.polygons),
            "plan_file": path}
