"""A small synthetic multirotor-scale plan (3 vehicles in a V, 12 m spacing) for the tests."""

from __future__ import annotations

import numpy as np
from gcs_planner.plan import GeoOrigin, NoFlyZoneM, Plan


def v_plan(length_m: float = 160.0, speed_mps: float = 8.0, n_nodes: int = 5, nfz: bool = True) -> Plan:
    """Three vehicles flying east in a V (lead at y=0, wings 12 m behind-left/right), at 20-24 m."""
    x = np.linspace(0.0, length_m, n_nodes)
    slots = np.array([[0.0, 0.0, 20.0], [-8.0, 9.0, 22.0], [-8.0, -9.0, 24.0]])
    wp = slots[:, None, :] + np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)[None]
    times = x / speed_mps
    zones = (NoFlyZoneM(x_m=80.0, y_m=40.0, radius_m=15.0, height_m=60.0),) if nfz else ()
    return Plan(scenario_name="synthetic-3uav-v", origin=GeoOrigin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0),
                waypoints_m=wp, times_s=times, nfz=zones, safety_distance_m=5.0, speed_min_mps=2.0,
                speed_max_mps=12.0, algorithm="synthetic")
