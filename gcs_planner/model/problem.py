"""`build_problem(scenario) -> Problem`: the paper's model as an optimization problem.

The optimizer only sees ``problem.fun(X) -> (n_agents,)`` with ``X`` shaped ``(n_agents, dim)``
and ``problem.bounds`` ``(dim, 2)``; MP-GWO also uses ``problem.components`` ``(n_agents, 4)``
and ``problem.repair``.  ``problem.to_plan(x, result)`` turns the best row into a
:class:`gcs_planner.plan.Plan` with costs and exact metrics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs_planner.model.costs import (BAND_MARGIN_CELLS, RAW_TERMS, TERMS, CostModel, combine, node_violations,
                                     pair_segment_candidates,
                                     raw_terms_numpy, sample_terrain, weighted)
from gcs_planner.model.encoding import Encoding, assign_goal_slots, build_encoding, common_timestamp_range
from gcs_planner.model.metrics import evaluate_metrics
from gcs_planner.model.polygons import area_set, polygon_set
from gcs_planner.plan import NoFlyZoneM, Plan


def _numba_available() -> bool:
    """numba is installed (found, not imported: importing it costs 0.3-0.6 s, paid only by the
    kernels that need it)."""
    import importlib.util

    return importlib.util.find_spec("numba") is not None


#: repair batches from this size use the numba node test; smaller ones (the polish repairs one row)
#: use numpy, the same booleans, so a default plan never waits for that kernel's compilation
REPAIR_NUMBA_MIN_ROWS = 16


@dataclass(frozen=True, slots=True, kw_only=True)
class Problem:
    """The planning model of one scenario.  Shapes: M UAVs, D inner nodes, N = D + 2,
    dim = M * D * 2."""

    scenario: Any  # gcs_planner.scenario.Scenario
    enc: Encoding
    model: CostModel
    backend: str = "numba"  # "numba" (fused kernel) or "numpy" (reference)
    #: (M,) goal slot of UAV m (row m of ``scenario.goals_m()``; UAV m = sysid m + 1 starts at
    #: start slot m); the identity unless :func:`build_problem` assigned the slots
    goal_slots: np.ndarray | None = None
    counter: list[int] = field(default_factory=lambda: [0])  # rows evaluated through fun/components

    # ----------------------------------------------------------------- shape
    @property
    def dim(self) -> int:
        return self.enc.dim

    @property
    def bounds(self) -> np.ndarray:
        """(dim, 2) [low, high]: |V_y| <= V_x tan ψ_max [m/s], |dz| <= V_x t_s tan φ_max [m]."""
        return self.enc.bounds()

    @property
    def t_s(self) -> float:
        """Common timestamp [s]."""
        return self.enc.t_s

    @property
    def times_s(self) -> np.ndarray:
        """(N,) shared node times [s]."""
        return self.enc.times_s

    @property
    def nfev(self) -> int:
        """Rows evaluated so far through :meth:`fun` / :meth:`components` / :meth:`costs`."""
        return self.counter[0]

    # ----------------------------------------------------------------- evaluation
    def raw_terms(self, X: np.ndarray) -> np.ndarray:
        """X (n_agents, dim) -> (n_agents, 6) raw terms ``RAW_TERMS``."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if X.shape[1] != self.dim:
            raise ValueError(f"X must be (n_agents, {self.dim}), got {X.shape}")
        self.counter[0] += X.shape[0]
        if self.backend == "numba":
            from gcs_planner.model.kernels import raw_terms_numba

            return raw_terms_numba(self.model, X)
        return raw_terms_numpy(self.model, X)

    def components(self, X: np.ndarray) -> np.ndarray:
        """(n_agents, 4) unweighted [length, threat, chara, coord] (eq. 6, 8, 15, 16)."""
        return combine(self.raw_terms(X))

    def fun(self, X: np.ndarray) -> np.ndarray:
        """(n_agents,) fitness of eq. 18."""
        return weighted(self.model, self.components(X))

    def fitness_of(self, components: np.ndarray) -> np.ndarray:
        """(n_agents, 4) :meth:`components` -> (n_agents,) fitness of eq. 18 (``fun`` without
        evaluating again)."""
        return weighted(self.model, np.asarray(components, dtype=float))

    __call__ = fun

    def costs(self, X: np.ndarray) -> dict[str, np.ndarray]:
        """Each term separately: {length, threat, yaw, pitch, height, chara, coord, fitness} ->
        (n_agents,)."""
        raw = self.raw_terms(X)
        comp = combine(raw)
        out = {name: raw[:, k] for k, name in enumerate(RAW_TERMS)}
        out["chara"] = comp[:, 2]
        out["fitness"] = weighted(self.model, comp)
        return out

    def decode(self, X: np.ndarray) -> np.ndarray:
        """X (n_agents, dim) -> waypoints (n_agents, M, N, 3) ENU [m]."""
        return self.enc.decode(np.atleast_2d(X))

    def encode(self, waypoints_m: np.ndarray) -> np.ndarray:
        """Waypoints (n_agents, M, N, 3) -> X (n_agents, dim), clipped into the bounds."""
        return self.enc.clip(self.enc.encode(waypoints_m))

    def repair(self, X: np.ndarray) -> np.ndarray:
        """MP-GWO repair: every intermediate node that violates a constraint (inside a no-fly zone,
        below terrain + clearance, above z_max, outside the x/y box) is replaced by the midpoint
        of its neighbours (lateral offset and height), in two passes (odd then even nodes, so
        neighbours are never both moved at once); the result is re-encoded and clipped to the
        bounds.  X (n_agents, dim) -> new (n_agents, dim)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if self.backend == "numba" and X.shape[0] >= REPAIR_NUMBA_MIN_ROWS:  # MP-GWO's whole pack
            from gcs_planner.model.kernels import node_violations_numba

            bad = node_violations_numba(self.model, X)  # (n, M, D)
        else:
            bad = node_violations(self.model, X)
        if not bad.any():
            return X.copy()
        lat, z = self.enc.local(X)  # (n, M, N)
        for parity in (1, 0):
            sel = bad.copy()
            sel[:, :, parity::2] = False  # keep nodes n = k + 1 with n % 2 == parity
            mask = np.zeros(lat.shape, dtype=bool)
            mask[:, :, 1:-1] = sel
            lat = np.where(mask, 0.5 * (np.roll(lat, 1, axis=2) + np.roll(lat, -1, axis=2)), lat)
            z = np.where(mask, 0.5 * (np.roll(z, 1, axis=2) + np.roll(z, -1, axis=2)), z)
        return self.enc.clip(self.enc.encode_local(lat, z))

    # ----------------------------------------------------------------- results
    def metrics(self, waypoints_m: np.ndarray) -> dict[str, Any]:
        """Exact metrics of one path set (M, N, 3) at the shared times."""
        sc = self.scenario
        lim = sc.limits
        return evaluate_metrics(
            waypoints_m, self.times_s, nfz=self.model.nfz, terrain=sc.terrain,
            clearance_m=lim.clearance_m, alt_max_m=lim.alt_max_m, yaw_max_deg=lim.yaw_max_deg,
            pitch_max_deg=lim.pitch_max_deg, safety_distance_m=lim.safety_distance_m,
            speed_min_mps=lim.speed_min_mps, speed_max_mps=lim.speed_max_mps,
            cell_size_m=self.model.cell_size_m, polygons=self.model.polygons, area=self.model.area,
        )

    def to_plan(self, x: np.ndarray, result: Any = None, *, algorithm: str = "", seed: int | None = None,
                n_agents: int = 0, n_iter: int = 0, nfev: int | None = None, runtime_s: float | None = None,
                params: dict | None = None, extra_metrics: dict | None = None) -> Plan:
        """The plan of one row ``x`` (dim,).  ``result`` (an OptimizeResult) supplies the
        convergence histories, nit, nfev, runtime and parameters unless given explicitly."""
        x = np.asarray(x, dtype=float).reshape(1, -1)
        sc = self.scenario
        wp = self.decode(x)[0]
        raw = self.raw_terms(x)
        self.counter[0] -= 1  # reporting is not part of the search budget
        comp = combine(raw)[0]
        fit = float(weighted(self.model, comp[None])[0])
        costs = {name: float(raw[0, k]) for k, name in enumerate(RAW_TERMS)}
        costs.update({name: float(comp[k]) for k, name in enumerate(TERMS)})
        costs["fitness"] = fit
        met = self.metrics(wp)
        met["t_s"] = self.t_s
        if self.goal_slots is not None:
            met["goal_slots"] = [int(k) for k in self.goal_slots]
        if extra_metrics:
            met.update(extra_metrics)
        get = (lambda k, d: getattr(result, k, d)) if result is not None else (lambda k, d: d)
        best = np.asarray(get("best_history", np.zeros(0)), dtype=float)
        mean = np.asarray(get("mean_history", np.zeros(0)), dtype=float)
        ok = bool(met["feasible"])
        if ok:
            msg = "feasible: no no-fly-zone crossing, no conflict"
        else:  # which UAVs, zone and segment, by how much (imported here: a feasible plan never needs it)
            from gcs_planner.model.repair import describe, violations_of_metrics

            msg = (f"infeasible: {met['nfz_crossings']} no-fly-zone crossing(s), {met['conflicts']} conflict(s)"
                   + (f", {met['area_exits']} exit(s) from the operating area" if met["area_exits"] else "")
                   + ": " + describe(violations_of_metrics(met, float(self.model.safety_distance_m)), wp.shape[1] - 1))
        lim = sc.limits
        return Plan(
            scenario_name=sc.name,
            origin=sc.origin,
            waypoints_m=wp,
            times_s=self.times_s,
            nfz=tuple(NoFlyZoneM(x_m=float(a), y_m=float(b), radius_m=float(r), height_m=float(h))
                      for a, b, r, h in self.model.nfz),
            polygons=self.model.polygons.zones,
            area_m=self.model.area.ring_m,
            safety_distance_m=float(lim.safety_distance_m),
            speed_min_mps=float(lim.speed_min_mps),
            speed_max_mps=float(lim.speed_max_mps),
            algorithm=algorithm or str(get("method", "")),
            algorithm_params=dict(params if params is not None else (get("params", {}) or {})),
            seed=seed,
            n_agents=int(n_agents),
            n_iter=int(n_iter or get("nit", 0)),
            nfev=int(nfev if nfev is not None else get("nfev", 0)),
            runtime_s=float(runtime_s if runtime_s is not None else get("wall_time_s", 0.0)),
            fitness=fit,
            costs=costs,
            metrics=met,
            convergence_best=best,
            convergence_mean=mean,
            success=ok,
            message=msg,
            scenario=sc.to_dict(),
        )


def _deg(obj: Any, name: str) -> float:
    val = getattr(obj, f"{name}_deg", None)
    if val is None:
        return math.degrees(getattr(obj, f"{name}_rad"))
    return float(val)


def _plan_polygons(scenario: Any) -> tuple:
    """The scenario's polygon zones as PolygonZoneM (a Scenario's ``plan_polygons()``, or the
    ``polygons`` a replan's remaining problem carries)."""
    if hasattr(scenario, "plan_polygons"):
        return tuple(scenario.plan_polygons())
    return tuple(getattr(scenario, "polygons", ()))


def build_problem(scenario: Any, *, backend: str | None = None, t_s: float | None = None,
                  assign_goals: bool | None = None) -> Problem:
    """The model of ``scenario`` (see SCENARIO_API): encoding with ``t_s`` (default the midpoint of
    the common timestamp range), terrain resampled for the costs, weights and limits.
    ``backend`` "numba" (default when numba imports) or "numpy".

    ``assign_goals``: match the UAVs to the goal slots jointly (:func:`assign_goal_slots`, no
    crossing straight tracks) instead of UAV m -> goal slot m.  None (default): only for a
    :class:`gcs_planner.scenario.Scenario`, whose goals are interchangeable formation slots (a
    replan keeps each vehicle's own goal); the identity is kept if the matched tracks could not
    share a timestamp.  The matching is in ``Problem.goal_slots`` and the plan's
    ``metrics["goal_slots"]``."""
    lim = scenario.limits
    src = getattr(scenario, "source", None)
    b = scenario.bounds
    cell = float(getattr(scenario, "cell_size_m", 1.0) or 1.0)
    grid = sample_terrain(scenario.terrain, b.x_min_m, b.x_max_m, b.y_min_m, b.y_max_m, spacing_m=cell)
    band_m = float(lim.alt_max_m) - (float(grid.values_m.min()) + float(lim.clearance_m))
    starts, goals = np.asarray(scenario.starts_m(), dtype=float), np.asarray(scenario.goals_m(), dtype=float)
    if assign_goals is None:
        from gcs_planner.scenario import Scenario

        assign_goals = isinstance(scenario, Scenario)
    slots = None
    if assign_goals:
        slots = assign_goal_slots(starts, goals)
        lo, hi = common_timestamp_range(np.linalg.norm(goals[slots, :2] - starts[:, :2], axis=1),
                                        int(scenario.n_waypoints), float(lim.speed_min_mps),
                                        float(lim.speed_max_mps))
        if lo > hi * (1 + 1e-12) or (t_s is not None and not lo * (1 - 1e-9) <= t_s <= hi * (1 + 1e-9)):
            slots = np.arange(len(starts), dtype=np.int64)  # matched tracks cannot share a timestamp
        goals = goals[slots]
    enc = build_encoding(
        starts, goals, n_inner=int(scenario.n_waypoints),
        speed_min_mps=float(lim.speed_min_mps), speed_max_mps=float(lim.speed_max_mps),
        yaw_max_rad=math.radians(_deg(lim, "yaw_max")), pitch_max_rad=math.radians(_deg(lim, "pitch_max")),
        t_s=t_s, dz_cap_m=max(band_m, 0.0) or None, source=src,
    )
    w = scenario.weights
    model = CostModel(
        enc=enc,
        nfz=np.ascontiguousarray(np.asarray(scenario.nfz_array(), dtype=float).reshape(-1, 4)),
        grid=grid,
        box_m=(float(b.x_min_m), float(b.x_max_m), float(b.y_min_m), float(b.y_max_m)),
        alt_max_m=float(lim.alt_max_m),
        clearance_m=float(lim.clearance_m) + BAND_MARGIN_CELLS * cell,
        yaw_max_deg=_deg(lim, "yaw_max"),
        pitch_max_deg=_deg(lim, "pitch_max"),
        safety_distance_m=float(lim.safety_distance_m),
        cell_size_m=cell,
        weights=(float(w.length), float(w.threat), float(w.chara), float(w.coord)),
        coord_penalty=float(w.coord_penalty),
        pair_candidates=pair_segment_candidates(enc, float(lim.safety_distance_m)),
        polygons=polygon_set(_plan_polygons(scenario)),
        area=area_set(tuple(getattr(scenario, "area_m", ()))),
    )
    if model.polygons.n:
        from dataclasses import replace

        from gcs_planner.model.polygons import track_candidates

        model = replace(model, poly_track=track_candidates(model.polygons, enc.starts_m, enc.along_unit,
                                                           enc.lateral_unit, enc.step_x_m, enc.n_nodes - 1))
    if backend is None:
        backend = "numba" if _numba_available() else "numpy"
    if backend not in ("numba", "numpy"):
        raise ValueError(f"backend must be 'numba' or 'numpy', got {backend!r}")
    return Problem(scenario=scenario, enc=enc, model=model, backend=backend, goal_slots=slots)
