"""Closed-loop simulation of a :class:`~gcs_planner.plan.Plan` with moving obstacles, each vehicle
driven by the DWA local planner (:mod:`gcs_planner.dwa`) around its planned path.

Every vehicle starts airborne at its first node with its planned initial velocity, and is driven
at ``1 / dt_s`` Hz: each control step it gets one :func:`~gcs_planner.dwa.dwa_control` decision
with the traffic and the other fleet vehicles (their current positions and velocities) as
obstacles; the plant is :func:`gcs_planner.dwa.vehicle_model.step` (the same kinematic multirotor as
``sitl_mock``) with ``cfg.limits()``.  A vehicle that comes within ``goal_tol_m`` of its goal has
arrived and hovers there (it stays an obstacle for the others).  The run ends when all arrived or
at ``t_max_s``.

Also :func:`crossing_encounters`: seeded random encounters, each one obstacle whose straight
track crosses a vehicle's planned path at the time the vehicle is there.

Metrics (:attr:`SimResult.metrics`, plain JSON types):

- ``collisions_obstacle``: events where a vehicle came closer to an obstacle than
  ``r_vehicle + r_obstacle`` (an event = entering that state; a pair inside for several steps
  counts once); ``collisions_vehicle``: two vehicles closer than ``2 r_vehicle``;
  ``separation_violations``: two vehicles closer than the plan's ``safety_distance_m``;
- ``nfz_entries`` (a vehicle's centre entering a zone cylinder or polygon prism) and ``nfz_time_s``;
- ``min_obstacle_clearance_m`` = min(distance - r_vehicle - r_obstacle) (negative = collision),
  ``min_vehicle_separation_m`` (centre to centre);
- deviation from the plan: ``max/mean_cross_track_m`` (distance to the planned polyline) and
  ``max/mean_sync_error_m`` (distance to the planned position at the same time);
- ``arrival_time_s`` per vehicle (None if it did not arrive), ``planned_arrival_s``,
  ``arrival_delay_s`` = arrival - planned arrival; DWA mode counts.

Pure: no I/O, no clock; one seeded Generator per entry point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from gcs_planner.dwa.control import DwaConfig, DwaMode, Obstacles, Reference, dwa_control
from gcs_planner.plan import Plan, split_zones
from gcs_planner.dwa.traffic import Traffic, straight_obstacle
from gcs_planner.dwa.vehicle_model import step

__all__ = ["SimResult", "crossing_encounters", "simulate", "summarize", "MODES"]

MODES = (DwaMode.FOLLOW, DwaMode.AVOID, DwaMode.BRAKE)  # mode codes 0, 1, 2 in SimResult.modes
_MODE_CODE = {m: i for i, m in enumerate(MODES)}


@dataclass(frozen=True, slots=True, kw_only=True)
class SimResult:
    """One closed-loop run.  M vehicles, K obstacles, T + 1 recorded instants."""

    times_s: np.ndarray  # (T+1,) [s]
    pos_m: np.ndarray  # (M, T+1, 3) flown positions [m, ENU]
    vel_mps: np.ndarray  # (M, T+1, 3) velocities [m/s, ENU]
    cmd_mps: np.ndarray  # (M, T, 3) DWA commands [m/s, ENU]
    modes: np.ndarray  # (M, T) int8 DWA mode code (index into MODES; -1 once arrived)
    obstacle_pos_m: np.ndarray  # (T+1, K, 3) obstacle positions [m, ENU]
    obstacle_radius_m: np.ndarray  # (K,) [m]
    obstacle_ids: tuple[int, ...]  # ICAO addresses
    planned_m: np.ndarray  # (M, N, 3) the plan's waypoints [m, ENU]
    planned_times_s: np.ndarray  # (N,) [s]
    arrival_time_s: np.ndarray  # (M,) first time within goal_tol_m of the goal [s]; nan if never
    metrics: dict[str, Any] = field(default_factory=dict)  # see the module docstring

    @property
    def arrived(self) -> np.ndarray:
        """(M,) bool."""
        return np.isfinite(self.arrival_time_s)


def _events(flag: np.ndarray) -> int:
    """Number of False -> True transitions along axis 0 of a (T, ...) bool array (start counts)."""
    if flag.shape[0] == 0:
        return 0
    prev = np.concatenate([np.zeros((1,) + flag.shape[1:], dtype=bool), flag[:-1]])
    return int(np.sum(flag & ~prev))


def _polyline_distance(p: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Distance from (T, 3) points to the polyline through (N, 3) nodes: (T,)."""
    a, b = nodes[:-1], nodes[1:]
    ab = b - a
    ap = p[:, None, :] - a[None]
    u = np.clip(np.einsum("tgk,gk->tg", ap, ab) / np.maximum(np.einsum("gk,gk->g", ab, ab), 1e-12), 0, 1)
    return np.linalg.norm(ap - u[..., None] * ab[None], axis=2).min(axis=1)


def simulate(
    plan: Plan,
    traffic: Traffic | None = None,
    *,
    cfg: DwaConfig | None = None,
    dt_s: float = 0.1,
    t_max_s: float | None = None,
    goal_tol_m: float | None = None,
    static_obstacles: bool = False,
    obs_noise_m: float = 0.0,
    seed: int | np.random.Generator | None = None,
    zone_events: Sequence[Any] = (),
    replan_delay_s: float | None = None,
    replan_budget: tuple[int, int] | None = None,
) -> SimResult:
    """Fly ``plan`` in closed loop with DWA against ``traffic``.

    Args:
        plan: the planned mission (ENU metres, shared times).
        traffic: moving obstacles in the plan's frame (None = none).
        cfg: DWA parameters (default :meth:`DwaConfig.from_plan`); its ``limits()`` are the plant's.
        dt_s: control and plant step [s] (also the DWA rollout step unless cfg says otherwise).
        t_max_s: stop time [s] (default 2 x the planned arrival + 10 s).
        goal_tol_m: arrival radius [m] (default 2 x cfg.radius_m).
        static_obstacles: give DWA the traffic with zero velocity (what prediction buys).
        obs_noise_m: std of Gaussian noise on the observed obstacle positions [m] (0 = exact).
        seed: seed or Generator for the observation noise (unused when ``obs_noise_m`` is 0).
        zone_events: zones appearing at plan times (objects with ``t_s`` and ``zones``, e.g.
            :class:`gcs_planner.scenario.zones.ZoneEvent`), replanned as the live loop does: the DWA
            keeps out of a new zone from the step it appears, the remaining formation is replanned
            (:func:`gcs_planner.replan.replan`) from the vehicles' state at that step, and every
            vehicle switches to the new plan ``replan_delay_s`` later (None: the replan's measured
            wall time, rounded up to a step, as the live loop's worker takes).  A replan that fails
            keeps the current plan (the DWA still avoids the zone).  ``metrics["replans"]`` lists them.
        replan_budget: NI-GWO agents x iterations of a replan (None: ``REPLAN_BUDGET``).
    """
    if not dt_s > 0:
        raise ValueError("simulate: dt_s must be > 0")
    cfg = cfg if cfg is not None else DwaConfig.from_plan(plan)
    rng = np.random.default_rng(seed)
    traffic = traffic if traffic is not None else Traffic()
    lim = cfg.limits()
    m_n = plan.n_vehicles
    t_plan = plan.arrival_time_s
    t_max = float(t_max_s) if t_max_s is not None else 2.0 * t_plan + 10.0
    n_steps = int(math.ceil(t_max / dt_s - 1e-9))
    tol = float(goal_tol_m) if goal_tol_m is not None else 2.0 * cfg.radius_m
    refs = [Reference.from_plan(plan, i) for i in range(m_n)]
    goals = plan.waypoints_m[:, -1]
    nfz = np.array([[z.x_m, z.y_m, z.radius_m, z.height_m] for z in plan.nfz]).reshape(-1, 4)
    polys = list(plan.polygons)  # polygon prisms, kept out of like the cylinders
    ps = _polygon_set(polys)
    k_n = traffic.n_obstacles
    r_obs = traffic.radii_m

    pos = np.empty((m_n, n_steps + 1, 3))
    vel = np.empty_like(pos)
    cmd = np.zeros((m_n, n_steps, 3))
    modes = np.full((m_n, n_steps), -1, dtype=np.int8)
    pos[:, 0] = plan.waypoints_m[:, 0]
    vel[:, 0] = (plan.waypoints_m[:, 1] - plan.waypoints_m[:, 0]) / (plan.times_s[1] - plan.times_s[0])
    from gcs_planner.dwa.vehicle_model import clip_velocity

    vel[:, 0] = clip_velocity(vel[:, 0], lim)
    arrival = np.full(m_n, np.nan)
    done = np.linalg.norm(pos[:, 0] - goals, axis=1) < tol
    arrival[done] = 0.0
    prev: list[np.ndarray | None] = [None] * m_n
    events = sorted(zone_events, key=lambda e: e.t_s)
    zone_t = np.zeros(nfz.shape[0])  # (Z,) time each zone appeared [s]
    poly_t = np.zeros(len(polys))  # (P,) time each polygon zone appeared [s]
    plans = [(0.0, plan)]  # (switch time, plan in force from then)
    replans: list[dict[str, Any]] = []
    pending: tuple[float, Any, dict[str, Any]] | None = None  # (switch time, new plan, event)
    world = None
    last = n_steps
    for k in range(n_steps):  # loop over time steps; vehicles are a short loop (one DWA each)
        t = k * dt_s
        if pending is not None and t >= pending[0] - 1e-9:  # the switch: every vehicle at once
            plans.append((t, pending[1]))
            refs = [Reference.from_plan(pending[1], i) for i in range(m_n)]
            pending[2]["t_switch_s"] = t
            pending = None
        while events and events[0].t_s <= t + 1e-9:
            ev = events.pop(0)
            new_c, new_p = split_zones(ev.zones)
            new_z = np.array([[z.x_m, z.y_m, z.radius_m, z.height_m] for z in new_c]).reshape(-1, 4)
            nfz = np.vstack([nfz, new_z])  # the DWA keeps out of it from now on
            zone_t = np.concatenate([zone_t, np.full(new_z.shape[0], t)])
            if new_p:
                polys += new_p
                ps = _polygon_set(polys)
                poly_t = np.concatenate([poly_t, np.full(len(new_p), t)])
            zone_set = (*split_zones(nfz)[0], *polys)
            world, pending = _replan_in_sim(plans[-1][1], pos[:, k], vel[:, k], t, zone_set, ~done, world, dt_s,
                                            replan_delay_s, replan_budget, len(replans) + 1, replans)
        p_now, v_now = pos[:, k], vel[:, k]
        o_pos = traffic.positions_m(t)
        o_vel = np.zeros((k_n, 3)) if static_obstacles else traffic.velocities_mps(t)
        if obs_noise_m > 0 and k_n:
            o_pos = o_pos + rng.normal(0.0, obs_noise_m, o_pos.shape)
        for i in range(m_n):
            if done[i]:
                continue
            others = np.arange(m_n) != i
            obs = Obstacles(pos_m=np.concatenate([o_pos, p_now[others]]),
                            vel_mps=np.concatenate([o_vel, v_now[others]]),
                            radius_m=np.concatenate([r_obs, np.full(m_n - 1, cfg.radius_m)]))
            d = dwa_control(pos_m=p_now[i], vel_mps=v_now[i], t_s=t, ref=refs[i], obstacles=obs, nfz=nfz,
                            cfg=cfg, prev_cmd_mps=prev[i], polygons=ps)
            cmd[i, k] = d.cmd_vel_mps
            prev[i] = d.cmd_vel_mps
            modes[i, k] = _MODE_CODE[d.mode]
        new_p, new_v = step(p_now, v_now, cmd[:, k], dt_s, lim)
        new_p[done], new_v[done] = p_now[done], 0.0  # arrived vehicles hover at their goal
        pos[:, k + 1], vel[:, k + 1] = new_p, new_v
        reached = ~done & (np.linalg.norm(new_p - goals, axis=1) < tol)
        arrival[reached] = (k + 1) * dt_s
        done |= reached
        if np.all(done):
            last = k + 1
            break
    pos, vel, cmd, modes = pos[:, : last + 1], vel[:, : last + 1], cmd[:, :last], modes[:, :last]
    times = dt_s * np.arange(last + 1)
    o_track = traffic.positions_m(times) if k_n else np.zeros((last + 1, 0, 3))
    zones = _ZoneTimes(nfz=nfz, zone_t=zone_t, polygons=ps, poly_t=poly_t)
    metrics = _metrics(plans, cfg, pos, times, o_track, r_obs, zones, arrival, modes)
    metrics["replans"] = replans
    if replans:
        sw = [r["t_switch_s"] for r in replans if r.get("t_switch_s") is not None]
        metrics["nfz_entries_after_switch"] = _zone_entries(pos, times, zones, min(sw)) if sw else None
    return SimResult(times_s=times, pos_m=pos, vel_mps=vel, cmd_mps=cmd, modes=modes, obstacle_pos_m=o_track,
                     obstacle_radius_m=r_obs, obstacle_ids=traffic.ids, planned_m=plan.waypoints_m,
                     planned_times_s=plan.times_s, arrival_time_s=arrival, metrics=metrics)


def _polygon_set(polys: Sequence[Any]) -> Any:
    """The DWA's PolygonSet of the polygon zones, None without any."""
    if not polys:
        return None
    from gcs_planner.model.polygons import polygon_set

    return polygon_set(polys)


@dataclass(frozen=True, slots=True, kw_only=True)
class _ZoneTimes:
    """The zones of a simulation and when each appeared."""

    nfz: np.ndarray  # (Z, 4) cylinders
    zone_t: np.ndarray  # (Z,) [s]
    polygons: Any  # PolygonSet of the P prisms, or None
    poly_t: np.ndarray  # (P,) [s]

    @property
    def n(self) -> int:
        return int(self.nfz.shape[0] + self.poly_t.shape[0])


def _replan_in_sim(plan: Plan, pos: np.ndarray, vel: np.ndarray, t: float, nfz: Any, active: np.ndarray,
                   world: Any, dt_s: float, delay_s: float | None, budget: tuple[int, int] | None, n: int,
                   log: list[dict[str, Any]]) -> tuple[Any, tuple[float, Plan, dict[str, Any]] | None]:
    """One replan of the simulation, the live loop's way: (world, (switch time, plan, event) or None)."""
    from gcs_planner.errors import GcsPlannerError
    from gcs_planner.replan import ReplanState, plan_world, replan, replan_event

    if world is None:
        world = plan_world(plan)  # the first replan's plan is the flight's: its terrain and limits
    try:
        rp = replan(plan, ReplanState(pos_m=pos, vel_mps=vel, t_plan_s=t, active=active), nfz, reason="zone event",
                    world=world, seed=n, n_agents=budget[0] if budget else None, n_iter=budget[1] if budget else None)
    except GcsPlannerError as exc:
        log.append({"n": n, "reason": "zone event", "t_start_s": t, "error": str(exc), "t_switch_s": None})
        return world, None
    ev = replan_event(rp, n=n)
    ev["t_switch_s"] = None
    log.append(ev)
    lag = rp.runtime_s if delay_s is None else float(delay_s)
    return world, (t + math.ceil(lag / dt_s - 1e-9) * dt_s, rp.plan, ev)


def _inside_zones(pos: np.ndarray, times: np.ndarray, zones: _ZoneTimes) -> np.ndarray:
    """(T, M, Z + P) bool: a vehicle's centre inside a zone cylinder, or strictly inside a polygon
    prism, that has appeared."""
    nfz = zones.nfz
    p_t = pos.transpose(1, 0, 2)
    inside = (np.hypot(p_t[..., None, 0] - nfz[:, 0], p_t[..., None, 1] - nfz[:, 1]) < nfz[:, 2]) & (
        p_t[..., None, 2] < nfz[:, 3])
    inside &= times[:, None, None] >= zones.zone_t[None, None, :] - 1e-9
    if zones.polygons is None:
        return inside
    from gcs_planner.model.polygons import points_inside

    pin = points_inside(p_t, zones.polygons) & (times[:, None, None] >= zones.poly_t[None, None, :] - 1e-9)
    return np.concatenate([inside, pin], axis=2)


def _zone_entries(pos: np.ndarray, times: np.ndarray, zones: _ZoneTimes, t_from: float) -> int:
    """Zone entries (False -> True, the first instant counts) from ``t_from`` on."""
    keep = times >= t_from - 1e-9
    return _events(_inside_zones(pos, times, zones)[keep]) if zones.n else 0


def _metrics(plans: list[tuple[float, Plan]], cfg: DwaConfig, pos: np.ndarray, times: np.ndarray, o_track: np.ndarray,
             r_obs: np.ndarray, zones: _ZoneTimes, arrival: np.ndarray, modes: np.ndarray) -> dict[str, Any]:
    plan = plans[-1][1]
    t_plan = plan.arrival_time_s
    m_n, t_n = pos.shape[0], pos.shape[1]
    dt = float(times[1] - times[0]) if t_n > 1 else 0.0
    p_t = pos.transpose(1, 0, 2)  # (T, M, 3)
    # obstacles
    if o_track.shape[1]:
        d_o = np.linalg.norm(p_t[:, :, None, :] - o_track[:, None, :, :], axis=3)  # (T, M, K)
        clear = d_o - cfg.radius_m - r_obs[None, None, :]
        coll_o = _events(clear < 0)
        min_clear = float(clear.min())
        per_v_clear = clear.min(axis=(0, 2))
    else:
        coll_o, min_clear, per_v_clear = 0, math.inf, np.full(m_n, math.inf)
    # vehicle pairs
    if m_n > 1:
        iu, ju = np.triu_indices(m_n, 1)
        d_v = np.linalg.norm(p_t[:, iu] - p_t[:, ju], axis=2)  # (T, P)
        coll_v = _events(d_v < 2.0 * cfg.radius_m)
        sep_v = _events(d_v < plan.safety_distance_m) if plan.safety_distance_m > 0 else 0
        min_sep = float(d_v.min())
    else:
        coll_v, sep_v, min_sep = 0, 0, math.inf
    # no-fly zones (centre inside the cylinder or the prism)
    if zones.n:
        inside = _inside_zones(pos, times, zones)  # (T, M, Z + P), each zone once it has appeared
        nfz_entries = _events(inside)
        nfz_time = float(np.any(inside, axis=2).sum() * dt)
    else:
        nfz_entries, nfz_time = 0, 0.0
    # deviation from the plan in force at each instant (a replan switches it)
    xt = np.empty((m_n, t_n))
    sync = np.empty((m_n, t_n))
    for j, (t_on, pl) in enumerate(plans):
        t_off = plans[j + 1][0] if j + 1 < len(plans) else math.inf
        sel = (times >= t_on - 1e-9) & (times < t_off - 1e-9)
        xt[:, sel] = np.stack([_polyline_distance(pos[i, sel], pl.waypoints_m[i]) for i in range(m_n)])
        sync[:, sel] = np.linalg.norm(pos[:, sel] - pl.position_at(times[sel]), axis=2)
    delay = arrival - t_plan
    counts = {str(m): int(np.sum(modes == c)) for c, m in enumerate(MODES)}

    def _f(x: float) -> float | None:
        return float(x) if math.isfinite(x) else None

    per_vehicle = [
        {"index": i, "sysid": plan.vehicle_sysids[i], "arrival_time_s": _f(arrival[i]), "arrival_delay_s": _f(delay[i]),
         "max_cross_track_m": float(xt[i].max()), "mean_cross_track_m": float(xt[i].mean()),
         "max_sync_error_m": float(sync[i].max()), "min_obstacle_clearance_m": _f(per_v_clear[i]),
         "path_length_m": float(np.linalg.norm(np.diff(pos[i], axis=0), axis=1).sum())}
        for i in range(m_n)
    ]
    ok = np.isfinite(delay)
    return {
        "n_vehicles": m_n, "n_obstacles": int(o_track.shape[1]), "dt_s": dt, "duration_s": float(times[-1]),
        "collisions_obstacle": coll_o, "collisions_vehicle": coll_v, "separation_violations": sep_v,
        "safety_distance_m": float(plan.safety_distance_m), "vehicle_radius_m": float(cfg.radius_m),
        "nfz_entries": nfz_entries, "nfz_time_s": nfz_time,
        "min_obstacle_clearance_m": _f(min_clear), "min_vehicle_separation_m": _f(min_sep),
        "max_cross_track_m": float(xt.max()), "mean_cross_track_m": float(xt.mean()),
        "max_sync_error_m": float(sync.max()), "mean_sync_error_m": float(sync.mean()),
        "n_arrived": int(ok.sum()), "planned_arrival_s": float(t_plan),
        "arrival_spread_s": _f(float(np.ptp(arrival))) if ok.all() and m_n else None,
        "arrival_time_s": [_f(a) for a in arrival], "arrival_delay_s": [_f(d) for d in delay],
        "max_arrival_delay_s": _f(float(delay[ok].max())) if ok.any() else None,
        "mean_arrival_delay_s": _f(float(delay[ok].mean())) if ok.any() else None,
        "modes": counts, "vehicles": per_vehicle,
    }


def crossing_encounters(
    plan: Plan,
    n: int,
    *,
    seed: int | np.random.Generator | None = None,
    speed_mps: tuple[float, float] | None = None,
    radius_m: tuple[float, float] | None = None,
    offset_m: float | None = None,
    climb_deg: float = 10.0,
    time_frac: tuple[float, float] = (0.2, 0.8),
    min_start_distance_m: float | None = None,
    min_closing_mps: float | None = None,
    icao_base: int = 0xC0F000,
) -> list[Traffic]:
    """``n`` seeded random crossing encounters, one obstacle each, in the plan's frame.

    Encounter j picks a vehicle and a time t_c uniformly in ``time_frac`` x planned arrival; the
    obstacle is at the vehicle's planned position at t_c plus a random offset (horizontal within
    +- ``offset_m``, vertical within +- offset_m / 2) and moves in a straight line at a random speed
    in ``speed_mps``, at a random horizontal angle (0-360 deg) to the vehicle's planned course and a
    random climb angle within +- ``climb_deg``: left alone, the two meet.  Draws whose obstacle
    is closer than ``min_start_distance_m`` to any vehicle's start at t = 0, or whose closing speed
    on the target vehicle is below ``min_closing_mps`` (an intruder flying along with it), are
    redrawn (vectorized rejection in batches).  Defaults scale with the
    plan's speeds (s = v_max / 12, as in :meth:`DwaConfig.from_plan`): speeds 2-10 m/s x s,
    radius 1-3 m x s, offset 2 m x s, start distance 30 m x s, closing speed 2 m/s x s.
    """
    rng = np.random.default_rng(seed)
    legs = plan.leg_speeds_mps()
    s = max(float(plan.speed_max_mps), 1.2 * float(legs.max())) / 12.0
    v_lo, v_hi = speed_mps if speed_mps is not None else (2.0 * s, 10.0 * s)
    r_lo, r_hi = radius_m if radius_m is not None else (1.0 * s, 3.0 * s)
    off = offset_m if offset_m is not None else 2.0 * s
    d_min = min_start_distance_m if min_start_distance_m is not None else 30.0 * s
    c_min = min_closing_mps if min_closing_mps is not None else 2.0 * s
    keep: list[tuple[np.ndarray, ...]] = []
    n_kept = 0
    for _ in range(100):  # batches of draws (never one sample at a time)
        if n_kept >= n:
            break
        b = 4 * max(n, 8)
        veh = rng.integers(0, plan.n_vehicles, b)
        t_c = plan.arrival_time_s * rng.uniform(*time_frac, b)
        ang = rng.uniform(0.0, 2.0 * np.pi, b)
        climb = np.deg2rad(rng.uniform(-climb_deg, climb_deg, b))
        speed = rng.uniform(v_lo, v_hi, b)
        rad = rng.uniform(r_lo, r_hi, b)
        offs = rng.uniform(-1.0, 1.0, (b, 3)) * np.array([off, off, off / 2])
        idx = np.arange(b)
        p_c = plan.position_at(t_c)[veh, idx]  # (b, 3) planned position at the crossing time
        eps = 1e-3
        course = plan.position_at(t_c + eps)[veh, idx] - plan.position_at(t_c - eps)[veh, idx]
        v_veh = course / (2 * eps)
        heading = np.arctan2(course[:, 1], course[:, 0]) + ang
        v = speed[:, None] * np.stack([np.cos(heading) * np.cos(climb), np.sin(heading) * np.cos(climb),
                                       np.sin(climb)], axis=1)
        start = p_c + offs - v * t_c[:, None]  # obstacle position at t = 0
        d0 = np.linalg.norm(plan.waypoints_m[:, 0][None] - start[:, None], axis=2).min(axis=1)  # (b,)
        closing = np.linalg.norm(v - v_veh, axis=1)
        good = (d0 >= d_min) & (closing >= c_min)
        sel = np.nonzero(good)[0][: n - n_kept]
        keep.append((t_c[sel], rad[sel], start[sel], v[sel]))
        n_kept += sel.size
    if n_kept < n:
        raise ValueError("crossing_encounters: could not draw enough valid encounters (plan too short?)")
    t_c, rad, start, v = (np.concatenate(parts) for parts in zip(*keep))
    return [
        Traffic(obstacles=(straight_obstacle(icao=(icao_base + j) & 0xFFFFFF, radius_m=float(rad[j]),
                                             start_m=start[j], velocity_mps=v[j], start_s=0.0,
                                             callsign=f"ENC{j:04d}"[:8]),),
                origin=plan.origin, source=f"<encounter {j}>")
        for j in range(n)
    ]


def summarize(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Aggregate the metrics of several runs (e.g. encounters): totals, minima, arrival-delay stats."""
    def vals(key: str) -> list[float]:
        return [r[key] for r in runs if r.get(key) is not None]

    delays = [d for r in runs for d in r["arrival_delay_s"] if d is not None]
    clear = vals("min_obstacle_clearance_m")
    sep = vals("min_vehicle_separation_m")
    return {
        "n_runs": len(runs),
        "collisions_obstacle": sum(r["collisions_obstacle"] for r in runs),
        "collisions_vehicle": sum(r["collisions_vehicle"] for r in runs),
        "runs_with_collision": sum(1 for r in runs if r["collisions_obstacle"] or r["collisions_vehicle"]),
        "separation_violations": sum(r["separation_violations"] for r in runs),
        "nfz_entries": sum(r["nfz_entries"] for r in runs),
        "not_arrived": sum(r["n_vehicles"] - r["n_arrived"] for r in runs),
        "min_obstacle_clearance_m": min(clear) if clear else None,
        "min_vehicle_separation_m": min(sep) if sep else None,
        "max_cross_track_m": max(vals("max_cross_track_m"), default=None),
        "arrival_delay_s": {
            "mean": sum(delays) / len(delays) if delays else None,
            "median": float(np.median(delays)) if delays else None,
            "max": max(delays) if delays else None,
        },
    }
