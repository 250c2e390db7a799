"""3-D dynamic window approach (DWA) local planner for multirotors, with moving obstacles.

The paper (section 3.3) samples velocities inside V_r (limits) x V_d (acceleration window) x V_s
(can still stop before the obstacle) and scores each trajectory with the planner's four costs
(length, threat, flight characteristics, coordination, eq. 35), normalised and weighted.  This is
that, for a multirotor flown by velocity setpoints, in the plan's ENU frame (z up):

1. :func:`sample_velocities` -- velocity setpoints in the dynamic window around the current
   velocity: polar horizontal offsets (``n_speeds`` rings x ``n_headings`` headings, plus the
   centre) x ``n_vertical`` vertical levels, within +- ``accel_max * window_s``; plus brake
   (the maximum-deceleration command), the path-following velocity and the previous command; all
   clipped to the speed limits (V_r).
2. :func:`rollout` -- every sample flown at once over ``n_steps = round(horizon_s / dt_s)`` steps
   with the exact discrete semantics of :func:`gcs_planner.dwa.vehicle_model.step` (first-order lag,
   acceleration clipped).  Under a constant command the velocity error keeps its direction, so the
   rollout is closed-form per step: one ``(n_samples, n_steps + 1, 3)`` array, no Python loop.
3. :func:`raw_terms` + :func:`evaluate` -- obstacles predicted at constant velocity with a radius growing with time
   (``radius_m + r_obstacle + margin_m + growth_mps * t``); time to collision per sample;
   admissible (V_s) only if TTC > stopping time ``|v_closing| / brake_accel + reaction_time``
   (closing speed on the obstacle of the first conflict: the own speed for a static one) and no
   predicted point enters a no-fly-zone cylinder; cost terms normalised across the admissible
   samples (min-max with a physical floor on the range so noise is not amplified) and weighted.
   Steps 2-3 run in one fused numba kernel (:mod:`gcs_planner.dwa.kernel`) by default; the
   vectorized numpy path (``backend="numpy"``) is the reference it is tested against.
4. :func:`dwa_control` -- the entry point: the best admissible sample, or brake if none is.

Cost groups (eq. 35): length/progress = cross-track distance to the planned path (``w_track``);
threat = no-fly-zone proximity / penetration (``w_nfz``), obstacle clearance (``w_clearance``)
and TTC penalty (``w_ttc``); flight characteristics = gap to the preferred speed (``w_speed``),
altitude error (``w_alt``), vertical effort (``w_vertical``), change from the previous command
(``w_smooth``); coordination = time-sync error to the time-parameterised reference, i.e. where the
shared plan says the vehicle should be at each rollout time (``w_sync``) -- keeping every vehicle
on its slot of the shared timestamps is what keeps the planned separations.

Pure, vectorized and deterministic (no RNG); infeasible is never NaN.
"""

from __future__ import annotations

import enum
import functools
import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from gcs_planner.dwa.vehicle_model import MultirotorLimits, clip_velocity

if TYPE_CHECKING:  # pragma: no cover
    from gcs_planner.model.polygons import PolygonSet
    from gcs_planner.plan import Plan

__all__ = [
    "DwaConfig", "DwaDecision", "DwaMode", "Obstacles", "Reference", "dwa_control", "evaluate", "rollout",
    "sample_velocities",
]


class DwaMode(enum.StrEnum):
    """What the decision did (compares equal to the plain strings)."""

    FOLLOW = "follow"  # no obstacle / zone affects the path-following trajectory
    AVOID = "avoid"  # an obstacle or zone constrains it: the best admissible sample was chosen
    BRAKE = "brake"  # no sample admissible: maximum deceleration (or the latest-collision escape)


@dataclass(frozen=True, slots=True, kw_only=True)
class DwaConfig:
    """DWA parameters.  Defaults suit a ~12 m/s multirotor; :meth:`from_plan` scales them."""

    horizon_s: float = 3.0  # rollout horizon [s]
    dt_s: float = 0.1  # rollout step [s]; n_steps = round(horizon_s / dt_s)
    tau_s: float = 0.4  # velocity-response time constant of the vehicle model [s]
    accel_max_mps2: float = 4.0  # horizontal acceleration limit [m/s^2]
    accel_z_max_mps2: float = 3.0  # vertical acceleration limit [m/s^2]
    speed_max_mps: float = 12.0  # horizontal speed limit [m/s]
    speed_min_mps: float = 0.0  # horizontal speed floor [m/s] (0 for multirotors)
    vz_max_mps: float = 3.0  # vertical speed limit [m/s]
    window_s: float = 1.0  # dynamic window: commands within v_now +- accel * window_s [s]
    n_speeds: int = 5  # rings of horizontal offsets in the window
    n_headings: int = 24  # headings per ring
    n_vertical: int = 5  # vertical-speed levels
    lookahead_s: float = 1.0  # path following aims at the reference point lookahead_s ahead [s]
    radius_m: float = 0.5  # vehicle radius [m]
    margin_m: float = 1.5  # extra clearance added to every obstacle [m]
    growth_mps: float = 0.5  # predicted-obstacle radius growth with prediction time [m/s]
    reaction_time_s: float = 0.5  # added to the stopping time for admissibility [s]
    brake_accel_mps2: float = 3.0  # deceleration assumed for the stopping time [m/s^2]
    safety_distance_m: float = 5.0  # desired separation (soft clearance cost below it) [m]
    nfz_buffer_m: float = 2.0  # soft threat cost within this distance of a zone's wall [m]
    norm_floor_m: float = 1.0  # floor on the normalisation range of length terms [m]
    norm_floor_mps: float = 0.5  # floor on the normalisation range of speed terms [m/s]
    w_track: float = 0.5  # cross-track distance to the planned path (length / progress)
    w_sync: float = 3.0  # time-sync error to the reference (coordination)
    w_speed: float = 0.3  # gap to the preferred (path-following) speed (flight characteristics)
    w_clearance: float = 1.0  # summed obstacle intrusion below safety_distance_m (threat)
    w_ttc: float = 1.5  # time-to-collision penalty (threat)
    w_nfz: float = 3.0  # no-fly-zone proximity / penetration (threat)
    w_alt: float = 0.5  # altitude error at the horizon (flight characteristics)
    w_vertical: float = 0.1  # vertical effort |vz| (flight characteristics)
    w_smooth: float = 0.3  # change from the previous command (flight characteristics)

    def __post_init__(self) -> None:
        positive = ("horizon_s", "dt_s", "tau_s", "accel_max_mps2", "accel_z_max_mps2", "speed_max_mps",
                    "vz_max_mps", "window_s", "lookahead_s", "radius_m", "brake_accel_mps2", "norm_floor_m",
                    "norm_floor_mps")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"DwaConfig.{name} must be a finite number > 0, got {v!r}")
        nonneg = ("speed_min_mps", "margin_m", "growth_mps", "reaction_time_s", "safety_distance_m",
                  "nfz_buffer_m", "w_track", "w_sync", "w_speed", "w_clearance", "w_ttc", "w_nfz", "w_alt",
                  "w_vertical", "w_smooth")
        for name in nonneg:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"DwaConfig.{name} must be a finite number >= 0, got {v!r}")
        if self.speed_min_mps >= self.speed_max_mps:
            raise ValueError("DwaConfig.speed_min_mps must be < speed_max_mps")
        for name in ("n_speeds", "n_headings", "n_vertical"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ValueError(f"DwaConfig.{name} must be an int >= 1")
        if self.n_steps < 1:
            raise ValueError("DwaConfig: horizon_s / dt_s must round to >= 1 step")

    @property
    def n_steps(self) -> int:
        """Rollout steps (integer; the horizon is n_steps * dt_s)."""
        return int(round(self.horizon_s / self.dt_s))

    @property
    def n_samples(self) -> int:
        """Velocity samples per decision (window grid + brake + path-following + previous)."""
        return (self.n_speeds * self.n_headings + 1) * self.n_vertical + 3

    def limits(self) -> MultirotorLimits:
        """The vehicle-model limits the rollout (and the simulation plant) uses."""
        return MultirotorLimits(tau_s=self.tau_s, accel_max_mps2=self.accel_max_mps2,
                                accel_z_max_mps2=self.accel_z_max_mps2, speed_max_mps=self.speed_max_mps,
                                vz_max_mps=self.vz_max_mps)

    @classmethod
    def from_plan(cls, plan: "Plan", **overrides: float) -> "DwaConfig":
        """Defaults scaled to the plan's speeds.

        The defaults are for a 12 m/s multirotor.  With ``s = v_max / 12`` where ``v_max`` is the
        plan's ``speed_max_mps`` (or 1.2 x its fastest leg, whichever is larger), every speed,
        length and acceleration is multiplied by ``s`` and every time is kept (``horizon_s``,
        ``tau_s``, ``window_s``, ...): the same manoeuvre, just bigger and faster.  So a copter plan
        at 12 m/s gets the defaults, and the paper's 10 km / 100-240 m/s scenarios get a 240 m/s
        "multirotor" with ~80 m/s^2 acceleration and ~10 m radius.  ``safety_distance_m`` is the
        plan's.  ``overrides`` replace any field afterwards.
        """
        legs = plan.leg_speeds_mps()
        v_max = max(float(plan.speed_max_mps), 1.2 * float(np.max(legs)) if legs.size else 0.0)
        if not v_max > 0:
            v_max = cls.speed_max_mps
        s = v_max / 12.0
        base = cls()
        scaled = {name: getattr(base, name) * s for name in (
            "accel_max_mps2", "accel_z_max_mps2", "vz_max_mps", "radius_m", "margin_m", "growth_mps",
            "brake_accel_mps2", "nfz_buffer_m", "norm_floor_m", "norm_floor_mps")}
        scaled["speed_max_mps"] = v_max
        scaled["safety_distance_m"] = float(plan.safety_distance_m) if plan.safety_distance_m > 0 else 5.0 * s
        scaled.update(overrides)
        return replace(base, **scaled)


@dataclass(frozen=True, slots=True, kw_only=True)
class Reference:
    """One vehicle's planned path with the plan's shared timestamps (ENU)."""

    path_m: np.ndarray  # (N, 3) planned nodes [m, ENU], N >= 2
    times_s: np.ndarray  # (N,) node times [s], strictly increasing

    def __post_init__(self) -> None:
        p = np.asarray(self.path_m, dtype=float)
        t = np.asarray(self.times_s, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 2:
            raise ValueError(f"Reference.path_m must be (N>=2, 3), got {p.shape}")
        if t.shape != (p.shape[0],) or np.any(np.diff(t) <= 0):
            raise ValueError("Reference.times_s must be (N,) and strictly increasing")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(t))):
            raise ValueError("Reference must be finite")
        object.__setattr__(self, "path_m", p)
        object.__setattr__(self, "times_s", t)

    @classmethod
    def from_plan(cls, plan: "Plan", vehicle: int) -> "Reference":
        """Vehicle ``vehicle`` (0-based) of ``plan``."""
        return cls(path_m=plan.waypoints_m[vehicle], times_s=plan.times_s)

    def at(self, t_s: float | np.ndarray) -> np.ndarray:
        """Reference position(s) at time(s) ``t_s`` (clamped to the plan): (3,) or (T, 3) [m]."""
        t = np.clip(np.asarray(t_s, dtype=float), self.times_s[0], self.times_s[-1])
        k = np.clip(np.searchsorted(self.times_s, t, side="right") - 1, 0, len(self.times_s) - 2)
        t0 = self.times_s[k]
        u = ((t - t0) / (self.times_s[k + 1] - t0))[..., None]
        return self.path_m[k] * (1.0 - u) + self.path_m[k + 1] * u

    @property
    def goal_m(self) -> np.ndarray:
        return self.path_m[-1]


@dataclass(frozen=True, slots=True, kw_only=True)
class Obstacles:
    """K obstacles (traffic and other fleet vehicles) in the same ENU frame; K may be 0."""

    pos_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (K, 3) positions [m]
    vel_mps: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (K, 3) velocities [m/s]
    radius_m: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (K,) radii [m]

    def __post_init__(self) -> None:
        p = np.asarray(self.pos_m, dtype=float).reshape(-1, 3)
        v = np.asarray(self.vel_mps, dtype=float).reshape(-1, 3)
        r = np.asarray(self.radius_m, dtype=float).reshape(-1)
        if not (p.shape == v.shape and r.shape == (p.shape[0],)):
            raise ValueError(f"Obstacles: pos (K,3), vel (K,3), radius (K,) disagree: {p.shape} {v.shape} {r.shape}")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v)) and np.all(np.isfinite(r))):
            raise ValueError("Obstacles must be finite")
        if np.any(r < 0):
            raise ValueError("Obstacles.radius_m must be >= 0")
        object.__setattr__(self, "pos_m", p)
        object.__setattr__(self, "vel_mps", v)
        object.__setattr__(self, "radius_m", r)

    @property
    def n(self) -> int:
        return int(self.pos_m.shape[0])

    def static(self) -> "Obstacles":
        """The same obstacles with zero velocity (for comparing against constant-velocity prediction)."""
        return Obstacles(pos_m=self.pos_m, vel_mps=np.zeros_like(self.vel_mps), radius_m=self.radius_m)


@dataclass(frozen=True, slots=True, kw_only=True)
class DwaDecision:
    """The chosen command and what led to it."""

    cmd_vel_mps: np.ndarray  # (3,) velocity setpoint [m/s, ENU], finite, within the limits
    trajectory_m: np.ndarray  # (n_steps + 1, 3) predicted positions under the command [m, ENU]
    cost: float  # weighted normalised cost of the chosen sample (inf when braking)
    n_admissible: int  # admissible samples out of cfg.n_samples
    min_ttc_s: float  # time to collision along the chosen trajectory [s]; inf if none in the horizon
    mode: DwaMode  # follow | avoid | brake


# ---------------------------------------------------------------------- step 1: samples


def _clip_speed(cmd: np.ndarray, v_dir: np.ndarray, cfg: DwaConfig) -> np.ndarray:
    """(S, 3) commands clipped to V_r: |v_h| in [speed_min, speed_max], |vz| <= vz_max."""
    out = clip_velocity(cmd, cfg.limits())
    if cfg.speed_min_mps > 0:
        h = np.linalg.norm(out[:, :2], axis=1, keepdims=True)
        dir_h = np.where(h > 1e-9, out[:, :2] / np.maximum(h, 1e-12), v_dir[None, :2])
        out[:, :2] = dir_h * np.maximum(h, cfg.speed_min_mps)
    return out


def _heading_unit(vel: np.ndarray) -> np.ndarray:
    """(3,) horizontal unit vector of ``vel`` (east if it has no horizontal speed)."""
    h = math.hypot(vel[0], vel[1])
    return np.array([vel[0] / h, vel[1] / h, 0.0]) if h > 1e-9 else np.array([1.0, 0.0, 0.0])


def path_following_velocity(pos_m: np.ndarray, t_s: float, ref: Reference, cfg: DwaConfig) -> np.ndarray:
    """(3,) velocity toward the reference point ``lookahead_s`` ahead of ``t_s`` (feed-forward +
    position error / lookahead), clipped to the limits."""
    target = ref.at(t_s + cfg.lookahead_s)
    v = (target - np.asarray(pos_m, dtype=float)) / cfg.lookahead_s
    return _clip_speed(v[None, :], _heading_unit(v), cfg)[0]


def sample_velocities(
    vel_mps: np.ndarray, v_follow: np.ndarray, prev_cmd_mps: np.ndarray | None, cfg: DwaConfig
) -> np.ndarray:
    """(cfg.n_samples, 3) velocity setpoints [m/s, ENU].

    Rows: the dynamic-window grid (``n_vertical`` levels x (centre + ``n_speeds`` x ``n_headings``
    polar offsets) around ``vel_mps``), then brake, the path-following velocity and the previous
    command (the current velocity if None).  All clipped to the speed limits.  Row
    ``-3`` is the brake command, ``-2`` the path-following one.
    """
    v0 = np.asarray(vel_mps, dtype=float)
    r_h = cfg.accel_max_mps2 * cfg.window_s
    r_z = cfg.accel_z_max_mps2 * cfg.window_s
    rings = r_h * np.arange(1, cfg.n_speeds + 1) / cfg.n_speeds  # (n_speeds,)
    ang = 2.0 * np.pi * np.arange(cfg.n_headings) / cfg.n_headings  # (n_headings,)
    off_h = np.concatenate([np.zeros((1, 2)),
                            (rings[:, None, None] * np.stack([np.cos(ang), np.sin(ang)], -1)[None]).reshape(-1, 2)])
    levels = r_z * (np.linspace(-1.0, 1.0, cfg.n_vertical) if cfg.n_vertical > 1 else np.zeros(1))
    n_h = off_h.shape[0]
    grid = np.empty((cfg.n_vertical, n_h, 3))
    grid[:, :, :2] = v0[:2] + off_h[None]
    grid[:, :, 2] = v0[2] + levels[:, None]
    v_dir = _heading_unit(v0)
    brake = np.zeros(3) if cfg.speed_min_mps <= 0 else v_dir * cfg.speed_min_mps
    prev = v0 if prev_cmd_mps is None else np.asarray(prev_cmd_mps, dtype=float)
    cmds = np.concatenate([grid.reshape(-1, 3), brake[None], np.asarray(v_follow, dtype=float)[None], prev[None]])
    return _clip_speed(cmds, v_dir, cfg)


# ---------------------------------------------------------------------- step 2: rollout


def _lag_error(e0: np.ndarray, a_max: float, tau: float, dt: float, n: int) -> np.ndarray:
    """Magnitude of the velocity error after k = 0..n steps of vehicle_model.step, for (S,) e0 >= 0.

    The plant does e <- e - dt * min(e / tau, a_max): linear while e > a_max * tau, then geometric.
    Returns (S, n + 1).
    """
    kf = np.arange(n + 1, dtype=float)[None, :]  # (1, n+1)
    # steps still saturated: e_k = e0 - a dt k > a tau  <=>  k < (e0 - a tau) / (a dt)
    k1 = np.clip(np.ceil((e0 - a_max * tau) / (a_max * dt)), 0.0, float(n))[:, None]  # (S, 1)
    lin = np.maximum(e0[:, None] - (a_max * dt) * np.minimum(kf, k1), 0.0)
    return lin * np.exp(math.log1p(-dt / tau) * np.maximum(kf - k1, 0.0)) if dt < tau else lin * (kf <= k1)


@functools.lru_cache(maxsize=16)
def _trapezoid_matrix(n: int, dt: float) -> np.ndarray:
    """(n+1, n+1) W with (m @ W)[k] = dt * sum_{j<k} (m_j + m_{j+1}) / 2 (trapezoidal running sum)."""
    j, k = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")  # w[j, k]: weight of m_j in E_k
    w = np.where(j < k, 0.5 * dt, 0.0) + np.where((j >= 1) & (j <= k), 0.5 * dt, 0.0)
    w.setflags(write=False)
    return w


def _rollout_xyz(
    pos_m: np.ndarray, vel_mps: np.ndarray, cmds_mps: np.ndarray, cfg: DwaConfig
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Closed-form rollout, component-major: (cmds (S, 3), (x, y, z) each (S, n+1), (u, mag_h, mag_z))."""
    lim = cfg.limits()
    n, dt = cfg.n_steps, cfg.dt_s
    tau = max(lim.tau_s, dt)
    p0 = np.asarray(pos_m, dtype=float)
    v0 = clip_velocity(np.asarray(vel_mps, dtype=float), lim)
    cmds = clip_velocity(np.asarray(cmds_mps, dtype=float), lim)
    e = cmds - v0[None, :]  # (S, 3) velocity error
    e_h = np.hypot(e[:, 0], e[:, 1])  # (S,)
    inv = 1.0 / np.maximum(e_h, 1e-12)
    ux, uy, uz = e[:, 0] * inv, e[:, 1] * inv, np.sign(e[:, 2])
    mag_h = _lag_error(e_h, lim.accel_max_mps2, tau, dt, n)  # (S, n+1)
    mag_z = _lag_error(np.abs(e[:, 2]), lim.accel_z_max_mps2, tau, dt, n)
    w = _trapezoid_matrix(n, dt)
    cum_h, cum_z = mag_h @ w, mag_z @ w  # (S, n+1) integrated velocity error [m]
    tk = dt * np.arange(n + 1)
    x = p0[0] + np.outer(cmds[:, 0], tk) - cum_h * ux[:, None]
    y = p0[1] + np.outer(cmds[:, 1], tk) - cum_h * uy[:, None]
    z = p0[2] + np.outer(cmds[:, 2], tk) - cum_z * uz[:, None]
    return cmds, (x, y, z), (np.stack([ux, uy, uz], 1), mag_h, mag_z)


def rollout(pos_m: np.ndarray, vel_mps: np.ndarray, cmds_mps: np.ndarray, cfg: DwaConfig) -> tuple[np.ndarray, np.ndarray]:
    """Fly every command for ``n_steps`` steps: (S, n_steps + 1, 3) positions and velocities.

    Identical (to rounding) to iterating :func:`gcs_planner.dwa.vehicle_model.step` with
    ``cfg.limits()`` and ``dt_s`` from (pos_m, vel_mps) -- but vectorized in closed form: under a
    constant command the velocity error ``e = cmd - v`` keeps its direction ``u`` (horizontal and
    vertical separately), so ``v_k = cmd - |e_k| u`` and ``p_k = p_0 + cmd t_k - u E_k`` with
    ``E_k`` the trapezoidal running sum of ``|e_j| dt`` -- scalar recursions per sample, no loop.
    """
    cmds, (x, y, z), (u, mag_h, mag_z) = _rollout_xyz(pos_m, vel_mps, cmds_mps, cfg)
    pos = np.stack([x, y, z], axis=-1)
    vel = np.stack([cmds[:, None, 0] - mag_h * u[:, None, 0], cmds[:, None, 1] - mag_h * u[:, None, 1],
                    cmds[:, None, 2] - mag_z * u[:, None, 2]], axis=-1)
    return pos, vel


# ---------------------------------------------------------------------- step 3: evaluation


class _EmptyPolygons:
    """The kernel's polygon arguments when there are none."""

    edges = np.zeros((0, 6))
    start = np.zeros(1, dtype=np.int64)
    floor = np.zeros(0)
    ceiling = np.zeros(0)


_NO_POLYGONS = _EmptyPolygons()


def _segment_distance(x: np.ndarray, y: np.ndarray, z: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points (x, y, z), each (S, T), to the nearest of G segments a[g] -> b[g]: (S, T)."""
    best = np.full(x.shape, np.inf)
    for g in range(a.shape[0]):  # G is the handful of legs near the current time
        ab = b[g] - a[g]
        dx, dy, dz = x - a[g, 0], y - a[g, 1], z - a[g, 2]
        u = np.clip((dx * ab[0] + dy * ab[1] + dz * ab[2]) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        dx -= u * ab[0]
        dy -= u * ab[1]
        dz -= u * ab[2]
        np.minimum(best, dx * dx + dy * dy + dz * dz, out=best)
    return np.sqrt(best)


def _normalise_rows(table: np.ndarray, ok: np.ndarray, floors: np.ndarray) -> np.ndarray:
    """Each row of (R, S) min-max normalised over the admissible columns, with ``floors`` (R,) as
    the smallest range (so a spread below the floor is not blown up to 0..1)."""
    if not np.any(ok):
        return np.zeros_like(table)
    sub = table[:, ok]
    lo, hi = sub.min(axis=1), sub.max(axis=1)
    return (table - lo[:, None]) / np.maximum(hi - lo, floors)[:, None]


@dataclass(frozen=True, slots=True, kw_only=True)
class Evaluation:
    """Per-sample results of :func:`evaluate` (S samples)."""

    cost: np.ndarray  # (S,) weighted normalised cost, inf where inadmissible
    admissible: np.ndarray  # (S,) bool
    ttc_s: np.ndarray  # (S,) time to collision [s], inf if none in the horizon
    threatened: np.ndarray  # (S,) bool: an obstacle or zone contributes (clearance/ttc/zone cost > 0)
    terms: dict[str, np.ndarray]  # raw (un-normalised) cost terms, each (S,)


@dataclass(frozen=True, slots=True, kw_only=True)
class _Scene:
    """What the per-sample terms need, prepared once per decision (sizes K', Z', T', G are small)."""

    obs_p0: np.ndarray  # (K', 3) relevant obstacles' positions [m]
    obs_v: np.ndarray  # (K', 3) their velocities [m/s]
    r_eff: np.ndarray  # (K', T+1) conflict radius per step [m]
    soft: np.ndarray  # (K',) clearance radius [m]
    zones: np.ndarray  # (Z', 4) near zones: x, y, radius + vehicle radius, top [m]
    poly: "PolygonSet | None"  # the polygon prisms (model.polygons), or None
    poly_near: np.ndarray  # (P',) int64 indices of the prisms near enough to matter
    inside_zone: bool  # the vehicle is inside a zone now (then zones are a cost, not a constraint)
    ks: np.ndarray  # (T',) int steps for the path terms
    ref_pts: np.ndarray  # (T', 3) reference positions at those steps [m]
    seg_a: np.ndarray  # (G, 3) path legs near the current time [m]
    seg_b: np.ndarray  # (G, 3)
    z_end: float  # reference altitude at the horizon [m]


def _scene(pos: np.ndarray, t_s: float, ref: Reference, obstacles: Obstacles, nfz: np.ndarray, cfg: DwaConfig,
           polygons: "PolygonSet | None" = None) -> _Scene:
    n, dt = cfg.n_steps, cfg.dt_s
    tk = dt * np.arange(n + 1)  # (T+1,) prediction times
    reach = max(cfg.speed_max_mps, cfg.vz_max_mps) * tk + 1e-6  # generous reach of any sample [m]
    # obstacles: constant-velocity prediction, radius growing with time
    r_hard = cfg.radius_m + obstacles.radius_m  # (K,)
    r_pred = r_hard[:, None] + cfg.margin_m + cfg.growth_mps * tk[None, :]  # (K, T+1)
    soft = r_hard + cfg.safety_distance_m  # (K,)
    obs_p = obstacles.pos_m[:, None, :] + obstacles.vel_mps[:, None, :] * tk[None, :, None]  # (K, T+1, 3)
    rel = obs_p - pos[None, None, :]
    d_now = np.sqrt(np.einsum("kti,kti->kt", rel, rel))  # (K, T+1) obstacle to where we are now
    rel_k = np.nonzero(np.any(d_now < np.maximum(r_pred, soft[:, None]) + reach[None, :], axis=1))[0]
    # already inside the predicted radius: a conflict is getting closer than now (lets it escape).
    # Inside even the hard radius (vehicles that start, or find themselves, closer than that: a
    # launch pad, two vehicles on one spot) likewise: any sample that does not close in is
    # admissible, so the clearance cost separates them instead of every sample colliding at t = 0
    # and the DWA braking forever.
    r_eff = np.minimum(r_pred[rel_k], np.maximum(d_now[rel_k, :1] - 1e-3, 0.0))
    # no-fly zones near enough to matter
    zones = np.asarray(nfz, dtype=float).reshape(-1, 4)
    gap_now = np.hypot(pos[0] - zones[:, 0], pos[1] - zones[:, 1]) - zones[:, 2] - cfg.radius_m  # (Z,)
    inside = bool(np.any((gap_now < 0) & (pos[2] < zones[:, 3])))
    near = zones[gap_now < reach[-1] + cfg.nfz_buffer_m].copy()
    near[:, 2] += cfg.radius_m
    poly_near = np.zeros(0, dtype=np.int64)
    if polygons is not None and polygons.n:  # prisms: the gap is the signed distance to the boundary
        from gcs_planner.model.polygons import signed_distance_m

        pgap = signed_distance_m(pos[None, :2], polygons)[0] - cfg.radius_m  # (P,)
        inside |= bool(np.any((pgap < 0) & (pos[2] > polygons.floor) & (pos[2] < polygons.ceiling)))
        poly_near = np.nonzero(pgap < reach[-1] + cfg.nfz_buffer_m)[0].astype(np.int64)
    # path terms on every stride-th step
    stride = max(1, n // 10)
    ks = np.arange(stride, n + 1, stride)
    lo_t, hi_t = t_s - cfg.horizon_s, t_s + 2.0 * cfg.horizon_s + cfg.lookahead_s
    seg = np.nonzero((ref.times_s[1:] >= lo_t) & (ref.times_s[:-1] <= hi_t))[0]
    if seg.size == 0:  # before the start or after the end of the plan: the nearest leg
        seg = np.array([0 if t_s < ref.times_s[0] else len(ref.times_s) - 2])
    return _Scene(obs_p0=obstacles.pos_m[rel_k], obs_v=obstacles.vel_mps[rel_k], r_eff=r_eff, soft=soft[rel_k],
                  zones=near, poly=polygons, poly_near=poly_near, inside_zone=inside, ks=ks, ref_pts=ref.at(t_s + tk[ks]), seg_a=ref.path_m[seg],
                  seg_b=ref.path_m[seg + 1], z_end=float(ref.at(t_s + n * dt)[2]))


def _terms_numpy(xyz: tuple[np.ndarray, np.ndarray, np.ndarray], sc: _Scene, dt: float,
                 radius_m: float = 0.0) -> tuple[np.ndarray, ...]:
    """(ttc, hit obstacle, clearance, worst zone gap, track, sync), each (S,), from component-major rollouts."""
    x, y, z = xyz
    s_n, t_n = x.shape
    tk = dt * np.arange(t_n)
    ttc = np.full(s_n, np.inf)
    hit_j = np.full(s_n, -1, dtype=np.int64)
    clear = np.zeros(s_n)
    if sc.obs_p0.shape[0]:
        first = np.full(s_n, t_n)  # first conflicting step per sample (t_n = none)
        for j in range(sc.obs_p0.shape[0]):  # K' relevant obstacles; each pass is vectorized over S x T
            op = sc.obs_p0[j][None, :] + sc.obs_v[j][None, :] * tk[:, None]  # (T+1, 3)
            dx, dy, dz = x - op[:, 0], y - op[:, 1], z - op[:, 2]
            d2 = dx * dx + dy * dy + dz * dz  # (S, T+1)
            hit = d2 < sc.r_eff[j] * sc.r_eff[j]
            k_j = np.where(hit.any(axis=1), np.argmax(hit, axis=1), t_n)
            earlier = k_j < first  # ties keep the lower obstacle index, as the kernel does
            hit_j = np.where(earlier, j, hit_j)
            first = np.minimum(first, k_j)
            clear += np.maximum(0.0, sc.soft[j] - np.sqrt(d2.min(axis=1)))  # summed: a fleet mate counts too
        ttc = np.where(first < t_n, first * dt, np.inf)
    worst = np.full(s_n, np.inf)  # smallest wall gap over the rollout (negative = inside)
    for zx, zy, zr, zh in sc.zones:
        gap = np.where(z < zh, np.hypot(x - zx, y - zy) - zr, np.inf)
        np.minimum(worst, gap.min(axis=1), out=worst)
    if sc.poly_near.size:
        from gcs_planner.model.polygons import signed_distance_m

        sd = signed_distance_m(np.stack([x.ravel(), y.ravel()], axis=1), sc.poly)[:, sc.poly_near]  # (S T, P')
        fl, ce = sc.poly.floor[sc.poly_near], sc.poly.ceiling[sc.poly_near]
        zz = z.ravel()[:, None]
        gap = np.where((zz > fl) & (zz < ce), sd - radius_m, np.inf).min(axis=1).reshape(x.shape)
        np.minimum(worst, gap.min(axis=1), out=worst)
    xs, ys, zs = x[:, sc.ks], y[:, sc.ks], z[:, sc.ks]
    r = sc.ref_pts
    sync = np.sqrt((xs - r[:, 0]) ** 2 + (ys - r[:, 1]) ** 2 + (zs - r[:, 2]) ** 2).mean(axis=1)
    track = _segment_distance(xs, ys, zs, sc.seg_a, sc.seg_b).mean(axis=1)
    return ttc, hit_j, clear, worst, track, sync


def raw_terms(
    pos_m: np.ndarray, vel_mps: np.ndarray, cmds_mps: np.ndarray, t_s: float, ref: Reference, obstacles: Obstacles,
    nfz: np.ndarray, cfg: DwaConfig, *, backend: str = "numba", polygons: "PolygonSet | None" = None,
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray], bool]:
    """Roll out every command and measure it: (clipped cmds (S, 3), trajectories (S, T+1, 3),
    raw terms {ttc_s, closing_mps, clearance, zone_gap, track, sync, z_end} each (S,), vehicle inside
    a zone now).  ``zone_gap`` is the smallest gap to a zone over the rollout: to a cylinder's
    wall, or the signed distance to a polygon prism's boundary (``polygons``, between its floor
    and ceiling), minus the vehicle radius.

    ``backend``: "numba" (fused kernel, :mod:`gcs_planner.dwa.kernel`) or "numpy" (the vectorized
    reference); same values to rounding.
    """
    pos = np.asarray(pos_m, dtype=float)
    sc = _scene(pos, t_s, ref, obstacles, nfz, cfg, polygons)
    lim = cfg.limits()
    if backend == "numba":
        from gcs_planner.dwa.kernel import raw_terms_kernel

        v0 = clip_velocity(np.asarray(vel_mps, dtype=float), lim)
        cmds = clip_velocity(np.asarray(cmds_mps, dtype=float), lim)
        traj = np.empty((cmds.shape[0], cfg.n_steps + 1, 3))
        ps = sc.poly if sc.poly is not None else _NO_POLYGONS
        ttc, hit_j, clear, worst, track, sync = raw_terms_kernel(
            pos, v0, cmds, lim.accel_max_mps2, lim.accel_z_max_mps2, max(lim.tau_s, cfg.dt_s), cfg.dt_s,
            cfg.n_steps, sc.obs_p0, sc.obs_v, sc.r_eff ** 2, sc.soft, sc.zones, sc.ks.astype(np.int64),
            sc.ref_pts, sc.seg_a, sc.seg_b, traj, ps.edges, ps.start, ps.floor, ps.ceiling, sc.poly_near,
            float(cfg.radius_m))
    elif backend == "numpy":
        cmds, xyz, _ = _rollout_xyz(pos, vel_mps, cmds_mps, cfg)
        ttc, hit_j, clear, worst, track, sync = _terms_numpy(xyz, sc, cfg.dt_s, cfg.radius_m)
        traj = np.stack(xyz, axis=-1)
    else:
        raise ValueError(f"raw_terms: unknown backend {backend!r}")
    # closing speed on the obstacle of the first conflict (own speed for a static one) [m/s]
    v_hit = np.where(hit_j[:, None] >= 0, sc.obs_v[np.maximum(hit_j, 0)] if sc.obs_v.shape[0] else 0.0, 0.0)
    rel = np.where(hit_j[:, None] >= 0, cmds - v_hit, 0.0)
    closing = np.sqrt(np.einsum("si,si->s", rel, rel))
    terms = {"ttc_s": ttc, "closing_mps": closing, "clearance": clear, "zone_gap": worst, "track": track,
             "sync": sync, "z_end": traj[:, -1, 2] - sc.z_end}
    return cmds, traj, terms, sc.inside_zone


def evaluate(
    cmds_mps: np.ndarray, raw: dict[str, np.ndarray], inside_zone: bool, cfg: DwaConfig, v_follow: np.ndarray,
    prev_cmd_mps: np.ndarray | None,
) -> Evaluation:
    """Admissibility and weighted normalised cost of every sample from its raw terms."""
    s_n = cmds_mps.shape[0]
    horizon = cfg.n_steps * cfg.dt_s
    ttc, clear_cost, worst, track, sync = raw["ttc_s"], raw["clearance"], raw["zone_gap"], raw["track"], raw["sync"]
    # V_s: the conflict must be further away than the time to shed the closing speed (plus the
    # reaction time).  For a static obstacle the closing speed is the own speed (the paper's
    # v <= sqrt(2 dist a_brake)); for an obstacle coming head-on it includes the obstacle's speed,
    # because stopping does not get the vehicle out of its way.
    stop_s = np.maximum(raw["closing_mps"] - cfg.speed_min_mps, 0.0) / cfg.brake_accel_mps2 + cfg.reaction_time_s
    ok = ttc > stop_s
    ttc_cost = np.where(np.isfinite(ttc), (horizon - np.minimum(ttc, horizon)) / horizon + 0.1, 0.0)
    if not inside_zone:  # entering a zone is inadmissible; from inside, getting out is a cost
        ok &= worst >= 0.0
    nfz_cost = np.where(np.isfinite(worst), np.maximum(0.0, cfg.nfz_buffer_m - worst), 0.0)
    v_pref = float(np.sqrt(v_follow @ v_follow))
    speed_gap = np.abs(np.sqrt(np.einsum("si,si->s", cmds_mps, cmds_mps)) - v_pref)
    alt = np.abs(raw["z_end"])
    vert = np.abs(cmds_mps[:, 2])
    if prev_cmd_mps is None:
        smooth = np.zeros(s_n)
    else:
        dc = cmds_mps - np.asarray(prev_cmd_mps, dtype=float)[None]
        smooth = np.sqrt(np.einsum("si,si->s", dc, dc))

    fm, fv = cfg.norm_floor_m, cfg.norm_floor_mps
    table = np.stack([track, sync, speed_gap, clear_cost, ttc_cost, nfz_cost, alt, vert, smooth])  # (9, S)
    weights = np.array([cfg.w_track, cfg.w_sync, cfg.w_speed, cfg.w_clearance, cfg.w_ttc, cfg.w_nfz, cfg.w_alt,
                        cfg.w_vertical, cfg.w_smooth])
    floors = np.array([fm, fm, fv, fm, 0.1, fm, fm, fv, fv])
    cost = weights @ _normalise_rows(table, ok, floors)
    cost = np.where(ok, cost, np.inf)
    threatened = (clear_cost > 0) | np.isfinite(ttc) | (nfz_cost > 0)
    terms = {"track": track, "sync": sync, "speed_gap": speed_gap, "clearance": clear_cost, "ttc": ttc_cost,
             "nfz": nfz_cost, "alt": alt, "vertical": vert, "smooth": smooth}
    return Evaluation(cost=cost, admissible=ok, ttc_s=ttc, threatened=threatened, terms=terms)


# ---------------------------------------------------------------------- step 4: decision


def _least_bad(ev: Evaluation, i_brake: int, dt: float) -> int:
    """With no admissible sample: the brake row if no sample collides later than it; otherwise,
    among the samples with the latest time to collision, the least obstacle intrusion, then the
    least zone penetration (first index on ties)."""
    ttc = np.minimum(ev.ttc_s, 1e9)
    best = ttc.max()
    if ttc[i_brake] >= best - 0.5 * dt:
        return i_brake
    cand = np.nonzero(ttc >= best - 0.5 * dt)[0]
    j = np.lexsort((ev.terms["nfz"][cand], ev.terms["clearance"][cand]))[0]
    return int(cand[j])


def dwa_control(
    *, pos_m: np.ndarray, vel_mps: np.ndarray, t_s: float, ref: Reference, obstacles: Obstacles | None = None,
    nfz: np.ndarray | None = None, cfg: DwaConfig, prev_cmd_mps: np.ndarray | None = None, backend: str = "numba",
    polygons: "PolygonSet | None" = None,
) -> DwaDecision:
    """One DWA decision for one vehicle.

    Args:
        pos_m: (3,) position [m, ENU].  vel_mps: (3,) velocity [m/s, ENU].
        t_s: time on the plan's clock [s] (selects the reference point: coordination).
        ref: the vehicle's planned path and shared timestamps.
        obstacles: traffic and the other fleet vehicles, same frame (None = none).
        nfz: (Z, 4) no-fly zones x_m, y_m, radius_m, height_m (None/empty = none).
        polygons: polygonal-prism zones as a :class:`gcs_planner.model.polygons.PolygonSet` (built
            once per plan: ``polygon_set(plan.polygons)``), kept out of like the cylinders.
        cfg: parameters.  prev_cmd_mps: (3,) previous command, or None.
        backend: "numba" (fused kernel, default) or "numpy" (vectorized reference, same result).

    Returns the best admissible sample (lowest weighted normalised cost; the first on ties, so the
    result is deterministic).  If none is admissible, ``mode == "brake"`` and the command is the
    maximum-deceleration command (the brake row) -- unless another sample collides strictly later
    (an obstacle closing from behind or the side), then the latest-collision escape with the least
    intrusion, instead of a stop in the obstacle's way.
    The command is always finite and inside the speed limits.
    """
    pos = np.asarray(pos_m, dtype=float).reshape(3)
    vel = np.asarray(vel_mps, dtype=float).reshape(3)
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel)) and math.isfinite(t_s)):
        raise ValueError("dwa_control: pos_m, vel_mps and t_s must be finite")
    prev = None if prev_cmd_mps is None else np.asarray(prev_cmd_mps, dtype=float).reshape(3)
    if prev is not None and not np.all(np.isfinite(prev)):
        prev = None
    obstacles = obstacles if obstacles is not None else Obstacles()
    nfz_arr = np.zeros((0, 4)) if nfz is None else np.asarray(nfz, dtype=float).reshape(-1, 4)

    v_follow = path_following_velocity(pos, t_s, ref, cfg)
    cmds = sample_velocities(vel, v_follow, prev, cfg)
    cmds, traj, raw, inside = raw_terms(pos, vel, cmds, t_s, ref, obstacles, nfz_arr, cfg, backend=backend,
                                        polygons=polygons)
    ev = evaluate(cmds, raw, inside, cfg, v_follow, prev)
    n_ok = int(ev.admissible.sum())
    if n_ok == 0:
        i = _least_bad(ev, cmds.shape[0] - 3, cfg.dt_s)
        return DwaDecision(cmd_vel_mps=cmds[i].copy(), trajectory_m=traj[i].copy(), cost=math.inf,
                           n_admissible=0, min_ttc_s=float(ev.ttc_s[i]), mode=DwaMode.BRAKE)
    i = int(np.argmin(ev.cost))
    i_follow = cmds.shape[0] - 2
    affected = bool(ev.threatened[i_follow] or not ev.admissible[i_follow] or ev.threatened[i])
    return DwaDecision(cmd_vel_mps=cmds[i].copy(), trajectory_m=traj[i].copy(), cost=float(ev.cost[i]),
                       n_admissible=n_ok, min_ttc_s=float(ev.ttc_s[i]),
                       mode=DwaMode.AVOID if affected else DwaMode.FOLLOW)
