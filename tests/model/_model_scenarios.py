"""A small hand-made scenario duck-typed on the Scenario contract (so the model tests do not
depend on the embedded TOML files)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from gcs_planner.plan import GeoOrigin


@dataclass(frozen=True)
class _Limits:
    speed_min_mps: float = 100.0
    speed_max_mps: float = 240.0
    yaw_max_deg: float = 60.0
    pitch_max_deg: float = 45.0
    alt_max_m: float = 400.0
    clearance_m: float = 20.0
    safety_distance_m: float = 250.0

    @property
    def yaw_max_rad(self) -> float:
        return math.radians(self.yaw_max_deg)

    @property
    def pitch_max_rad(self) -> float:
        return math.radians(self.pitch_max_deg)


@dataclass(frozen=True)
class _Weights:
    length: float = 0.05
    threat: float = 0.15
    chara: float = 0.70
    coord: float = 0.10
    coord_penalty: float = 100.0


@dataclass(frozen=True)
class _Bounds:
    x_min_m: float = 0.0
    x_max_m: float = 10000.0
    y_min_m: float = 0.0
    y_max_m: float = 10000.0


class HillTerrain:
    """One Gaussian hill on a flat base."""

    def __init__(self, base_m: float = 0.0, hill=(5000.0, 2000.0, 100.0, 800.0)):
        self.base_m = base_m
        self.hill = hill

    def height_m(self, x_m, y_m):
        x0, y0, h, s = self.hill
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        return self.base_m + h * np.exp(-((x - x0) ** 2 + (y - y0) ** 2) / (2 * s * s))

    def to_dict(self):
        return {"kind": "test-hill"}


@dataclass(frozen=True)
class FakeScenario:
    starts: np.ndarray
    goals: np.ndarray
    nfz: tuple = ()
    n_waypoints: int = 8
    limits: _Limits = field(default_factory=_Limits)
    weights: _Weights = field(default_factory=_Weights)
    bounds: _Bounds = field(default_factory=_Bounds)
    terrain: object = field(default_factory=HillTerrain)
    cell_size_m: float = 10.0
    name: str = "test"
    source: str = "<test>"
    origin: GeoOrigin = GeoOrigin(lat_deg=47.0, lon_deg=8.0, alt_m=400.0)
    polygons: tuple = ()  # PolygonZoneM prisms
    area_m: tuple = ()  # operating area ring

    def starts_m(self):
        return np.asarray(self.starts, dtype=float)

    def goals_m(self):
        return np.asarray(self.goals, dtype=float)

    def nfz_array(self):
        return np.asarray(self.nfz, dtype=float).reshape(-1, 4)

    def to_dict(self):
        return {"name": self.name}


def make_scenario(n_uav: int = 3, **kw) -> FakeScenario:
    """n UAVs abreast 400 m apart flying east from x=1000 to x=9000, at z = 200 m."""
    ys = 5000.0 + 400.0 * (np.arange(n_uav) - (n_uav - 1) / 2)
    starts = np.stack([np.full(n_uav, 1000.0), ys, np.full(n_uav, 200.0)], axis=1)
    goals = np.stack([np.full(n_uav, 9000.0), ys, np.full(n_uav, 200.0)], axis=1)
    kw.setdefault("nfz", ((5000.0, 5000.0, 600.0, 400.0), (3000.0, 7000.0, 500.0, 400.0)))
    return FakeScenario(starts=starts, goals=goals, **kw)

