"""Small synthetic plans for the mission_io tests."""

import numpy as np
from gcs_planner.plan import GeoOrigin, NoFlyZoneM, Plan

ORIGIN = GeoOrigin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)


def make_plan(*, nfz_over: bool = False, hold: bool = False) -> Plan:
    """Two vehicles, 5 nodes, one no-fly zone beside the paths (or under them with ``nfz_over``).

    Leg speeds change (10.05, 10, 10, 10, 6.7 m/s); with ``hold`` vehicle 0 waits at node 2."""
    wp = np.zeros((2, 5, 3))
    wp[:, :, 0] = [0.0, 100.0, 200.0, 300.0, 400.0]
    wp[1, :, 1] = 30.0
    wp[:, :, 2] = [50.0, 60.0, 60.0, 60.0, 50.0]
    if hold:
        wp[0, 3] = wp[0, 2]
    zone = NoFlyZoneM(x_m=250.0, y_m=15.0, radius_m=20.0, height_m=40.0) if nfz_over else NoFlyZoneM(
        x_m=150.0, y_m=80.0, radius_m=20.0, height_m=200.0)
    return Plan(
        scenario_name="unit", origin=ORIGIN, waypoints_m=wp, times_s=np.array([0.0, 10.0, 20.0, 30.0, 45.0]),
        nfz=(zone,), safety_distance_m=5.0, algorithm="ni-gwo", seed=7, fitness=12.5,
        metrics={"crossings": 0}, costs={"length": 800.0},
    )
