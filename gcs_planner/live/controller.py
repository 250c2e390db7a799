"""The live loop's controller seam: one decision per vehicle and step (:class:`DwaController` by default)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol
import numpy as np
from gcs_planner.live.tracks import TrackSet
from gcs_planner.plan import Plan


@dataclass(frozen=True, slots=True, kw_only=True)
class ControlOutput:
    cmd_vel_mps: np.ndarray  # (3,) ENU velocity command [m/s]
    mode: str = ""  # controller's own label (e.g. DWA "follow" / "avoid" / "brake")
    min_ttc_s: float = math.inf  # predicted time to collision of the chosen command [s]


class Controller(Protocol):
    """One decision for vehicle ``index`` at plan time ``t_s`` (ENU frame)."""

    def decide(self, index: int, pos_m: np.ndarray, vel_mps: np.ndarray, t_s: float,
               obstacles: TrackSet) -> ControlOutput: ...


class DwaController:
    """:func:`gcs_planner.dwa.dwa_control` along each vehicle's planned path and timestamps."""

    def __init__(self, plan: Plan, cfg: object | None = None):
        from gcs_planner import dwa

        self._dwa = dwa
        self._plan = plan
        self._cfg = cfg if cfg is not None else _default_dwa_config(plan)
        self._refs = [dwa.Reference(path_m=plan.waypoints_m[i], times_s=plan.times_s) for i in range(plan.n_vehicles)]
        self._nfz = np.zeros((0, 4))
        self._polygons = None
        self.set_zones((*plan.nfz, *plan.polygons))
        self._prev: dict[int, np.ndarray] = {}
        # warm-up: the first decision pays one-off set-up costs (about a second), not the live loop
        self.decide(0, plan.waypoints_m[0, 0], np.zeros(3), 0.0, _empty_tracks())
        self._prev.clear()

    def set_plan(self, plan: Plan) -> None:
        """Follow ``plan`` from the next decision on (a replan: the same DWA parameters, new paths,
        timestamps and zones); one assignment each, safe while a decision runs in another thread."""
        self._refs = [self._dwa.Reference(path_m=plan.waypoints_m[i], times_s=plan.times_s)
                      for i in range(plan.n_vehicles)]
        self.set_zones((*plan.nfz, *plan.polygons))
        self._plan = plan

    def set_zones(self, zones) -> None:
        """The no-fly zones the DWA keeps out of (a sequence of NoFlyZoneM and PolygonZoneM), from
        the next decision on (each kind one assignment)."""
        from gcs_planner.model.polygons import polygon_set
        from gcs_planner.plan import nfz_array, split_zones

        polys = split_zones(zones)[1]
        self._polygons = polygon_set(polys) if polys else None
        self._nfz = nfz_array(zones)

    @property
    def horizon_s(self) -> float:
        """The DWA's rollout horizon [s]."""
        return float(self._cfg.horizon_s)

    def decide(self, index: int, pos_m: np.ndarray, vel_mps: np.ndarray, t_s: float,
               obstacles: TrackSet) -> ControlOutput:
        obs = self._dwa.Obstacles(pos_m=obstacles.pos_m, vel_mps=obstacles.vel_mps, radius_m=obstacles.radius_m)
        d = self._dwa.dwa_control(pos_m=np.asarray(pos_m, float), vel_mps=np.asarray(vel_mps, float), t_s=float(t_s),
                                  ref=self._refs[index], obstacles=obs, nfz=self._nfz, cfg=self._cfg,
                                  prev_cmd_mps=self._prev.get(index), polygons=self._polygons)
        cmd = np.asarray(d.cmd_vel_mps, dtype=float)
        self._prev[index] = cmd
        mode = getattr(d, "mode", "")
        return ControlOutput(cmd_vel_mps=cmd, mode=str(getattr(mode, "value", mode)),
                             min_ttc_s=float(getattr(d, "min_ttc_s", math.inf)))


def _empty_tracks() -> TrackSet:
    return TrackSet.empty()


def default_horizon_s(plan: Plan) -> float:
    """The default DWA's rollout horizon for ``plan`` [s] (the look-ahead of the live loop's rules)."""
    return float(_default_dwa_config(plan).horizon_s)  # type: ignore[attr-defined]


def _default_dwa_config(plan: Plan) -> object:
    """``DwaConfig.from_plan``: the DWA defaults scaled to the plan's speeds and safety distance."""
    from gcs_planner.dwa import DwaConfig

    return DwaConfig.from_plan(plan)
