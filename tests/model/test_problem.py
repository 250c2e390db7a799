"""Problem: repair, to_plan, metrics wiring."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_planner.model import build_problem
from gcs_planner.model.costs import node_violations

from _model_scenarios import make_scenario


def test_repair_moves_violating_nodes_to_the_midpoint_of_their_neighbours():
    x4 = 1000.0 + 4 * 8000.0 / 9  # node n = 4 of the test tracks (D = 8, step 888.9 m)
    sc = make_scenario(nfz=((x4, 5000.0, 200.0, 1000.0),))
    p = build_problem(sc)
    X = np.zeros((1, p.dim))
    V = X.reshape(1, 3, sc.n_waypoints, 2)
    V[0, 1, 2, 0] = 100.0 / p.t_s  # node 3 of UAV 1 moved 100 m left, node 4 back on the track
    V[0, 1, 3, 0] = -100.0 / p.t_s
    V[0, 1, 3, 1] = 30.0  # and node 4 30 m higher than nodes 3 and 5 would put it
    V[0, 1, 4, 1] = -30.0
    bad = node_violations(p.model, X)
    assert bad[0].sum() == 1 and bad[0, 1, 3]  # only node n = 4 of UAV 1 is inside the zone
    lat0, z0 = p.enc.local(X)
    R = p.repair(X)
    lat1, z1 = p.enc.local(R)
    assert lat1[0, 1, 4] == pytest.approx(50.0)  # midpoint of 100 (node 3) and 0 (node 5)
    assert z1[0, 1, 4] == pytest.approx(z0[0, 1, 3])  # midpoint of equal neighbours
    mask = np.ones_like(lat0, dtype=bool)
    mask[0, 1, 4] = False
    np.testing.assert_allclose(lat1[mask], lat0[mask], atol=1e-9)  # every other node unchanged
    np.testing.assert_allclose(z1[mask], z0[mask], atol=1e-9)
    b = p.bounds
    assert np.all(R >= b[:, 0]) and np.all(R <= b[:, 1])


@pytest.mark.parametrize("name", ["paper-5uav-v-11nfz", "paper-7uav-diamond-11nfz", "copter-3uav-v"])
def test_node_violations_kernel_equals_numpy(name):
    from gcs_planner.model.kernels import node_violations_numba
    from gcs_planner.optimize import minimize
    from gcs_planner.scenario import load_scenario

    p = build_problem(load_scenario(name))
    b = p.bounds
    rng = np.random.default_rng(4)
    X = b[:, 0] + rng.random((300, p.dim)) * (b[:, 1] - b[:, 0])
    got = node_violations_numba(p.model, X)
    assert got.dtype == bool and got.shape == (300, p.enc.n_uav, p.enc.n_nodes_inner)
    np.testing.assert_array_equal(got, node_violations(p.model, X))
    assert 0 < got.mean() < 1  # both kinds of node are in the sample
    # and on a population that has converged onto the band (nodes near the terrain floor)
    pack = minimize(p.fun, b, method="ni-gwo", n_agents=40, maxiter=15, rng=1).population
    np.testing.assert_array_equal(node_violations_numba(p.model, pack), node_violations(p.model, pack))
    numpy_p = build_problem(load_scenario(name), backend="numpy")
    np.testing.assert_allclose(p.repair(X), numpy_p.repair(X), rtol=0, atol=1e-9)


def test_repair_without_violations_is_identity(scenario):
    sc = make_scenario(nfz=())
    p = build_problem(sc)
    X = np.zeros((2, p.dim))
    np.testing.assert_array_equal(p.repair(X), X)


def test_to_plan_carries_costs_metrics_and_frame(scenario):
    p = build_problem(scenario)
    x = np.zeros(p.dim)
    plan = p.to_plan(x, None, algorithm="test", seed=4, n_agents=3, n_iter=2, nfev=6, runtime_s=0.1)
    assert plan.waypoints_m.shape == (3, scenario.n_waypoints + 2, 3)
    np.testing.assert_allclose(plan.times_s, p.times_s)
    assert plan.costs["fitness"] == pytest.approx(float(p.fun(x[None])[0]))
    assert set(plan.costs) >= {"length", "threat", "chara", "coord", "yaw", "pitch", "height"}
    # the straight tracks cross both zones of the test scenario: the plan says so
    assert plan.metrics["nfz_crossings"] > 0 and plan.success is False
    assert plan.nfz[0].radius_m == 600.0 and plan.safety_distance_m == 250.0
    assert plan.seed == 4 and plan.nfev == 6


def test_nfev_counter_counts_rows(scenario):
    p = build_problem(scenario)
    n0 = p.nfev
    p.fun(np.zeros((5, p.dim)))
    p.components(np.zeros((2, p.dim)))
    assert p.nfev - n0 == 7
