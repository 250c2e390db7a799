"""`Plan`: the one object between planning and everything downstream (export, simulation, flight).

Frame: local ENU in metres anchored at the scenario's geodetic origin ``origin``:
x east [m], y north [m], z up [m] above the origin's altitude (so AMSL = origin.alt_m + z).
Vehicle ``i`` (0-based) is flown as MAVLink system id ``i + 1`` unless ``sysids`` says otherwise.

This module is pure (no I/O); reading and writing the result JSON lives in ``plan_file``.
"""

from __future__ import annotations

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


@dataclass(frozen=True, slots=True, kw_only=True)
class Plan:
    """A planned, synchronized multi-vehicle mission.

    Shapes: M vehicles, N = D + 2 nodes per vehicle (start, D intermediate nodes, goal).
    """

    scenario_name: str
    origin: GeoOrigin
    waypoints_m: np.ndarray  # (M, N, 3) ENU positions [m]; [:, 0] starts, [:, -1] goals
    times_s: np.ndarray  # (N,) shared node times on the plan clock [s]; 0 at take-off (a replan starts at its time)
    nfz: tuple[NoFlyZoneM, ...] = ()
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
        object.__setattr__(self, "waypoints_m", wp)
        object.__setattr__(self, "times_s", t)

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
