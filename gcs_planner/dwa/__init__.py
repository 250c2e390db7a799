"""Local planning: the DWA, its fused kernel, moving obstacles, the vehicle model, the closed loop.

- :mod:`~gcs_planner.dwa.control`: the Dynamic Window Approach (:func:`dwa_control`) and its parts;
- :mod:`~gcs_planner.dwa.kernel`: the fused numba rollout-and-score kernel (numpy reference in control);
- :mod:`~gcs_planner.dwa.vehicle_model`: the kinematic multirotor shared by the DWA rollout, the
  simulation and ``sitl_mock``;
- :mod:`~gcs_planner.dwa.traffic`: moving obstacles (timed polylines, TOML traffic files);
- :mod:`~gcs_planner.dwa.simulate`: the closed-loop simulation (DWA + vehicle model + traffic).

The DWA's public names stay importable from ``gcs_planner.dwa`` (``from gcs_planner.dwa import
DwaConfig, dwa_control``).  Pure: no I/O, no MAVLink, no plotting.
"""

from gcs_planner.dwa.control import (DwaConfig, DwaDecision, DwaMode, Obstacles, Reference, dwa_control, evaluate,
                                     path_following_velocity, raw_terms, rollout, sample_velocities)

__all__ = [
    "DwaConfig", "DwaDecision", "DwaMode", "Obstacles", "Reference", "dwa_control", "evaluate",
    "path_following_velocity", "raw_terms", "rollout", "sample_velocities",
]
