"""Closed-loop simulation: metrics, encounters, and the safety invariants of a small fleet run."""

from __future__ import annotations

import numpy as np

from gcs_planner.dwa import DwaConfig
from gcs_planner.dwa.simulate import crossing_encounters, simulate
from gcs_planner.dwa.traffic import Traffic, straight_obstacle


def _crosser(t_c: float, at: np.ndarray, vel: list[float], radius: float = 2.0) -> Traffic:
    return Traffic(obstacles=(straight_obstacle(icao=0xABC001, radius_m=radius, start_m=at, velocity_mps=vel,
                                                start_s=t_c),))


def test_free_flight_follows_the_plan(plan3):
    r = simulate(plan3)
    m = r.metrics
    assert r.arrived.all() and m["n_arrived"] == 3
    assert m["collisions_obstacle"] == m["collisions_vehicle"] == m["separation_violations"] == 0
    assert m["nfz_entries"] == 0 and m["max_cross_track_m"] < 0.5
    assert m["modes"]["avoid"] == m["modes"]["brake"] == 0
    assert 0.0 <= m["max_arrival_delay_s"] < 4.0
    np.testing.assert_allclose(r.pos_m[:, -1], plan3.waypoints_m[:, -1], atol=1.0)
    assert r.pos_m.shape == (3, len(r.times_s), 3) and r.cmd_mps.shape == (3, len(r.times_s) - 1, 3)


def test_three_vehicles_one_crossing_obstacle(plan3):
    t_c = 10.0  # the lead is at x = 80 at t = 10 s; the obstacle crosses there, from the south, at 8 m/s
    lead = plan3.position_at(t_c)[0]
    r = simulate(plan3, _crosser(t_c, lead, [0.0, 8.0, 0.0]))
    m = r.metrics
    assert m["collisions_obstacle"] == 0 and m["collisions_vehicle"] == 0
    assert m["min_obstacle_clearance_m"] > 0.5
    assert r.arrived.all()
    assert m["min_vehicle_separation_m"] > plan3.safety_distance_m and m["separation_violations"] == 0
    assert m["modes"]["avoid"] > 0  # it really had to avoid
    # without the DWA reacting (static treatment) the same encounter is a collision
    r_static = simulate(plan3, _crosser(t_c, lead, [0.0, 8.0, 0.0]), static_obstacles=True)
    assert r_static.metrics["collisions_obstacle"] >= 1


def test_encounters_are_seeded_and_cross_the_plan(plan3):
    a = crossing_encounters(plan3, 20, seed=5)
    b = crossing_encounters(plan3, 20, seed=5)
    c = crossing_encounters(plan3, 20, seed=6)
    ts = np.linspace(0, 20, 201)
    assert all(np.array_equal(x.positions_m(ts), y.positions_m(ts)) for x, y in zip(a, b))
    assert not all(np.array_equal(x.positions_m(ts), y.positions_m(ts)) for x, y in zip(a, c))
    # every encounter obstacle passes within (offset + radius) of some planned position at the same time
    planned = plan3.position_at(ts)  # (M, T, 3)
    for tr in a:
        d = np.linalg.norm(planned - tr.positions_m(ts)[None, :, 0, :], axis=2).min()
        assert d < 2.0 * np.sqrt(1 + 1 + 0.25) + 1e-6 + 0.8 * 0.1 * 10  # offset box diagonal + sampling


def test_seeded_encounters_no_collision(plan3):
    cfg = DwaConfig.from_plan(plan3)
    for tr in crossing_encounters(plan3, 4, seed=11):
        m = simulate(plan3, tr, cfg=cfg).metrics
        assert m["collisions_obstacle"] == 0 and m["collisions_vehicle"] == 0, m
        assert m["n_arrived"] == 3


def test_simulation_deterministic(plan3):
    t_c = 10.0
    tr = _crosser(t_c, plan3.position_at(t_c)[1], [-5.0, 5.0, 0.0])
    a, b = simulate(plan3, tr, t_max_s=12.0), simulate(plan3, tr, t_max_s=12.0)
    np.testing.assert_array_equal(a.pos_m, b.pos_m)
    assert a.metrics == b.metrics


def test_observation_noise_is_seeded(plan3):
    t_c = 10.0
    tr = _crosser(t_c, plan3.position_at(t_c)[0], [0.0, 8.0, 0.0])
    a = simulate(plan3, tr, t_max_s=12.0, obs_noise_m=0.3, seed=4)
    b = simulate(plan3, tr, t_max_s=12.0, obs_noise_m=0.3, seed=4)
    c = simulate(plan3, tr, t_max_s=12.0, obs_noise_m=0.3, seed=5)
    np.testing.assert_array_equal(a.pos_m, b.pos_m)
    assert not np.array_equal(a.pos_m, c.pos_m)
    assert a.metrics["collisions_obstacle"] == 0 and c.metrics["collisions_obstacle"] == 0


def test_copter_scenario_head_on_regression():
    """copter-3uav-v (NI-GWO plan, seed 1, stored), seeded encounter 34 of seed 0: an obstacle head-on
    at 9.7 m/s.  A DWA that admitted samples by the own stopping time only braked in its path."""
    from pathlib import Path

    from gcs_planner.plan_file import read_plan

    plan = read_plan(Path(__file__).parent / "data" / "copter-3uav-v-seed1.result.json")
    assert plan.scenario_name == "copter-3uav-v"
    tr = crossing_encounters(plan, 100, seed=0)[34]
    m = simulate(plan, tr, t_max_s=45.0).metrics  # the encounter is at t ~ 34 s
    assert m["collisions_obstacle"] == 0 and m["collisions_vehicle"] == 0
    assert m["min_obstacle_clearance_m"] > 0.5 and m["modes"]["avoid"] > 0
