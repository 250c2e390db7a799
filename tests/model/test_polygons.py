"""Polygonal-prism zones in the model: exact geometry, numba == numpy (also on edges and vertices),
the threat read like the cylinders', the operating area, the metrics' crossing test."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from _model_scenarios import make_scenario
from gcs_planner.model import build_problem
from gcs_planner.model.costs import CROSSING_PENALTY, node_violations, raw_terms_numpy
from gcs_planner.model.kernels import node_violations_numba, raw_terms_numba
from gcs_planner.model.kernels import scratch, segment_hits_kernel, signed_distance_kernel
from gcs_planner.model.polygons import (area_set, points_inside, polygon_set, polygon_signed_distance_m,
                                        segment_crosses, segment_exits_area, segment_polygon_hits,
                                        signed_distance_m)
from gcs_planner.plan import PolygonZoneM

# a U open to the south: arms x in [0, 20] and [40, 60], y in [0, 100]; the base y in [80, 100]
U = PolygonZoneM(outer_m=((0, 0), (20, 0), (20, 80), (40, 80), (40, 0), (60, 0), (60, 100), (0, 100)),
                 ceiling_m=50.0, name="u")
HOLED = PolygonZoneM(outer_m=((100, 0), (200, 0), (200, 100), (100, 100)),
                     holes_m=(((130, 30), (170, 30), (170, 70), (130, 70)),), floor_m=10.0, ceiling_m=40.0)


def _star(rng: np.random.Generator, n: int, cx: float, cy: float, r0: float, r1: float) -> tuple:
    """A random star-shaped (so simple, usually concave) ring of n vertices about (cx, cy)."""
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    ang += np.arange(n) * 1e-3  # strictly increasing
    r = rng.uniform(r0, r1, n)
    return tuple(map(tuple, np.stack([cx + r * np.cos(ang), cy + r * np.sin(ang)], axis=1)))


def _boundary_points(zones) -> np.ndarray:
    """Every vertex and the midpoint and quarter points of every axis-aligned edge (exact)."""
    pts = []
    for z in zones:
        for ring in z.rings():
            a = np.asarray(ring, dtype=float)
            b = np.roll(a, -1, axis=0)
            pts.append(a)
            axis = (a[:, 0] == b[:, 0]) | (a[:, 1] == b[:, 1])
            for f in (0.25, 0.5):
                pts.append((a + f * (b - a))[axis])
    return np.concatenate(pts)


# --------------------------------------------------------------------------- exact geometry


def test_signed_distance_of_the_u():
    pts = np.array([[10, 50], [30, 50], [30, 90], [-5, 50], [10, 0], [0, 0], [30, 79], [70, 110]], dtype=float)
    d = polygon_signed_distance_m(pts, U)
    np.testing.assert_allclose(d, [-10, 10, -10, 5, 0, 0, 1, math.hypot(10, 10)])


def test_hole_is_outside_its_zone():
    d = polygon_signed_distance_m(np.array([[150, 50], [120, 50], [135, 50]], dtype=float), HOLED)
    np.testing.assert_allclose(d, [20, -10, 5])  # in the hole: 20 m from its wall, outside


def test_points_on_edges_and_vertices_are_on_the_boundary():
    ps = polygon_set([U, HOLED])
    pts = _boundary_points([U, HOLED])
    sd = signed_distance_m(pts, ps)
    assert np.all(np.min(np.abs(sd), axis=1) == 0.0)
    z = np.full((len(pts), 1), 20.0)
    assert not points_inside(np.hstack([pts, z]), ps).any()  # the zone is open: its wall is outside


def test_a_fine_regular_polygon_is_its_circle():
    k = np.arange(720)
    ring = tuple(map(tuple, np.stack([100 * np.cos(2 * np.pi * k / 720), 100 * np.sin(2 * np.pi * k / 720)], 1)))
    z = PolygonZoneM(outer_m=ring, ceiling_m=10.0)
    ps = polygon_set([z])
    assert ps.depth[0] == pytest.approx(100.0, rel=1e-3)  # R: the inradius
    rng = np.random.default_rng(0)
    p = rng.uniform(-150, 150, (500, 2))
    np.testing.assert_allclose(signed_distance_m(p, ps)[:, 0], np.hypot(p[:, 0], p[:, 1]) - 100, atol=0.01)


@pytest.mark.parametrize("a, b, crosses", [
    ((30, -10, 20), (30, 70, 20), False),  # up the notch of the U
    ((-10, 50, 20), (70, 50, 20), True),  # through both arms
    ((-10, 50, 60), (70, 50, 60), False),  # over the ceiling
    ((-10, 50, 50), (70, 50, 50), False),  # exactly at the ceiling
    ((-10, 50, 60), (70, 50, 40), True),  # descending into it
    ((20, -10, 20), (20, 80, 20), False),  # along the inner wall of the west arm
    ((0, -10, 20), (0, 110, 20), False),  # along the west wall
    ((-10, -10, 20), (0, 0, 20), False),  # ending at a vertex
    ((-10, 10, 20), (30, -30, 20), False),  # touching the corner (0, 0)... from outside
    ((10, 50, 20), (10, 50, 30), True),  # vertical, inside
    ((10, 50, 20), (10, 50, 20), True),  # a point inside
])
def test_segment_crosses_the_u(a, b, crosses):
    assert bool(segment_crosses(U, np.array([a], float), np.array([b], float))[0]) is crosses


@pytest.mark.parametrize("a, b, crosses", [
    ((150, -10, 20), (150, 110, 20), True),  # through the ring, across the hole
    ((150, 40, 20), (150, 60, 20), False),  # inside the hole
    ((90, 50, 5), (210, 50, 5), False),  # under the floor
    ((90, 50, 5), (210, 50, 15), True),  # climbing through the floor
    ((90, 50, 45), (210, 50, 45), False),  # over the ceiling
])
def test_segment_crosses_the_holed_zone(a, b, crosses):
    assert bool(segment_crosses(HOLED, np.array([a], float), np.array([b], float))[0]) is crosses


def test_area_exits():
    area = area_set(((0, 0), (100, 0), (100, 100), (50, 40), (0, 100)))  # a notch from the north
    a = np.array([[10, 10, 0], [10, 90, 0], [0, 0, 0], [0, 50, 0]], float)
    b = np.array([[90, 10, 0], [90, 90, 0], [100, 0, 0], [0, 90, 0]], float)
    assert segment_exits_area(a, b, area).tolist() == [False, True, False, False]  # along the walls is in


# --------------------------------------------------------------------------- numba == numpy


@st.composite
def zone_sets(draw):
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    zones = [U, HOLED]
    for k in range(draw(st.integers(0, 3))):
        cx, cy = 300.0 + 200.0 * k, 50.0
        outer = _star(rng, int(rng.integers(3, 14)), cx, cy, 40.0, 90.0)
        holes = ()
        if rng.random() < 0.5:  # a hole inside the star's kernel (radius < 40 > 15)
            holes = (_star(rng, int(rng.integers(3, 8)), cx, cy, 5.0, 15.0),)
        floor = None if rng.random() < 0.5 else float(rng.uniform(0, 30))
        zones.append(PolygonZoneM(outer_m=outer, holes_m=holes, floor_m=floor,
                                  ceiling_m=float(rng.uniform(35, 80))))
    return zones, seed


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(zone_sets())
def test_signed_distance_numba_equals_numpy(case):
    zones, seed = case
    ps = polygon_set(zones)
    rng = np.random.default_rng(seed)
    pts = np.vstack([rng.uniform(-50, 1050, (300, 2)) * [1, 0.2], _boundary_points(zones)])
    pts = np.ascontiguousarray(pts)
    ref = signed_distance_m(pts, ps)
    got = signed_distance_kernel(pts, ps.edges, ps.start)
    np.testing.assert_array_equal(got, ref)  # bit for bit, boundary points included


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(zone_sets())
def test_segment_hits_numba_equals_numpy(case):
    zones, seed = case
    ps = polygon_set(zones)
    rng = np.random.default_rng(seed)
    n = 300
    a = np.column_stack([rng.uniform(-50, 1050, n), rng.uniform(-50, 150, n), rng.uniform(0, 90, n)])
    b = a + np.column_stack([rng.normal(0, 80, (n, 2)), rng.normal(0, 20, n)])
    # segments between boundary points (through vertices, along edges) and vertical ones
    bp = _boundary_points(zones)
    i, j = rng.integers(0, len(bp), (2, 200))
    a2 = np.column_stack([bp[i], rng.uniform(0, 60, 200)])
    b2 = np.column_stack([bp[j], rng.uniform(0, 60, 200)])
    a = np.ascontiguousarray(np.vstack([a, a2, a2]))
    b = np.ascontiguousarray(np.vstack([b, b2, a2 + [0, 0, 5]]))
    ref = segment_polygon_hits(a, b, ps)
    got = segment_hits_kernel(a, b, ps.edges, ps.start, ps.box, ps.floor, ps.ceiling, scratch(ps))
    np.testing.assert_array_equal(got, ref)
    assert ref.any() and not ref.all()


def _polygon_scenario(**kw):
    """The model tests' 3 UAVs flying east at z = 200 m, with a concave prism, a holed one with a
    floor, a low one under a cylinder, and an operating area."""
    bar = PolygonZoneM(outer_m=((4000, 4200), (6000, 4200), (6000, 6200), (5600, 6200), (5600, 4600),
                                (4400, 4600), (4400, 6200), (4000, 6200)), ceiling_m=400.0, name="u")
    ring = PolygonZoneM(outer_m=((2000, 5800), (3000, 5800), (3000, 6800), (2000, 6800)),
                        holes_m=(((2300, 6100), (2700, 6100), (2500, 6500)),), floor_m=150.0, ceiling_m=350.0)
    low = PolygonZoneM(outer_m=((7000, 3000), (8000, 3000), (7500, 4000)), ceiling_m=180.0)
    area = ((200, 200), (9800, 200), (9800, 9800), (5000, 8000), (200, 9800))
    kw.setdefault("polygons", (bar, ring, low))
    kw.setdefault("area_m", area)
    kw.setdefault("nfz", ((3000.0, 3000.0, 500.0, 400.0),))
    return make_scenario(**kw)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_raw_terms_numba_equal_numpy_with_polygons_and_area(seed):
    p = build_problem(_polygon_scenario(n_waypoints=6), backend="numpy")
    rng = np.random.default_rng(seed)
    X = rng.uniform(p.bounds[:, 0], p.bounds[:, 1], (40, p.dim)) * rng.choice([0.05, 0.3, 1.0, 3.0], (40, 1))
    ref = raw_terms_numpy(p.model, X)
    np.testing.assert_allclose(raw_terms_numba(p.model, X), ref, rtol=1e-9, atol=1e-9)
    assert np.all(ref[:, 1] > 0) and np.ptp(ref[:, 1]) > 0 and np.any(ref[:, 4] > 1e3)  # zones, area exits
    np.testing.assert_array_equal(node_violations_numba(p.model, X), node_violations(p.model, X))


def test_polygon_crossings_cost_the_penalty_the_metrics_count():
    """The cost's crossing count per segment is the metrics' exact test, segment by segment."""
    from gcs_planner.model.costs import SAMPLE_FRACTIONS, THREAT_MIN_DIST_FRAC, THREAT_SCALE
    from gcs_planner.model.polygons import polygon_threat_terms

    p = build_problem(_polygon_scenario(n_waypoints=6, nfz=()), backend="numpy")
    rng = np.random.default_rng(7)
    X = rng.uniform(p.bounds[:, 0], p.bounds[:, 1], (60, p.dim)) * rng.choice([0.1, 0.5, 1.0], (60, 1))
    wp = p.decode(X)
    A, B = wp[:, :, :-1].reshape(-1, 3), wp[:, :, 1:].reshape(-1, 3)
    _, crossed = polygon_threat_terms(A, B - A, p.model.polygons, fractions=SAMPLE_FRACTIONS, scale=THREAT_SCALE,
                                      min_frac=THREAT_MIN_DIST_FRAC)
    hits = segment_polygon_hits(A, B, p.model.polygons)
    np.testing.assert_array_equal(crossed, hits.sum(axis=1))
    assert crossed.max() > 0 and crossed.min() == 0
    per_plan = np.array([p.metrics(w)["polygon_crossings"] for w in wp])
    np.testing.assert_array_equal(per_plan, hits.reshape(60, -1).sum(axis=1))


def test_threat_of_a_fine_polygon_reads_like_its_cylinder():
    k = np.arange(180)
    ring = tuple(map(tuple, np.stack([5000 + 600 * np.cos(2 * np.pi * k / 180),
                                      5000 + 600 * np.sin(2 * np.pi * k / 180)], 1)))
    cyl = build_problem(make_scenario(nfz=((5000.0, 5000.0, 600.0, 400.0),)))
    pol = build_problem(make_scenario(nfz=(), polygons=(PolygonZoneM(outer_m=ring, ceiling_m=400.0),)))
    rng = np.random.default_rng(3)
    X = rng.uniform(cyl.bounds[:, 0], cyl.bounds[:, 1], (30, cyl.dim)) * 0.2
    tc, tp = cyl.costs(X)["threat"], pol.costs(X)["threat"]
    assert np.any(tc > 0)
    np.testing.assert_array_equal(tc >= CROSSING_PENALTY, tp >= CROSSING_PENALTY)
    np.testing.assert_allclose(tp, tc, rtol=0.02)  # the same reading, the polygon a little inside the circle


def test_plan_carries_the_zones_and_the_area():
    sc = _polygon_scenario()
    p = build_problem(sc)
    x = np.zeros((1, p.dim))
    plan = p.to_plan(x[0])
    assert plan.polygons == sc.polygons and plan.area_m == sc.area_m
    m = plan.metrics
    # straight tracks: each of the 3 crosses both arms of the U (the one at y = 4600 runs along its inner wall)
    assert m["polygon_crossings"] == 3 * 2 and m["polygon_zones_entered"] == [[0], [0], [0]]
    assert m["area_exits"] == 0 and not plan.success and "crossing" in plan.message


def test_the_dwa_kernel_is_cached_by_the_model_kernels_source_too():
    """numba keys a cached kernel on its own file: the DWA kernel calls model.kernels.point_in, so it
    caches in a folder named after model/kernels.py's source (a change there recompiles it, not
    the stale old helper)."""
    import hashlib
    from pathlib import Path

    from gcs_planner.dwa import kernel as dwa_kernel
    from gcs_planner.model import kernels
    from gcs_planner.optimize import hunt

    salt = "model-" + hashlib.sha1(Path(kernels.__file__).read_bytes()).hexdigest()[:12]
    assert salt in str(dwa_kernel.raw_terms_kernel._cache._cache_path)
    assert salt not in str(hunt._hunt_kernel._cache._cache_path)  # the others: the usual folder
