"""plan_mission: determinism, feasibility at a small budget, budget accounting."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_planner.errors import ConfigError
from gcs_planner.planner import POLISH_BATCH, POLISH_ITERS, construct_detour, plan_mission
from gcs_planner.scenario import DEFAULT_SCENARIO, load_scenario


@pytest.fixture(scope="module")
def default_scenario():
    return load_scenario(DEFAULT_SCENARIO)


def test_same_seed_same_plan(default_scenario):
    a = plan_mission(default_scenario, n_agents=20, n_iter=5, seed=3)
    b = plan_mission(default_scenario, n_agents=20, n_iter=5, seed=3)
    c = plan_mission(default_scenario, n_agents=20, n_iter=5, seed=4)
    np.testing.assert_array_equal(a.waypoints_m, b.waypoints_m)
    assert a.fitness == b.fitness
    assert not np.array_equal(a.waypoints_m, c.waypoints_m)


def test_small_budget_plan_of_default_scenario_is_feasible(default_scenario):
    plan = plan_mission(default_scenario, n_agents=40, n_iter=10, seed=0)
    m = plan.metrics
    assert m["nfz_crossings"] == 0 and m["conflicts"] == 0
    assert plan.success
    np.testing.assert_allclose(plan.waypoints_m[:, 0], default_scenario.starts_m())
    np.testing.assert_allclose(plan.waypoints_m[:, -1], default_scenario.goals_m())
    # every evaluation counts: the optimizer's 40 x 10 rows plus the polish rows
    assert plan.nfev == 40 * 10 + 1 + POLISH_ITERS * POLISH_BATCH
    assert plan.convergence_best.shape == (10,)
    assert np.all(np.diff(plan.convergence_best) <= 0)
    assert plan.fitness <= plan.convergence_best[-1] + 1e-9


def test_detour_construction_is_free_of_crossings(default_scenario):
    from gcs_planner.model import build_problem

    p = build_problem(default_scenario)
    x0 = construct_detour(p)
    met = p.metrics(p.decode(x0[None])[0])
    assert met["nfz_crossings"] == 0
    assert np.all(x0 >= p.bounds[:, 0]) and np.all(x0 <= p.bounds[:, 1])


def test_plain_mode_has_no_extra_evaluations(default_scenario):
    plan = plan_mission(default_scenario, n_agents=20, n_iter=3, seed=1, polish=False)
    assert plan.nfev == 60
    assert plan.algorithm_params["stages"]["polish"] is False


def test_progress_and_callback_stop(default_scenario):
    seen = []
    plan = plan_mission(default_scenario, n_agents=20, n_iter=8, seed=1,
                        progress=lambda i, n, f: seen.append((i, n)),
                        callback=lambda r: r.nit >= 3)
    assert seen[0] == (1, 8) and seen[-1] == (3, 8)
    assert plan.n_iter == 3 and "callback" in plan.message


def test_unknown_algorithm_is_a_config_error(default_scenario):
    with pytest.raises(ConfigError, match="unknown algorithm"):
        plan_mission(default_scenario, algorithm="sa")


@pytest.mark.parametrize("algorithm", ["gwo", "mp-gwo", "pso", "abc"])
def test_every_algorithm_plans(default_scenario, algorithm):
    plan = plan_mission(default_scenario, algorithm=algorithm, n_agents=20, n_iter=3, seed=2)
    assert plan.algorithm == algorithm and np.isfinite(plan.fitness)
