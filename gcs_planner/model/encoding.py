"""Timestamp segmentation (paper 2.2): population ``(n_agents, dim)`` <-> waypoints.

Each UAV m flies from its start slot S_m to its goal slot G_m in D + 1 segments of equal duration
t_s (shared by every UAV).  In the UAV's local frame (x axis from S_m to G_m, horizontal; y axis
90 deg to the left of it; z up) the along-track speed is constant, V_x = l_m / ((D + 1) t_s)
with l_m the horizontal distance S_m -> G_m.  The decision variables per UAV and intermediate node
n = 1..D are the lateral velocity V_y [m/s] and the height step dz [m]::

    x_n = n V_x t_s            y_n = t_s * sum_{k<=n} V_y,k          z_n = S_m,z + sum_{k<=n} dz_k

Node 0 is the start and node D + 1 the goal, exactly.  The last segment (node D -> goal) closes
the lateral and height gap left by the variables; its yaw and pitch are not bounded by the box and
are penalised by the flight-characteristic cost instead (see ``docs/model.md``).

Layout of one row (the paper's S_Search): ``[V_y(1,1), dz(1,1), V_y(1,2), dz(1,2), ..., V_y(M,D),
dz(M,D)]``, i.e. ``X.reshape(n_agents, M, D, 2)``.

Bounds: ``|V_y| <= V_x tan(psi_max)`` (yaw limit) and ``|dz| <= V_x t_s tan(phi_max)`` (pitch
limit, with the horizontal speed bounded below by V_x so the box implies the limit on segments
1..D), the latter optionally capped by the vertical extent of the allowed height band.

Choice of t_s: the midpoint of the common timestamp range
``[max_m l_m / (V_max (D+1)), min_m l_m / (V_min (D+1))]``; for equal l_m this makes V_x the
harmonic mean of V_min and V_max, a comfortable speed that leaves room for detours.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs_planner.errors import ConfigError


@dataclass(frozen=True, slots=True, kw_only=True)
class Encoding:
    """Precomputed geometry of the segmentation of one scenario (all arrays read-only).

    M UAVs, D intermediate nodes, N = D + 2 nodes.
    """

    starts_m: np.ndarray  # (M, 3) start slots, ENU [m]
    goals_m: np.ndarray  # (M, 3) goal slots, ENU [m]
    along_unit: np.ndarray  # (M, 2) horizontal unit vector start -> goal (local x axis)
    lateral_unit: np.ndarray  # (M, 2) local y axis (along_unit turned 90 deg counter-clockwise)
    track_length_m: np.ndarray  # (M,) horizontal distance start -> goal l_m [m]
    n_nodes_inner: int  # D
    t_s: float  # common timestamp (duration of one segment) [s]
    vx_mps: np.ndarray  # (M,) along-track speed V_x [m/s]
    vy_max_mps: np.ndarray  # (M,) bound on |V_y| [m/s]
    dz_max_m: np.ndarray  # (M,) bound on |dz| [m]

    def __post_init__(self) -> None:
        for name in ("starts_m", "goals_m", "along_unit", "lateral_unit", "track_length_m",
                     "vx_mps", "vy_max_mps", "dz_max_m"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.n_nodes_inner < 1:
            raise ValueError("Encoding.n_nodes_inner (D) must be >= 1")
        if not self.t_s > 0:
            raise ValueError("Encoding.t_s must be > 0")

    @property
    def n_uav(self) -> int:
        return int(self.starts_m.shape[0])

    @property
    def n_nodes(self) -> int:
        """N = D + 2 (start, D intermediate nodes, goal)."""
        return self.n_nodes_inner + 2

    @property
    def dim(self) -> int:
        return self.n_uav * self.n_nodes_inner * 2

    @property
    def step_x_m(self) -> np.ndarray:
        """(M,) along-track advance per segment V_x t_s [m]."""
        return self.vx_mps * self.t_s

    @property
    def times_s(self) -> np.ndarray:
        """(N,) shared node times from take-off [s]."""
        return np.arange(self.n_nodes, dtype=float) * self.t_s

    def bounds(self) -> np.ndarray:
        """(dim, 2) box [low, high] per variable, in the row layout."""
        hi = np.stack([self.vy_max_mps, self.dz_max_m], axis=1)  # (M, 2)
        hi = np.broadcast_to(hi[:, None, :], (self.n_uav, self.n_nodes_inner, 2)).reshape(-1)
        return np.stack([-hi, hi], axis=1)

    # ------------------------------------------------------------------ decode / encode
    def local(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lateral offsets and heights of every node.

        X (n_agents, dim) -> ``lat`` (n_agents, M, N) [m] in the local y axis, ``z`` (n_agents, M, N)
        [m]; node 0 is the start (lat 0), node N-1 the goal (lat 0, goal z).
        """
        X = np.asarray(X, dtype=float)
        n = X.shape[0]
        V = X.reshape(n, self.n_uav, self.n_nodes_inner, 2)
        lat = np.zeros((n, self.n_uav, self.n_nodes))
        z = np.empty((n, self.n_uav, self.n_nodes))
        np.cumsum(V[..., 0] * self.t_s, axis=2, out=lat[:, :, 1:-1])
        z[:, :, 0] = self.starts_m[None, :, 2]
        np.cumsum(V[..., 1], axis=2, out=z[:, :, 1:-1])
        z[:, :, 1:-1] += self.starts_m[None, :, 2, None]
        z[:, :, -1] = self.goals_m[None, :, 2]
        return lat, z

    def decode(self, X: np.ndarray) -> np.ndarray:
        """X (n_agents, dim) -> waypoints (n_agents, M, N, 3) ENU [m]; starts and goals exact."""
        lat, z = self.local(X)
        along = np.arange(self.n_nodes, dtype=float)[None, :] * self.step_x_m[:, None]  # (M, N)
        xy = (
            self.starts_m[None, :, None, :2]
            + along[None, :, :, None] * self.along_unit[None, :, None, :]
            + lat[..., None] * self.lateral_unit[None, :, None, :]
        )
        wp = np.concatenate([xy, z[..., None]], axis=3)
        wp[:, :, 0, :] = self.starts_m[None]
        wp[:, :, -1, :] = self.goals_m[None]
        return wp

    def encode_local(self, lat: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`local`: lat, z (n_agents, M, N) -> X (n_agents, dim) (not clipped).

        Only nodes 0..D are used (the goal is fixed)."""
        lat = np.asarray(lat, dtype=float)
        z = np.asarray(z, dtype=float)
        n = lat.shape[0]
        V = np.empty((n, self.n_uav, self.n_nodes_inner, 2))
        V[..., 0] = np.diff(lat[:, :, : self.n_nodes_inner + 1], axis=2) / self.t_s
        V[..., 1] = np.diff(z[:, :, : self.n_nodes_inner + 1], axis=2)
        return V.reshape(n, -1)

    def encode(self, waypoints_m: np.ndarray) -> np.ndarray:
        """Waypoints (n_agents, M, N, 3) ENU [m] -> X (n_agents, dim), projecting each node on the
        local lateral axis (the along-track position is fixed by the segmentation).  Not clipped."""
        wp = np.asarray(waypoints_m, dtype=float)
        rel = wp[..., :2] - self.starts_m[None, :, None, :2]
        lat = np.einsum("amnk,mk->amn", rel, self.lateral_unit)
        return self.encode_local(lat, wp[..., 2])

    def clip(self, X: np.ndarray) -> np.ndarray:
        """X clipped into :meth:`bounds` (a new array)."""
        b = self.bounds()
        return np.clip(X, b[:, 0], b[:, 1])


def common_timestamp_range(track_length_m: np.ndarray, n_inner: int, speed_min_mps: float,
                           speed_max_mps: float) -> tuple[float, float]:
    """The intersection over UAVs of [l_m / (V_max (D+1)), l_m / (V_min (D+1))] [s] (may be empty:
    then low > high)."""
    l = np.asarray(track_length_m, dtype=float)
    return float(np.max(l) / (speed_max_mps * (n_inner + 1))), float(np.min(l) / (speed_min_mps * (n_inner + 1)))


def linear_sum_assignment(cost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-cost perfect matching of a square cost matrix (n, n): (rows (n,), cols (n,)) int64,
    ``rows = arange(n)``, the same pairs as ``scipy.optimize.linear_sum_assignment``.

    The shortest augmenting path algorithm (Crouse, "On implementing 2D rectangular assignment
    algorithms", IEEE TAES 52(4), 2016, pp. 1685-1686) in scipy's own order of operations: the
    same reversed scan of the free columns, the same tie rule (among the columns at the lowest
    reduced cost, the last one that is unassigned, else the first), the same dual updates, so
    ties resolve as scipy's do (``tests/model/test_goal_assignment.py`` checks it against scipy
    on random and tie-heavy integer matrices).  The inner scan is a numpy pass over the free
    columns: O(n^3) for n UAVs (3 ms at n = 5, ~55 ms at n = 100 random points), without
    importing scipy.optimize (1-1.5 s of a ``gcs-planner plan`` process).  ValueError for NaN / -inf entries or when no
    finite matching exists."""
    C = np.asarray(cost, dtype=np.float64)
    if C.ndim != 2 or C.shape[0] != C.shape[1]:
        raise ValueError(f"cost must be a square matrix, got shape {C.shape}")
    n = C.shape[0]
    if np.isnan(C).any() or np.isneginf(C).any():
        raise ValueError("cost matrix contains NaN or -inf")
    u = np.zeros(n)
    v = np.zeros(n)
    path = np.full(n, -1, dtype=np.int64)
    col4row = np.full(n, -1, dtype=np.int64)
    row4col = np.full(n, -1, dtype=np.int64)
    spc = np.empty(n)  # shortest path costs
    SR = np.zeros(n, dtype=bool)
    SC = np.zeros(n, dtype=bool)
    for cur in range(n):
        remaining = np.arange(n - 1, -1, -1, dtype=np.int64)  # reversed: a constant matrix -> identity
        n_rem = n
        SR[:] = False
        SC[:] = False
        spc[:] = np.inf
        min_val = 0.0
        i = cur
        sink = -1
        while sink == -1:
            SR[i] = True
            rem = remaining[:n_rem]
            r = min_val + C[i, rem] - u[i] - v[rem]
            better = r < spc[rem]
            path[rem[better]] = i
            spc[rem[better]] = r[better]
            s_rem = spc[rem]
            lowest = s_rem.min()
            if lowest == np.inf:
                raise ValueError("cost matrix is infeasible")
            at = np.flatnonzero(s_rem == lowest)
            free = at[row4col[rem[at]] == -1]
            index = int(free[-1]) if free.size else int(at[0])
            min_val = float(lowest)
            j = int(remaining[index])
            if row4col[j] == -1:
                sink = j
            else:
                i = int(row4col[j])
            SC[j] = True
            n_rem -= 1
            remaining[index] = remaining[n_rem]
        u[cur] += min_val
        sr = SR.copy()
        sr[cur] = False
        rows_sr = np.flatnonzero(sr)
        u[rows_sr] += min_val - spc[col4row[rows_sr]]
        v[SC] -= min_val - spc[SC]
        j = sink
        while True:  # augment along the path
            i = int(path[j])
            row4col[j] = i
            col4row[i], j = j, int(col4row[i])
            if i == cur:
                break
    return np.arange(n, dtype=np.int64), col4row


def assign_goal_slots(starts_m: np.ndarray, goals_m: np.ndarray) -> np.ndarray:
    """(M,) int: goal slot of each UAV, ``goals_m[slots[m]]`` for the UAV starting at
    ``starts_m[m]``, minimising the sum of squared horizontal start-goal distances
    (:func:`linear_sum_assignment`, scipy's algorithm and tie order without scipy).

    For synchronised straight tracks (every UAV leaves and arrives together, as the shared
    timestamps make them) this matching keeps any two UAVs at least min(start, goal slot
    separation) / sqrt(2) apart at all times (Turpin, Michael, Kumar, "CAPT", IJRR 2014), so the
    straight lines never cross.  A formation that only translates gets the identity (the unique
    optimum: the sum exceeds the identity's by the squared slot offsets).  Ties are broken by
    scipy's deterministic order."""
    S = np.asarray(starts_m, dtype=float)[:, :2]
    G = np.asarray(goals_m, dtype=float)[:, :2]
    d2 = np.sum((S[:, None, :] - G[None, :, :]) ** 2, axis=2)
    rows, cols = linear_sum_assignment(d2)
    out = np.empty(S.shape[0], dtype=np.int64)
    out[rows] = cols
    # keep the identity where it is as good (rounding must not swap slots of a translation)
    if d2[np.arange(S.shape[0]), np.arange(S.shape[0])].sum() <= d2[rows, cols].sum():
        out = np.arange(S.shape[0], dtype=np.int64)
    return out


def build_encoding(starts_m: np.ndarray, goals_m: np.ndarray, *, n_inner: int, speed_min_mps: float,
                   speed_max_mps: float, yaw_max_rad: float, pitch_max_rad: float,
                   t_s: float | None = None, dz_cap_m: float | None = None,
                   source: str | None = None) -> Encoding:
    """Segmentation of M tracks.  ``t_s`` defaults to the midpoint of the common timestamp range;
    an empty range (or a ``t_s`` outside it) raises :class:`ConfigError`.  ``dz_cap_m`` further
    caps |dz| (the vertical extent of the allowed height band: a larger step must leave it)."""
    S = np.asarray(starts_m, dtype=float)
    G = np.asarray(goals_m, dtype=float)
    if S.ndim != 2 or S.shape[1] != 3 or S.shape != G.shape:
        raise ValueError(f"starts and goals must be (M, 3), got {S.shape} and {G.shape}")
    d = G[:, :2] - S[:, :2]
    l = np.linalg.norm(d, axis=1)
    if np.any(l <= 0):
        raise ConfigError("a UAV's start and goal coincide horizontally", source=source, field="goal_m")
    lo, hi = common_timestamp_range(l, n_inner, speed_min_mps, speed_max_mps)
    if lo > hi * (1 + 1e-12):
        raise ConfigError(
            f"no common timestamp: the UAVs' ranges [l/(Vmax(D+1)), l/(Vmin(D+1))] do not overlap "
            f"(max low {lo:.3f} s > min high {hi:.3f} s)", source=source, field="limits")
    if t_s is None:
        t_s = 0.5 * (lo + hi)
    elif not lo * (1 - 1e-9) <= t_s <= hi * (1 + 1e-9):
        raise ConfigError(f"t_s {t_s} s outside the common range [{lo:.3f}, {hi:.3f}] s", source=source)
    u = d / l[:, None]
    v = np.stack([-u[:, 1], u[:, 0]], axis=1)
    vx = l / ((n_inner + 1) * t_s)
    return Encoding(
        starts_m=S, goals_m=G, along_unit=u, lateral_unit=v, track_length_m=l, n_nodes_inner=n_inner,
        t_s=float(t_s), vx_mps=vx, vy_max_mps=vx * np.tan(yaw_max_rad),
        dz_max_m=np.minimum(vx * t_s * np.tan(pitch_max_rad), np.inf if dz_cap_m is None else dz_cap_m),
    )
