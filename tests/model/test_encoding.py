"""Timestamp segmentation: decode/encode invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs_planner.errors import ConfigError
from gcs_planner.model import build_encoding, build_problem


def _random_rows(problem, n, seed=0):
    b = problem.bounds
    return np.random.default_rng(seed).uniform(b[:, 0], b[:, 1], size=(n, problem.dim))


def test_starts_goals_exact_and_shapes(scenario):
    p = build_problem(scenario, backend="numpy")
    X = _random_rows(p, 7)
    wp = p.decode(X)
    M, D = 3, scenario.n_waypoints
    assert wp.shape == (7, M, D + 2, 3)
    assert p.dim == M * D * 2 and p.bounds.shape == (p.dim, 2)
    np.testing.assert_array_equal(wp[:, :, 0], np.broadcast_to(scenario.starts_m(), (7, M, 3)))
    np.testing.assert_array_equal(wp[:, :, -1], np.broadcast_to(scenario.goals_m(), (7, M, 3)))
    np.testing.assert_allclose(p.times_s, np.arange(D + 2) * p.t_s)


def test_t_s_is_midpoint_of_common_range(scenario):
    p = build_problem(scenario)
    l = np.linalg.norm(scenario.goals_m()[:, :2] - scenario.starts_m()[:, :2], axis=1)
    D = scenario.n_waypoints
    lo = l.max() / (scenario.limits.speed_max_mps * (D + 1))
    hi = l.min() / (scenario.limits.speed_min_mps * (D + 1))
    assert p.t_s == pytest.approx(0.5 * (lo + hi))
    # along-track speed constant and inside the speed range
    assert np.all(p.enc.vx_mps >= scenario.limits.speed_min_mps)
    assert np.all(p.enc.vx_mps <= scenario.limits.speed_max_mps)


def test_along_track_positions_are_equally_spaced(scenario):
    p = build_problem(scenario)
    wp = p.decode(_random_rows(p, 3))
    rel = wp[..., :2] - scenario.starts_m()[None, :, None, :2]
    along = np.einsum("amnk,mk->amn", rel, p.enc.along_unit)
    N = scenario.n_waypoints + 2
    expect = np.broadcast_to(np.arange(N)[None, None, :] * p.enc.step_x_m[None, :, None], along.shape)
    np.testing.assert_allclose(along, expect, atol=1e-6)


def test_bounds_imply_yaw_and_pitch_limits_on_free_segments(scenario):
    """Corners of the box: segments 0..D-1 (all but the closing one) respect both limits."""
    p = build_problem(scenario)
    b = p.bounds
    rng = np.random.default_rng(3)
    X = np.where(rng.random((50, p.dim)) < 0.5, b[:, 0], b[:, 1])
    wp = p.decode(X)
    seg = np.diff(wp, axis=2)[:, :, :-1]  # drop the closing segment
    along = np.einsum("amsk,mk->ams", seg[..., :2], p.enc.along_unit)
    lateral = np.einsum("amsk,mk->ams", seg[..., :2], p.enc.lateral_unit)
    yaw = np.degrees(np.arctan2(np.abs(lateral), along))
    pitch = np.degrees(np.arctan2(np.abs(seg[..., 2]), np.hypot(seg[..., 0], seg[..., 1])))
    assert yaw.max() <= 60.0 + 1e-9 and yaw.max() > 59.9
    assert pitch.max() <= 45.0 + 1e-9
    assert p.costs(X)["yaw"].shape == (50,)


def test_encode_inverts_decode(scenario):
    p = build_problem(scenario)
    X = _random_rows(p, 5)
    np.testing.assert_allclose(p.encode(p.decode(X)), X, atol=1e-9)


def test_layout_is_per_uav_per_node_vy_dz(scenario):
    """Row order of S_Search: (V_y(1,1), dz(1,1), ..., V_y(M,D), dz(M,D))."""
    p = build_problem(scenario)
    X = np.zeros((1, p.dim))
    D = scenario.n_waypoints
    X[0, 2 * D + 1] = 10.0  # UAV 1 (0-based), node 1, dz
    lat, z = p.enc.local(X)
    assert z[0, 1, 1] == pytest.approx(scenario.starts_m()[1, 2] + 10.0)
    assert np.all(z[0, 1, 2:-1] == z[0, 1, 1])  # heights accumulate
    assert np.all(z[0, [0, 2], 1:-1] == scenario.starts_m()[0, 2])
    assert np.all(lat == 0)


def test_empty_timestamp_range_is_a_config_error():
    S = np.array([[0.0, 0.0, 100.0], [0.0, 500.0, 100.0]])
    G = np.array([[1000.0, 0.0, 100.0], [5000.0, 500.0, 100.0]])
    with pytest.raises(ConfigError, match="no common timestamp"):
        build_encoding(S, G, n_inner=4, speed_min_mps=10.0, speed_max_mps=12.0,
                       yaw_max_rad=math.radians(60), pitch_max_rad=math.radians(45))
