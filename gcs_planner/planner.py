"""`plan_mission(scenario, ...) -> Plan`: the planning pipeline behind ``gcs-planner plan``.

Plain mode (``polish=False``) is the paper's method as is: the optimizer starts from a uniformly
random population and its best row is the plan.

Staged mode (``polish=True``, the default) adds two documented stages around the same optimizer
and the same budget, because the plain algorithm at 245 x 60 rarely finds a plan without
no-fly-zone crossings (``benchmarks/feasibility.py`` prints both):

1. **Detour construction** (initialisation): for each UAV in turn, a dynamic programme over a grid
   of lateral offsets in its local frame finds the shortest sequence of nodes whose segments
   miss every no-fly zone (exact 2-D segment-circle test, radius + a margin), respect the yaw
   limit, stay in the box and keep ``safety_distance_m`` (preferably ``1.2 *``) horizontally from
   the UAVs planned before it along the timed segments (prioritised planning).  Heights follow
   the terrain floor under each segment plus a margin (the first / last node high enough for the
   climb from the start / descent to the goal).  Two planning orders (UAV index; a sweep across
   the formation) give two constructed rows; those with the fewest unavoidable violations and
   noisy copies of them seed 20 % of the initial population; the rest is uniformly random as
   usual.  The construction evaluates no
   fitness.
2. **Polish**: a local search around the optimizer's best row (the MP-GWO repair of the best,
   then sparse Gaussian steps with a shrinking scale, best-so-far kept), ``POLISH_ITERS`` batches
   of ``POLISH_BATCH`` rows.  Every row it evaluates is counted in the plan's ``nfev``.
3. **Repair**, only if the plan still has a crossing or a conflict (``model/repair.py``): an aimed
   lateral / height search on the violating segments, then at most ``REPAIR_RESTARTS`` restarts
   (the construction with the violators first on a finer grid, a shorter optimizer run, the
   polish, the aimed search), within :func:`repair_budget_rows`; ``metrics["repair"]`` says what
   it did.  A feasible plan is returned unchanged.

Pure module: no I/O, one seeded Generator per call (sub-stages get ``rng.spawn``).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any, Callable

import numpy as np

from gcs_planner.errors import ConfigError
from gcs_planner.model.problem import Problem, build_problem
from gcs_planner.plan import Plan

SEED_FRACTION = 0.2  # share of the initial population seeded from the detour construction
SEED_NOISE = 0.02  # std of the seed copies' noise, as a fraction of each variable's range
CONSTRUCTION_ORDERS = ("index", "sweep")  # one constructed seed per planning order
DP_OFFSETS = 81  # lateral offsets in the construction grid
DP_MARGIN_CELLS = 2.0  # the construction keeps this far from every zone's wall [cells]
DP_OFFSETS_FINE = 241  # the repair's restart: a finer grid (31 m instead of 94 m at paper scale) ...
DP_MARGIN_FINE_CELLS = 1.0  # ... and a thinner margin, for gaps the default grid steps over
DP_REACH = 0.35  # grid spans +- this fraction of the track length (capped by the yaw reach)
DP_SEPARATION = 1.2  # construction prefers this multiple of the safety distance (horizontally)
DP_PENALTY = 1.0e6  # construction cost of a horizontal conflict [m]; the unit of "violations"
DP_PENALTY_ZONE = 1.0e7  # construction cost of a zone crossing or leaving the box [m] (10 violations)
DP_PENALTY_SOFT = 1.0e4  # construction cost of a near miss inside DP_SEPARATION [m]
DP_PENALTY_OVER = 1.0e4  # construction cost of passing over a polygon zone [m] (a detour up to 10 km is preferred)
PROMOTION_ROUNDS = 3  # re-plans with the boxed-in UAVs first (priority promotion)
POLISH_ITERS = 10
POLISH_BATCH = 49
POLISH_SIGMA = (0.01, 0.0005)  # first and last step scale, fraction of each variable's range
POLISH_DENSITY = 0.05  # probability that a polish step moves a coordinate
REPAIR_SEARCH_ROWS = 4000  # rows of one aimed search of the repair stage (model/repair.py)
REPAIR_RESTARTS = 1  # restarts of construction + optimizer + polish when the aimed search is not enough
REPAIR_ITER_FRACTION = 0.5  # a restart's iterations, as a fraction of the plan's

ProgressFn = Callable[[int, int, float], None]  # (iteration done, total iterations, best fitness)


def construct_detour(problem: Problem, order: str = "index") -> np.ndarray:
    """The detour construction of stage 1: one row (dim,) (see the module docstring).

    ``order`` of the prioritised planning: "index" (UAV 0, 1, ...: for a V the leader first, then
    the wings alternately) or "sweep" (across the formation from one side to the other, by the
    lateral offset of the start slots in the mean track frame)."""
    return _construct(problem, order)[0]


def _construct(problem: Problem, order: str, first: tuple[int, ...] = (),
               fine: bool = False) -> tuple[np.ndarray, int]:
    """(row (dim,), number of zone crossings / conflicts / box exits the programme could not
    avoid).

    Prioritised planning with priority promotion: after a pass over ``order``, the UAVs whose
    programme could not avoid a violation (boxed in by the UAVs planned before them, e.g. near a
    zone at the start or the goal) move to the front, in their order, and the pass is repeated,
    at most ``PROMOTION_ROUNDS`` times; the pass with the fewest violations is kept (the first on
    ties, so a clean first pass costs nothing extra).  ``first``: UAVs planned before all others
    (the repair's restart puts a plan's violators there), in that order; ``fine``: the grid of
    ``DP_OFFSETS_FINE`` offsets and the ``DP_MARGIN_FINE_CELLS`` margin (the restart's)."""
    enc = problem.enc
    M = enc.n_uav
    if order == "index":
        sequence = np.arange(M)
    elif order == "sweep":
        sequence = np.argsort(enc.starts_m[:, :2] @ enc.lateral_unit.mean(axis=0), kind="stable")
    else:
        raise ValueError(f"order must be 'index' or 'sweep', got {order!r}")
    if first:
        head = np.array(list(dict.fromkeys(int(u) for u in first)), dtype=np.int64)
        sequence = np.concatenate([head, sequence[~np.isin(sequence, head)]])
    best_row, best_hard = None, None
    modes = polygon_modes(problem, 2.0 * problem.model.cell_size_m)
    for _ in range(PROMOTION_ROUNDS + 1):
        row, hard = _construct_sequence(problem, sequence, modes, fine)
        if best_hard is None or hard.sum() < best_hard.sum():
            best_row, best_hard = row, hard
        if hard.sum() == 0:
            break
        failing = hard[sequence] > 0
        sequence = np.concatenate([sequence[failing], sequence[~failing]])
    assert best_row is not None and best_hard is not None
    return best_row, int(best_hard.sum())


def _construct_sequence(problem: Problem, sequence: np.ndarray,
                        modes: np.ndarray | None = None, fine: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """One prioritised pass in ``sequence``: (row (dim,), unavoidable violations per UAV (M,));
    ``modes`` the polygon zones' :func:`polygon_modes` (computed when None); ``fine``: see
    :func:`_construct`."""
    from gcs_planner.model.kernels import dp_polygon_args, lateral_dp_kernel

    enc = problem.enc
    model = problem.model
    M, D, N = enc.n_uav, enc.n_nodes_inner, enc.n_nodes
    cell = model.cell_size_m
    lat = np.zeros((M, N))
    others = np.zeros((0, N, 2))
    xy_all = np.zeros((M, N, 2))
    margin = DP_MARGIN_CELLS * cell  # from the zones' walls, and above the terrain floor
    zone_margin = (DP_MARGIN_FINE_CELLS if fine else DP_MARGIN_CELLS) * cell
    hard = np.zeros(M, dtype=np.int64)
    if modes is None:
        modes = polygon_modes(problem, margin)
    poly_args = dp_polygon_args(model, np.choose(modes, [0.0, DP_PENALTY_OVER, DP_PENALTY_ZONE]) if modes.size
                                else None)
    for m in sequence:  # prioritised: each UAV avoids the ones planned before it
        step = float(enc.step_x_m[m])
        dy_max = step * math.tan(math.radians(model.yaw_max_deg))
        reach = min(DP_REACH * float(enc.track_length_m[m]), (D + 1) // 2 * dy_max)
        ygrid = np.linspace(-reach, reach, DP_OFFSETS_FINE if fine else DP_OFFSETS)
        y, cost = lateral_dp_kernel(
            ygrid, step, D, dy_max, np.ascontiguousarray(enc.starts_m[m, :2]),
            np.ascontiguousarray(enc.along_unit[m]), np.ascontiguousarray(enc.lateral_unit[m]),
            model.nfz, zone_margin, others, model.safety_distance_m, DP_SEPARATION * model.safety_distance_m,
            np.asarray(model.box_m, dtype=float), DP_PENALTY_ZONE, DP_PENALTY_SOFT, DP_PENALTY, *poly_args)
        lat[m, 1:-1] = y
        hard[m] = int(cost // DP_PENALTY)
        xy = (enc.starts_m[m, None, :2] + np.arange(N)[:, None] * step * enc.along_unit[m]
              + lat[m, :, None] * enc.lateral_unit[m])
        others = np.concatenate([others, xy[None]], axis=0)
        xy_all[m] = xy
    others = xy_all
    # heights: the highest clearance floor under the two adjacent segments, plus a margin
    f = np.linspace(0.0, 1.0, 9)
    P = others[:, :-1, None, :] + f[None, None, :, None] * np.diff(others, axis=1)[:, :, None, :]
    floor = model.grid.height_m(P[..., 0], P[..., 1]).max(axis=2) + model.clearance_m  # (M, S)
    z = np.empty((M, N))
    z[:, 0] = enc.starts_m[:, 2]
    z[:, -1] = enc.goals_m[:, 2]
    z[:, 1:-1] = np.maximum(floor[:, :-1], floor[:, 1:]) + margin
    # the first and last segments hinge on the fixed start / goal height: raise node 1 (node D) so
    # the straight climb from the start (descent to the goal) clears the floor under it
    fl0 = model.grid.height_m(P[:, 0, 1:, 0], P[:, 0, 1:, 1]) + model.clearance_m + margin  # (M, 8)
    need = z[:, 0, None] + (fl0 - z[:, 0, None]) / f[None, 1:]
    z[:, 1] = np.maximum(z[:, 1], need.max(axis=1))
    flD = model.grid.height_m(P[:, -1, :-1, 0], P[:, -1, :-1, 1]) + model.clearance_m + margin
    need = z[:, -1, None] + (flD - z[:, -1, None]) / (1.0 - f[None, :-1])
    z[:, -2] = np.maximum(z[:, -2], need.max(axis=1))
    if modes.size:
        z = _polygon_heights(problem, others, z, modes, margin)
    z[:, 1:-1] = np.minimum(z[:, 1:-1], model.alt_max_m)
    return enc.clip(enc.encode_local(lat[None], z[None]))[0], hard


#: how the detour construction treats a polygon zone (:func:`polygon_modes`)
MODE_UNDER, MODE_OVER, MODE_AROUND = 0, 1, 2


def polygon_modes(problem: Problem, margin_m: float) -> np.ndarray:
    """(P,) how the construction passes each polygon zone: ``MODE_UNDER`` (ignored by the lateral
    programme, the heights kept below its floor; also a zone lower than the terrain floor or higher
    than z_max), ``MODE_OVER`` (a transition near it costs ``DP_PENALTY_OVER``, the heights are
    raised over its ceiling) or ``MODE_AROUND`` (costs ``DP_PENALTY_ZONE``: a detour).

    Under: the floor is at least ``margin`` above the construction's height over the zone (the
    highest terrain under its box + clearance + ``margin``).  Over: the ceiling + 2 ``margin``
    is below z_max."""
    model = problem.model
    ps = model.polygons
    modes = np.full(ps.n, MODE_AROUND, dtype=np.int64)
    for k in range(ps.n):
        x0, x1, y0, y1 = ps.box[k]
        gx, gy = np.meshgrid(np.linspace(x0, x1, 17), np.linspace(y0, y1, 17))
        ground = model.grid.height_m(gx, gy) + model.clearance_m
        if ps.floor[k] >= ground.max() + 2.0 * margin_m or ps.ceiling[k] <= ground.min() or ps.floor[k] >= model.alt_max_m:
            modes[k] = MODE_UNDER
        elif ps.ceiling[k] + 2.0 * margin_m <= model.alt_max_m:
            modes[k] = MODE_OVER
    return modes


def _polygon_heights(problem: Problem, xy: np.ndarray, z: np.ndarray, modes: np.ndarray, margin_m: float) -> np.ndarray:
    """Heights (M, N) of the construction adjusted to the polygon zones its horizontal path
    ``xy`` (M, N, 2) passes: both inner ends of a segment near a ``MODE_OVER`` zone at least
    ``margin`` over its ceiling, near a ``MODE_UNDER`` zone with a floor at most ``margin`` under
    it; the raised profile is then the lowest one above those bounds that keeps every step within
    the encoding's ``dz_max`` (so the clip into the bounds does not undo the climb)."""
    from gcs_planner.model.kernels import near_zone_2d

    enc = problem.enc
    ps = problem.model.polygons
    M, N = z.shape
    lo = z.copy()
    hi = np.full((M, N), np.inf)
    for m in range(M):
        for s in range(N - 1):
            a, b = xy[m, s], xy[m, s + 1]
            for k in np.nonzero((modes == MODE_OVER) | ((modes == MODE_UNDER) & np.isfinite(ps.floor)))[0]:
                if not near_zone_2d(ps.edges, ps.start[k], ps.start[k + 1], a[0], a[1], b[0], b[1], margin_m):
                    continue
                if modes[k] == MODE_OVER:
                    lo[m, s:s + 2] = np.maximum(lo[m, s:s + 2], ps.ceiling[k] + margin_m)
                else:
                    hi[m, s:s + 2] = np.minimum(hi[m, s:s + 2], ps.floor[k] - margin_m)
    lo[:, 0], lo[:, -1] = z[:, 0], z[:, -1]  # start and goal are fixed
    k = np.arange(N - 1)
    gap = np.abs(k[:, None] - k[None, :])  # (N-1, N-1) node distance
    env = np.max(lo[:, None, :-1] - gap[None] * enc.dz_max_m[:, None, None], axis=2)  # (M, N-1)
    out = z.copy()
    out[:, 1:-1] = np.minimum(np.maximum(env[:, 1:], z[:, 1:-1]), hi[:, 1:-1])
    return out


def seeded_rows(problem: Problem, n_agents: int, rng: np.random.Generator,
                first: tuple[int, ...] = (), fine: bool = False) -> tuple[np.ndarray, dict[str, Any]]:
    """Stage 1 as data: the seeded rows ``(k, dim)`` of the initial population (the optimizer
    draws the other ``n_agents - k`` uniformly) and what the construction found.

    ``k = max(#constructions kept, round(SEED_FRACTION * n_agents))``: the constructions with
    the fewest unavoidable violations, then noisy copies of them (std ``SEED_NOISE`` of each
    variable's range), clipped into the bounds.  ``first``, ``fine``: see :func:`_construct`."""
    built = [_construct(problem, order, first, fine) for order in CONSTRUCTION_ORDERS]
    fewest = min(h for _, h in built)  # keep the constructions with the fewest violations
    seeds = np.stack([x for x, h in built if h == fewest])
    b = problem.bounds
    k = max(len(seeds), int(round(SEED_FRACTION * n_agents)))
    base = seeds[np.arange(k - len(seeds)) % len(seeds)]
    noise = rng.standard_normal(base.shape) * (SEED_NOISE * (b[:, 1] - b[:, 0]))
    rows = np.clip(np.vstack([seeds, base + noise]), b[:, 0], b[:, 1])
    return rows, {"constructions": [int(h) for _, h in built], "seeded_rows": k}


def _polish(problem: Problem, x: np.ndarray, fx: float, rng: np.random.Generator) -> tuple[np.ndarray, float, int]:
    """Stage 2: local search around x; returns (best row, its fitness, rows evaluated).

    The MP-GWO repair of x first, then ``POLISH_ITERS`` batches of ``POLISH_BATCH`` sparse Gaussian
    steps (each coordinate moved with probability ``POLISH_DENSITY``) with a shrinking scale;
    the best so far is kept."""
    b = problem.bounds
    width = b[:, 1] - b[:, 0]
    rep = problem.repair(x[None])
    fr = problem.fun(rep)
    nfev = 1
    if fr[0] < fx:
        x, fx = rep[0], float(fr[0])
    for s in np.geomspace(POLISH_SIGMA[0], POLISH_SIGMA[1], POLISH_ITERS):
        move = rng.random((POLISH_BATCH, x.size)) < POLISH_DENSITY
        step = rng.standard_normal((POLISH_BATCH, x.size)) * (s * width)
        cand = np.clip(x + np.where(move, step, 0.0), b[:, 0], b[:, 1])
        fc = problem.fun(cand)
        nfev += POLISH_BATCH
        k = int(np.argmin(fc))
        if fc[k] < fx:
            x, fx = cand[k], float(fc[k])
    return x, fx, nfev


def plan_mission(
    scenario: Any,
    *,
    algorithm: str = "ni-gwo",
    n_agents: int | None = None,
    n_iter: int | None = None,
    seed: int | np.random.Generator | None = None,
    polish: bool = True,
    callback: Callable[[Any], bool | None] | None = None,
    progress: ProgressFn | None = None,
    problem: Problem | None = None,
) -> Plan:
    """Plan a synchronized multi-UAV mission over ``scenario`` (a :class:`gcs_planner.scenario.Scenario`).

    ``algorithm`` one of ``gcs_planner.optimize.ALGORITHMS``; ``n_agents`` / ``n_iter`` default to
    ``DEFAULT_BUDGETS`` (Table A2); ``seed`` None, an int or a Generator; ``polish`` turns the
    staged mode (detour-seeded initialisation + final polish) on or off; ``callback`` is passed to
    the optimizer (``callback(intermediate OptimizeResult) -> True`` stops); ``progress(i, n, best)``
    is called after each iteration.  Returns a :class:`Plan` whose ``success`` says whether it is
    free of no-fly-zone crossings and conflicts (an infeasible plan is not an exception).
    """
    from gcs_planner.optimize import ALGORITHMS, DEFAULT_BUDGETS, minimize

    if algorithm not in ALGORITHMS:
        raise ConfigError(f"unknown algorithm {algorithm!r}; choose one of {', '.join(ALGORITHMS)}",
                          field="algorithm")
    d_agents, d_iter = DEFAULT_BUDGETS[algorithm]
    n_agents = int(d_agents if n_agents is None else n_agents)
    n_iter = int(d_iter if n_iter is None else n_iter)
    if n_agents < 4 or n_iter < 1:
        raise ConfigError(f"need at least 4 agents and 1 iteration, got {n_agents} x {n_iter}",
                          field="budget")
    int_seed = int(seed) if isinstance(seed, (int, np.integer)) else None
    rng = np.random.default_rng(seed)
    rng_init, rng_opt, rng_pol = rng.spawn(3)

    t0 = time.perf_counter()
    if problem is None:
        problem = build_problem(scenario)
    init = None
    stages: dict[str, Any] = {"polish": bool(polish)}
    if polish:
        t1 = time.perf_counter()
        init, info = seeded_rows(problem, n_agents, rng_init)
        stages.update(info)
        stages["construction_s"] = time.perf_counter() - t1

    def _cb(res: Any) -> bool | None:
        if progress is not None:
            progress(int(res.nit), n_iter, float(res.fun))
        return callback(res) if callback is not None else None

    watch = progress is not None or callback is not None  # a snapshot per iteration costs copies
    res = minimize(problem.fun, problem.bounds, method=algorithm, n_agents=n_agents, maxiter=n_iter,
                   rng=rng_opt, callback=_cb if watch else None, init=init, components=problem.components,
                   fitness_of=problem.fitness_of, repair=problem.repair)
    x, fx, nfev = np.asarray(res.x, dtype=float), float(res.fun), int(res.nfev)
    if polish:
        x, fx, extra = _polish(problem, x, fx, rng_pol)
        nfev += extra
        stages["polish_rows"] = extra
        stages["optimizer_best"] = float(res.fun)
    runtime = time.perf_counter() - t0
    params = dict(res.params or {})
    params["stages"] = stages
    plan = problem.to_plan(x, res, algorithm=algorithm, seed=int_seed, n_agents=n_agents, n_iter=int(res.nit),
                           nfev=nfev, runtime_s=runtime, params=params)
    if polish and res.status != 99:  # stage 3, only for a plan left with a crossing or a conflict
        plan = _repair_stage(plan, problem, x, fx, rng.spawn(1)[0], t0, res, algorithm, n_agents, n_iter)
    if res.message and "callback" in res.message:
        plan = replace(plan, message=f"{plan.message}; {res.message}")
    return plan


def repair_budget_rows(n_agents: int, n_iter: int) -> int:
    """The most rows the repair stage may evaluate (two aimed searches and REPAIR_RESTARTS
    restarts of REPAIR_ITER_FRACTION of the iterations, each with its polish and aimed search)."""
    restart = n_agents * max(2, math.ceil(REPAIR_ITER_FRACTION * n_iter)) + 1 + POLISH_ITERS * POLISH_BATCH
    return REPAIR_SEARCH_ROWS + REPAIR_RESTARTS * (restart + REPAIR_SEARCH_ROWS)


def _repair_stage(plan: Plan, problem: Problem, x: np.ndarray, fx: float, rng: np.random.Generator,
                  t0: float, res: Any, algorithm: str, n_agents: int, n_iter: int) -> Plan:
    """Stage 3 (``model/repair.py``): a plan that is feasible gets ``metrics["repair"]`` saying so
    and is otherwise the same; an infeasible one is repaired within :func:`repair_budget_rows`."""
    budget = repair_budget_rows(n_agents, n_iter)
    if plan.metrics["feasible"]:
        rec = {"needed": False, "rows": 0, "restarts": 0, "wall_s": 0.0, "budget_rows": budget}
        return replace(plan, metrics={**plan.metrics, "repair": rec})
    from gcs_planner.model.repair import repair_row
    from gcs_planner.optimize import minimize

    iters = max(2, math.ceil(REPAIR_ITER_FRACTION * n_iter))

    def restart(first: tuple[int, ...], g: np.random.Generator) -> tuple[np.ndarray, float, int]:
        g_init, g_opt, g_pol = g.spawn(3)
        init, _ = seeded_rows(problem, n_agents, g_init, first=first, fine=True)
        r = minimize(problem.fun, problem.bounds, method=algorithm, n_agents=n_agents, maxiter=iters, rng=g_opt,
                     init=init, components=problem.components, fitness_of=problem.fitness_of, repair=problem.repair)
        xr, fr, extra = _polish(problem, np.asarray(r.x, dtype=float), float(r.fun), g_pol)
        return xr, fr, int(r.nfev) + extra

    out = repair_row(problem, x, fx, rng, restart=restart, restarts=REPAIR_RESTARTS, max_rows=REPAIR_SEARCH_ROWS)
    rec = {**out.record(problem.enc.n_nodes - 1), "budget_rows": budget}
    params = {**plan.algorithm_params, "stages": {**plan.algorithm_params.get("stages", {}), "repair": rec}}
    return problem.to_plan(out.x, res, algorithm=plan.algorithm, seed=plan.seed, n_agents=plan.n_agents,
                           n_iter=plan.n_iter, nfev=plan.nfev + out.rows, runtime_s=time.perf_counter() - t0,
                           params=params, extra_metrics={"repair": rec})
