"""Each cost term on hand-made paths; vectorized == per-row; numba == numpy."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_planner.model import build_problem
from gcs_planner.model.costs import HEIGHT_PENALTY, raw_terms_numpy
from gcs_planner.model.kernels import raw_terms_numba

from _model_scenarios import make_scenario


def _straight(p, z_offset=0.0):
    """Row of straight tracks at constant height start z + z_offset (step at node 1)."""
    X = np.zeros((1, p.dim))
    X.reshape(1, p.enc.n_uav, p.enc.n_nodes_inner, 2)[0, :, 0, 1] = z_offset
    return X


def test_length_of_straight_tracks_is_the_straight_distance():
    sc = make_scenario(nfz=())
    p = build_problem(sc, backend="numpy")
    c = p.costs(_straight(p))
    assert c["length"][0] == pytest.approx(3 * 8000.0 / sc.cell_size_m)
    assert c["threat"][0] == 0.0 and c["coord"][0] == 0.0
    assert c["yaw"][0] == 0.0 and c["pitch"][0] == 0.0


def test_threat_zero_outside_positive_inside():
    far = make_scenario(nfz=((5000.0, 9000.0, 300.0, 1000.0),))
    near = make_scenario(nfz=((5000.0, 5000.0, 300.0, 1000.0),))  # on UAV 1's straight track
    low = make_scenario(nfz=((5000.0, 5000.0, 300.0, 150.0),))  # top below the track (z 200)
    vals = [build_problem(s, backend="numpy").costs(_straight(build_problem(s)))["threat"][0]
            for s in (far, near, low)]
    assert vals[0] == 0.0
    assert vals[1] > 0.0
    assert vals[2] == 0.0


def test_threat_grows_towards_the_axis():
    def threat(y):
        sc = make_scenario(n_uav=1, nfz=((5000.0, y, 600.0, 1000.0),))
        p = build_problem(sc, backend="numpy")
        return p.costs(_straight(p))["threat"][0]

    # the UAV flies along y = 5000; the zone of radius 600 moves away from its axis
    assert threat(5000.0) > threat(5300.0) > threat(5500.0) > 0.0 == threat(5700.0)


def test_threat_sees_a_clip_between_the_five_samples():
    """A zone that only the segment's interior between samples reaches is still costed."""
    sc = make_scenario(n_uav=1, nfz=())
    p = build_problem(sc, backend="numpy")
    step = float(p.enc.step_x_m[0])
    # node 1 at along = step; samples at 0, .25 step, ...; a small zone just beside the track at
    # along 0.125 step (between the first two samples)
    x = 1000.0 + 0.125 * step
    sc2 = make_scenario(n_uav=1, nfz=((x, 5000.0 + 20.0, 30.0, 1000.0),))
    p2 = build_problem(sc2, backend="numpy")
    assert p2.costs(_straight(p2))["threat"][0] > 0.0


def test_height_cost_inside_band_and_penalty_outside():
    sc = make_scenario(nfz=())
    p = build_problem(sc, backend="numpy")
    base = p.costs(_straight(p))["height"][0]
    higher = p.costs(_straight(p, 50.0))["height"][0]
    # 3 UAVs x D nodes each 50 m (5 cells) higher: +15 D cells, all inside the band
    assert higher - base == pytest.approx(3 * sc.n_waypoints * 5.0, rel=1e-9)
    above_max = p.costs(_straight(p, 300.0))["height"][0]  # 500 m > alt_max 400 m
    assert above_max > HEIGHT_PENALTY * 3 * sc.n_waypoints


def test_height_penalty_below_terrain_floor():
    sc = make_scenario(nfz=())  # hill of 100 m at (5000, 2000), far from the tracks at y ~ 5000
    p = build_problem(sc, backend="numpy")
    X = _straight(p, -190.0)  # z = 10 m < clearance 20 m above flat ground
    assert p.costs(X)["height"][0] > HEIGHT_PENALTY


def test_closing_segment_yaw_is_penalised():
    sc = make_scenario(nfz=())
    p = build_problem(sc, backend="numpy")
    X = np.zeros((1, p.dim))
    V = X.reshape(1, 3, sc.n_waypoints, 2)
    V[0, 0, :, 0] = p.enc.vy_max_mps[0]  # UAV 0 drifts left at the yaw limit on every node
    c = p.costs(X)
    assert c["yaw"][0] > 0.0  # only the closing segment (back to the goal) exceeds the limit


def test_coordination_counts_pairs():
    sc = make_scenario(nfz=())
    p = build_problem(sc, backend="numpy")
    Q = sc.weights.coord_penalty
    assert p.costs(_straight(p))["coord"][0] == 0.0
    # swing UAV 0 (y = 4600) and UAV 2 (y = 5400) onto UAV 1's track: 2 pairs x 1 + 1 pair
    X = np.zeros((1, p.dim))
    V = X.reshape(1, 3, sc.n_waypoints, 2)
    V[0, 0, 0, 0] = 400.0 / p.t_s
    V[0, 0, 1, 0] = -400.0 / p.t_s
    coord_one = p.costs(X)["coord"][0]
    # UAV 0 reaches UAV 1's track at node 1 and returns at node 2: conflicts on segments 0 and 1
    assert coord_one >= 2 * Q and coord_one <= 2 * 2 * Q
    V[0, 2, 0, 0] = -400.0 / p.t_s
    V[0, 2, 1, 0] = 400.0 / p.t_s
    coord_three = p.costs(X)["coord"][0]
    # now pairs (0,1), (1,2) and (0,2) each conflict on segments 0 and 1
    assert 6 * Q <= coord_three <= 12 * Q


def test_fitness_is_weighted_sum(scenario):
    p = build_problem(scenario, backend="numpy")
    X = np.random.default_rng(1).uniform(p.bounds[:, 0], p.bounds[:, 1], (4, p.dim)) * 0.2
    c = p.costs(X)
    w = scenario.weights
    expect = w.length * c["length"] + w.threat * c["threat"] + w.chara * c["chara"] + w.coord * c["coord"]
    np.testing.assert_allclose(p.fun(X), expect)
    np.testing.assert_allclose(c["chara"], c["yaw"] + c["pitch"] + c["height"])
    comps = p.components(X)
    assert comps.shape == (4, 4)
    np.testing.assert_allclose(comps[:, 1], c["threat"])


@pytest.mark.parametrize("seed", [0, 1])
def test_vectorized_equals_per_row_and_numba_equals_numpy(seed):
    sc = make_scenario(5, n_waypoints=6)
    p = build_problem(sc, backend="numpy")
    rng = np.random.default_rng(seed)
    X = rng.uniform(p.bounds[:, 0], p.bounds[:, 1], (30, p.dim)) * rng.choice([0.05, 0.3, 1.0], (30, 1))
    full = raw_terms_numpy(p.model, X)
    rows = np.vstack([raw_terms_numpy(p.model, X[k : k + 1]) for k in range(30)])
    np.testing.assert_allclose(full, rows, rtol=1e-12, atol=1e-9)
    fast = raw_terms_numba(p.model, X)
    np.testing.assert_allclose(fast, full, rtol=1e-9, atol=1e-9)
    assert np.any(full[:, 1] > 0) and np.any(full[:, 5] > 0)  # zones and pairs are exercised


def test_numba_equals_numpy_on_the_default_scenario():
    """Real terrain, 11 zones, 5 UAVs: rows near a feasible plan and random rows."""
    from gcs_planner.planner import construct_detour
    from gcs_planner.scenario import DEFAULT_SCENARIO, load_scenario

    p = build_problem(load_scenario(DEFAULT_SCENARIO), backend="numpy")
    b = p.bounds
    rng = np.random.default_rng(5)
    x0 = construct_detour(p)
    near = np.clip(x0 + rng.standard_normal((40, p.dim)) * 0.03 * (b[:, 1] - b[:, 0]), b[:, 0], b[:, 1])
    X = np.vstack([x0[None], near, rng.uniform(b[:, 0], b[:, 1], (20, p.dim))])
    ref = raw_terms_numpy(p.model, X)
    np.testing.assert_allclose(raw_terms_numba(p.model, X), ref, rtol=1e-9, atol=1e-9)
    assert ref[0, 1] == 0.0 and np.any(ref[1:, 1] > 0)  # the seed avoids the zones, noise does not
