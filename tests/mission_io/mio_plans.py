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


U_RING = ((100.0, 50.0), (200.0, 50.0), (200.0, 90.0), (180.0, 90.0), (180.0, 65.0), (120.0, 65.0),
          (120.0, 90.0), (100.0, 90.0))  # a U opening north, beside the paths
AREA = ((-60.0, -150.0), (460.0, -150.0), (460.0, 110.0), (-60.0, 110.0))


def make_polygon_plan(*, crossing: str | None = None) -> Plan:
    """``make_plan`` with an operating area, a U-shaped zone and a stadium with a hole beside the
    paths (no crossing), plus, with ``crossing``, a zone the paths meet: ``over`` (its ceiling 40 m
    under the 50-60 m legs), ``under`` (its floor 80 m above them), ``hole`` (the legs fly inside
    its hole), ``through`` (a full-height zone across them)."""
    from gcs_planner.plan import PolygonZoneM

    base = make_plan()
    zones = [PolygonZoneM(outer_m=U_RING, ceiling_m=120.0, name="hangar"),
             PolygonZoneM(outer_m=((250.0, -140.0), (350.0, -140.0), (350.0, -60.0), (250.0, -60.0)),
                          holes_m=(((280.0, -120.0), (280.0, -80.0), (320.0, -80.0), (320.0, -120.0)),),
                          floor_m=None, ceiling_m=90.0, name="stadium")]
    box = ((280.0, -10.0), (320.0, -10.0), (320.0, 45.0), (280.0, 45.0))
    if crossing == "over":
        zones.append(PolygonZoneM(outer_m=box, ceiling_m=40.0, name="depot"))
    elif crossing == "under":
        zones.append(PolygonZoneM(outer_m=box, floor_m=80.0, ceiling_m=150.0, name="bridge"))
    elif crossing == "hole":  # leg 3 (x 300 -> 400) lies in the hole; leg 2 enters it over the ring (40 m)
        zones.append(PolygonZoneM(outer_m=((260.0, -30.0), (440.0, -30.0), (440.0, 60.0), (260.0, 60.0)),
                                  holes_m=(((280.0, -10.0), (420.0, -10.0), (420.0, 45.0), (280.0, 45.0)),),
                                  ceiling_m=40.0, name="ring"))
    elif crossing == "through":
        zones.append(PolygonZoneM(outer_m=box, ceiling_m=150.0, name="tower"))
    from dataclasses import replace

    return replace(base, polygons=tuple(zones), area_m=AREA)
