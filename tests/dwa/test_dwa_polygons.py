"""The DWA keeps out of polygonal prisms: numba == numpy, a concave zone across the path flown
around, a zone the vehicle flies under (floor) ignored, the vehicle inside one escapes."""

from __future__ import annotations

import numpy as np

from gcs_planner.dwa import DwaConfig, Obstacles, Reference, dwa_control, path_following_velocity, raw_terms
from gcs_planner.dwa import sample_velocities
from gcs_planner.dwa.vehicle_model import step
from gcs_planner.model.polygons import polygon_set, signed_distance_m
from gcs_planner.plan import PolygonZoneM

CFG = DwaConfig()
REF = Reference(path_m=np.array([[0.0, 0.0, 30.0], [200.0, 0.0, 30.0]]), times_s=np.array([0.0, 25.0]))
# a V-shaped (concave) zone pointing west across the path: its notch opens east
WEDGE = PolygonZoneM(outer_m=((90, 0), (110, -15), (125, -15), (105, 0), (125, 15), (110, 15)), ceiling_m=100.0)


def _fly(zones, t_max=40.0):
    ps = polygon_set(zones)
    pos, vel, prev = np.array([0.0, 0.0, 30.0]), np.array([8.0, 0.0, 0.0]), None
    gap, arrival = np.inf, None
    for k in range(int(round(t_max / CFG.dt_s))):
        t = k * CFG.dt_s
        d = dwa_control(pos_m=pos, vel_mps=vel, t_s=t, ref=REF, cfg=CFG, prev_cmd_mps=prev, polygons=ps)
        prev = d.cmd_vel_mps
        pos, vel = step(pos, vel, d.cmd_vel_mps, CFG.dt_s, CFG.limits())
        z_in = (pos[2] > ps.floor) & (pos[2] < ps.ceiling)
        sd = signed_distance_m(pos[None, :2], ps)[0]
        gap = min(gap, float(np.where(z_in, sd, np.inf).min()) - CFG.radius_m)
        if arrival is None and np.linalg.norm(pos - REF.goal_m) < 1.0:
            arrival = t
    return pos, gap, arrival


def test_numba_kernel_matches_numpy_reference_with_polygons():
    rng = np.random.default_rng(5)
    for _ in range(20):
        pos = rng.uniform([60, -20, 20], [120, 20, 40])
        vel = rng.uniform(-12, 12, 3) * [1, 1, 0.25]
        zones = [WEDGE, PolygonZoneM(outer_m=((pos[0] + 8, pos[1] - 20), (pos[0] + 30, pos[1] - 20),
                                             (pos[0] + 30, pos[1] + 20)), holes_m=(), floor_m=float(rng.uniform(0, 30)),
                                     ceiling_m=float(rng.uniform(31, 60)))]
        ps = polygon_set(zones)
        nfz = np.column_stack([pos[:2] + rng.normal(0, 30, (2, 2)), rng.uniform(5, 20, 2), rng.uniform(10, 80, 2)])
        t = float(rng.uniform(0, 25))
        cmds = sample_velocities(vel, path_following_velocity(pos, t, REF, CFG), None, CFG)
        a = raw_terms(pos, vel, cmds, t, REF, Obstacles(), nfz, CFG, backend="numba", polygons=ps)
        b = raw_terms(pos, vel, cmds, t, REF, Obstacles(), nfz, CFG, backend="numpy", polygons=ps)
        assert a[3] == b[3]
        for key in a[2]:
            np.testing.assert_allclose(a[2][key], b[2][key], atol=1e-9, err_msg=key)
        da = dwa_control(pos_m=pos, vel_mps=vel, t_s=t, ref=REF, nfz=nfz, cfg=CFG, polygons=ps)
        db = dwa_control(pos_m=pos, vel_mps=vel, t_s=t, ref=REF, nfz=nfz, cfg=CFG, polygons=ps, backend="numpy")
        np.testing.assert_allclose(da.cmd_vel_mps, db.cmd_vel_mps, atol=1e-9)
        assert da.mode == db.mode and da.n_admissible == db.n_admissible


def test_flies_around_a_concave_zone_across_the_path():
    _, gap, arrival = _fly([WEDGE])
    assert gap > 0.0 and arrival is not None  # never inside, and it gets there


def test_a_zone_with_its_floor_above_the_vehicle_does_not_matter():
    high = PolygonZoneM(outer_m=WEDGE.outer_m, floor_m=40.0, ceiling_m=100.0)
    d = dwa_control(pos_m=[95.0, 0.0, 30.0], vel_mps=[8.0, 0, 0], t_s=11.9, ref=REF, cfg=CFG,
                    polygons=polygon_set([high]))
    assert d.mode == "follow"
    d = dwa_control(pos_m=[80.0, 0.0, 30.0], vel_mps=[8.0, 0, 0], t_s=10.0, ref=REF, cfg=CFG,
                    polygons=polygon_set([WEDGE]))
    assert d.mode == "avoid"


def test_from_inside_a_zone_it_gets_out():
    box = PolygonZoneM(outer_m=((-5, -5), (5, -5), (5, 5), (-5, 5)), ceiling_m=100.0)
    ps = polygon_set([box])
    pos, vel, prev = np.array([3.0, 0.0, 30.0]), np.zeros(3), None
    for k in range(40):
        d = dwa_control(pos_m=pos, vel_mps=vel, t_s=k * 0.1, ref=REF, cfg=CFG, prev_cmd_mps=prev, polygons=ps)
        prev = d.cmd_vel_mps
        pos, vel = step(pos, vel, d.cmd_vel_mps, CFG.dt_s, CFG.limits())
    assert signed_distance_m(pos[None, :2], ps)[0, 0] > 0
