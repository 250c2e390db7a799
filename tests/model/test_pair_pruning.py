"""The coordination term pruned by space-time bounds is exact: same fitness as all pairs.

``costs.pair_segment_candidates`` keeps the pair-segments that can come within the safety
distance for some row inside the decision bounds; the kernel sums only those for rows inside the
bounds and falls back to all pairs for a row outside them.  The construction's programme skips
planned UAVs that cannot come near a stage, with the same result.
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs_planner.model import build_problem
from gcs_planner.model.costs import combine, pair_segment_candidates, raw_terms_numpy, weighted
from gcs_planner.model.kernels import all_pair_segments, dp_polygon_args, lateral_dp_kernel, raw_terms_numba
from gcs_planner.scenario import load_scenario

from _model_scenarios import FakeScenario, make_scenario


def _population(p, rng, n=64):
    """Rows inside the bounds: uniform, near-straight (many conflicts) and on the box corners."""
    b = p.bounds
    X = rng.uniform(b[:, 0], b[:, 1], (n, p.dim))
    X[: n // 4] *= 0.02
    X[n // 4: n // 2] = np.where(rng.random((n // 4, p.dim)) < 0.5, b[:, 0], b[:, 1])
    return X


@pytest.mark.parametrize("name", ["fleet-20uav-v-8nfz", "fleet-100uav-v-10nfz", "paper-7uav-diamond-11nfz"])
def test_pruned_fitness_equals_all_pairs_on_random_populations(name):
    p = build_problem(load_scenario(name))
    full = all_pair_segments(p.enc.n_uav, p.enc.n_nodes)
    assert len(p.model.pair_candidates) < len(full)
    X = _population(p, np.random.default_rng(7))
    pruned = raw_terms_numba(p.model, X, pairs=p.model.pair_candidates)
    every = raw_terms_numba(p.model, X, pairs=full)
    assert (every[:, 5] > 0).sum() >= 10  # the population does have conflicts to keep
    np.testing.assert_array_equal(pruned, every)
    f_pruned = weighted(p.model, combine(pruned))
    np.testing.assert_array_equal(f_pruned, weighted(p.model, combine(every)))
    np.testing.assert_array_equal(p.fun(X), f_pruned)  # the default path of the problem
    np.testing.assert_allclose(pruned, raw_terms_numpy(p.model, X), rtol=1e-9, atol=1e-9)


def test_candidates_grow_with_the_fleet_not_with_its_pairs():
    """A V translated along parallel tracks: only slots level along the track can meet."""
    for name in ("fleet-20uav-v-8nfz", "fleet-50uav-v-8nfz", "fleet-100uav-v-10nfz"):
        p = build_problem(load_scenario(name))
        M, S = p.enc.n_uav, p.enc.n_nodes - 1
        assert len(p.model.pair_candidates) <= M * S  # all pairs: M (M - 1) / 2 * S
        pairs = {(int(m), int(j)) for m, j, _ in p.model.pair_candidates}
        ahead = p.enc.starts_m[:, :2] @ p.enc.along_unit[0]
        for m, j in pairs:  # every kept pair is level along the track within the safety distance
            assert abs(ahead[m] - ahead[j]) < p.model.safety_distance_m


def _far_pair():
    """Two UAVs 8 km apart abreast: the first segments cannot bring them together in bounds."""
    starts = np.array([[1000.0, 1000.0, 200.0], [1000.0, 9000.0, 200.0]])
    goals = np.array([[9000.0, 1000.0, 200.0], [9000.0, 9000.0, 200.0]])
    return build_problem(FakeScenario(starts=starts, goals=goals, nfz=()))


def test_far_pair_segments_are_pruned_and_kept_when_they_can_meet():
    p = _far_pair()
    cand = pair_segment_candidates(p.enc, p.model.safety_distance_m)
    segs = set(cand[:, 2].tolist())
    reach = p.enc.vy_max_mps[0] * p.enc.t_s  # lateral reach per node [m]
    first_meet = int(np.ceil((8000.0 - 250.0) / (2 * reach))) - 1  # first node where they can meet
    assert 0 not in segs
    assert set(range(first_meet, p.enc.n_nodes - 1)) <= segs


def test_a_row_outside_the_bounds_is_scored_over_all_pairs():
    """Both UAVs jump 4 km towards each other at node 1 (beyond the yaw bound): they meet in a
    pruned segment, and the fallback still counts the conflict."""
    p = _far_pair()
    X = np.zeros((1, p.dim))
    V = X.reshape(1, 2, p.enc.n_nodes_inner, 2)
    V[0, 0, 0, 0] = 4000.0 / p.enc.t_s  # UAV 0 north (its lateral axis) by 4 km
    V[0, 0, 1, 0] = -4000.0 / p.enc.t_s
    V[0, 1, 0, 0] = -4000.0 / p.enc.t_s  # UAV 1 south by 4 km
    V[0, 1, 1, 0] = 4000.0 / p.enc.t_s
    assert np.any(np.abs(X[0]) > p.bounds[:, 1])
    got = raw_terms_numba(p.model, X, pairs=p.model.pair_candidates)
    ref = raw_terms_numpy(p.model, X)
    assert ref[0, 5] > 0
    np.testing.assert_allclose(got, ref, rtol=1e-9)


def test_construction_ignores_planned_uavs_that_cannot_come_near():
    """The programme's result with far-away planned UAVs equals the one without them; a planned
    UAV on the track does change it (the pruning keeps the ones that matter)."""
    p = build_problem(make_scenario(n_uav=1, nfz=((5000.0, 5000.0, 600.0, 400.0),)))
    enc, m = p.enc, p.model
    D, N = enc.n_nodes_inner, enc.n_nodes
    step = float(enc.step_x_m[0])
    dy = step * np.tan(np.radians(m.yaw_max_deg))
    ygrid = np.linspace(-2000.0, 2000.0, 41)
    along = enc.starts_m[0, :2] + np.arange(N)[:, None] * step * enc.along_unit[0]

    def run(others):
        return lateral_dp_kernel(ygrid, step, D, dy, np.ascontiguousarray(enc.starts_m[0, :2]),
                                 np.ascontiguousarray(enc.along_unit[0]),
                                 np.ascontiguousarray(enc.lateral_unit[0]), m.nfz, 20.0,
                                 np.ascontiguousarray(others), 250.0, 300.0,
                                 np.asarray(m.box_m, dtype=float), 1e7, 1e4, 1e6, *dp_polygon_args(m))

    alone_y, alone_c = run(np.zeros((0, N, 2)))
    far = np.stack([along + [0.0, 4000.0], along + [600.0, 0.0], along - [0.0, 4000.0]])  # abreast / ahead
    far_y, far_c = run(far)
    np.testing.assert_array_equal(far_y, alone_y)
    assert far_c == alone_c
    path = along + np.concatenate([[0.0], alone_y, [0.0]])[:, None] * enc.lateral_unit[0]
    _, near_c = run(path[None])  # a planned UAV on the very path, at the same times
    assert near_c > alone_c
