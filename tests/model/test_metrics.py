"""Exact metrics on hand-made cases."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_planner.model.metrics import evaluate_metrics, pairwise_min_distance, segment_cylinder_hits

ZONE = np.array([[0.0, 0.0, 100.0, 50.0]])  # centre (0, 0), radius 100, top 50 m


def _hit(a, b, nfz=ZONE):
    return bool(segment_cylinder_hits(np.array(a, float), np.array(b, float), nfz)[0])


def test_segment_through_the_middle_hits():
    assert _hit([-200, 0, 10], [200, 0, 10])


def test_segment_grazing_the_wall_does_not_hit_but_just_inside_does():
    assert not _hit([-200, 100, 10], [200, 100, 10])  # tangent
    assert _hit([-200, 99.9, 10], [200, 99.9, 10])


def test_segment_passing_over_the_top_does_not_hit():
    assert not _hit([-200, 0, 50], [200, 0, 50])  # exactly at the top
    assert not _hit([-200, 0, 60], [200, 0, 60])
    # climbing: below the top only outside the circle (z = 50 at x = -100 entering) -> no hit
    assert not _hit([-300, 0, -50], [100, 0, 350])
    # climbing later: inside the circle it is still below the top -> hit
    assert _hit([-200, 0, 0], [200, 0, 120])


def test_segment_ending_before_the_zone_and_vertical_segments():
    assert not _hit([-300, 0, 10], [-101, 0, 10])
    assert _hit([-300, 0, 10], [-99, 0, 10])
    assert _hit([0, 0, 10], [0, 0, 100])  # vertical inside
    assert not _hit([0, 0, 60], [0, 0, 100])  # vertical above the top
    assert not _hit([150, 0, 10], [150, 0, 20])  # vertical outside


def test_crossing_between_nodes_that_node_sampling_misses():
    """Two UAVs swap sides between two nodes: at both nodes they are 400 m apart, at mid-time
    they meet."""
    t = np.array([0.0, 10.0])
    wp = np.array([[[0.0, -200.0, 100.0], [0.0, 200.0, 100.0]],
                   [[0.0, 200.0, 100.0], [0.0, -200.0, 100.0]]])
    node_d = np.linalg.norm(wp[0] - wp[1], axis=1)
    assert node_d.min() == pytest.approx(400.0)
    _, _, dmin = pairwise_min_distance(wp)
    assert dmin[0, 0] == pytest.approx(0.0, abs=1e-9)
    met = evaluate_metrics(wp, t, nfz=np.zeros((0, 4)), safety_distance_m=50.0)
    assert met["conflicts"] == 1 and met["conflict_pairs"] == 1
    assert met["min_separation_m"] == pytest.approx(0.0, abs=1e-9)
    assert met["feasible"] is False


def test_parallel_uavs_have_no_conflict_and_exact_separation():
    t = np.array([0.0, 5.0, 10.0])
    a = np.array([[0, 0, 100], [500, 0, 100], [1000, 0, 100]], float)
    wp = np.stack([a, a + [0, 300, 0]])
    met = evaluate_metrics(wp, t, nfz=ZONE + [[0, 1000, 0, 0]], safety_distance_m=250.0,
                           speed_min_mps=50.0, speed_max_mps=150.0)
    assert met["conflicts"] == 0 and met["nfz_crossings"] == 0 and met["feasible"]
    assert met["min_separation_m"] == pytest.approx(300.0)
    assert met["path_length_m"] == pytest.approx([1000.0, 1000.0])
    assert met["arrival_time_s"] == 10.0 and met["speed_violations"] == 0


def test_counts_crossings_terrain_altitude_yaw_pitch():
    class Ridge:
        def height_m(self, x, y):
            return np.where(np.abs(np.asarray(x) - 500.0) < 20.0, 95.0, 0.0)

    t = np.array([0.0, 10.0, 20.0])
    # UAV flies east through a zone at x = 250 and over a thin ridge at x = 500 (clearance 10)
    wp = np.array([[[0, 0, 100], [1000, 0, 100], [1000, 1000, 1100]]], float)
    nfz = np.array([[250.0, 0.0, 50.0, 200.0]])
    met = evaluate_metrics(wp, t, nfz=nfz, terrain=Ridge(), clearance_m=10.0, alt_max_m=1000.0,
                           yaw_max_deg=60.0, pitch_max_deg=45.0, cell_size_m=5.0)
    assert met["nfz_crossings"] == 1 and met["nfz_zones_entered"] == [[0]]
    assert met["terrain_violations"] == 1 and met["ground_collisions"] == 0
    assert met["min_clearance_m"] == pytest.approx(5.0)
    assert met["altitude_violations"] == 1
    # segment 2 heads north (yaw 90 deg from the start->goal direction 45 deg: 45 deg, ok) and
    # climbs at atan(1000 / 1000) = 45 deg: no violation
    assert met["yaw_violations"] == 0 and met["pitch_violations"] == 0
    assert met["max_yaw_deg"] == pytest.approx(45.0)
    steep = wp.copy()
    steep[0, 2, 2] = 1200.0
    assert evaluate_metrics(steep, t, nfz=nfz, pitch_max_deg=45.0)["pitch_violations"] == 1


def test_metrics_are_json_able():
    import json

    t = np.array([0.0, 1.0])
    wp = np.array([[[0, 0, 0], [1, 0, 0]], [[0, 5, 0], [1, 5, 0]]], float)
    json.dumps(evaluate_metrics(wp, t, nfz=ZONE, safety_distance_m=1.0))
