"""Formation slots: distinct, spacing-apart, deterministic, rotating with the heading."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs_planner.scenario.formation import (
    FormationKind,
    body_offsets,
    heading_deg_between,
    min_pairwise_distance_m,
    rotate_body_to_enu,
    slots_enu,
)

KINDS = list(FormationKind)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n", range(1, 10))
def test_slots_distinct_and_at_least_spacing_apart(kind, n):
    spacing = 300.0
    safety = 250.0
    off = body_offsets(kind, n, spacing)
    assert off.shape == (n, 2) and off.dtype == np.float64
    np.testing.assert_array_equal(off[0], [0.0, 0.0])  # slot 0 = the leader at the front
    assert np.all(off[:, 0] <= 1e-12)  # nobody ahead of the leader
    if n >= 2:
        assert min_pairwise_distance_m(off) == pytest.approx(spacing)  # nearest neighbours = spacing
        assert min_pairwise_distance_m(off) >= safety
    p = slots_enu(kind, n, spacing, 37.0, (1000.0, 2000.0, 50.0))
    assert p.shape == (n, 3)
    np.testing.assert_allclose(p[:, :2].mean(axis=0), [1000.0, 2000.0], atol=1e-9)  # centroid at the centre
    assert np.all(p[:, 2] == 50.0)
    if n >= 2:
        assert min_pairwise_distance_m(p) == pytest.approx(spacing)  # rotation keeps distances
    np.testing.assert_array_equal(off, body_offsets(kind, n, spacing))  # deterministic


def test_v_shape_is_symmetric_and_alternates_right_left():
    off = body_offsets(FormationKind.V, 5, 1.0)
    assert off[1, 1] > 0 and off[2, 1] < 0 and off[3, 1] > 0 and off[4, 1] < 0  # y right
    np.testing.assert_allclose(off[1], off[2] * [1, -1])
    np.testing.assert_allclose(off[3], 2 * off[1])  # the arms are straight lines


def test_echelon_is_one_line_back_right():
    off = body_offsets(FormationKind.ECHELON, 4, 2.0)
    d = np.diff(off, axis=0)
    np.testing.assert_allclose(d, np.tile([-math.sqrt(2), math.sqrt(2)], (3, 1)))


def test_diamond_of_four_is_the_classic_diamond():
    off = body_offsets(FormationKind.DIAMOND, 4, math.sqrt(2))
    np.testing.assert_allclose(off, [[0, 0], [-1, 1], [-1, -1], [-2, 0]])
    seven = body_offsets(FormationKind.DIAMOND, 7, math.sqrt(2))
    np.testing.assert_allclose(seven[4:], [[-3, 1], [-3, -1], [-4, 0]])  # a second diamond off the tail


def test_heading_rotation_enu():
    fwd_right = np.array([[1.0, 0.0], [0.0, 1.0]])  # one metre forward, one metre right
    np.testing.assert_allclose(rotate_body_to_enu(fwd_right, 0.0), [[0, 1], [1, 0]], atol=1e-12)  # north; right = east
    np.testing.assert_allclose(rotate_body_to_enu(fwd_right, 90.0), [[1, 0], [0, -1]], atol=1e-12)  # east; south
    np.testing.assert_allclose(rotate_body_to_enu(fwd_right, 180.0), [[0, -1], [-1, 0]], atol=1e-12)
    h = 45.0
    r = rotate_body_to_enu(fwd_right, h)
    np.testing.assert_allclose(r[0], [math.sqrt(0.5)] * 2)


@pytest.mark.parametrize("kind", KINDS)
def test_formation_rotates_with_heading(kind):
    """The leader is always the slot furthest along the heading; the shape turns rigidly."""
    base = slots_enu(kind, 5, 10.0, 0.0, (0.0, 0.0, 0.0))[:, :2]
    for h in (30.0, 90.0, 200.0):
        p = slots_enu(kind, 5, 10.0, h, (0.0, 0.0, 0.0))[:, :2]
        a = math.radians(h)
        fwd = np.array([math.sin(a), math.cos(a)])
        assert int(np.argmax(p @ fwd)) == 0
        rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])  # row vectors, clockwise by h
        np.testing.assert_allclose(p, base @ rot, atol=1e-9)


def test_heading_between_points():
    assert heading_deg_between(np.array([0, 0]), np.array([0, 5])) == pytest.approx(0.0)
    assert heading_deg_between(np.array([0, 0]), np.array([5, 5])) == pytest.approx(45.0)
    assert heading_deg_between(np.array([0, 0]), np.array([-5, 0])) == pytest.approx(270.0)


def test_scenario_slots_follow_the_start_goal_direction():
    from gcs_planner.scenario import load_scenario

    s = load_scenario("paper-5uav-v-11nfz")
    assert s.heading_deg == pytest.approx(45.0)
    st, gl = s.starts_m(), s.goals_m()
    np.testing.assert_allclose(st.mean(axis=0), s.start_m, atol=1e-9)
    np.testing.assert_allclose(gl - st, np.tile(np.subtract(s.goal_m, s.start_m), (5, 1)), atol=1e-9)
    np.testing.assert_allclose(s.straight_lengths_m(), np.hypot(7600.0, 7600.0))
