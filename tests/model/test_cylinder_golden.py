"""Without polygon zones the planner gives the plans it gave before polygons existed, bit for bit
(recorded at main 68c3d4d by ``tests/model/cylinder_golden.py``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cylinder_golden import CASES, DATA, plan_case


@pytest.mark.parametrize("name, seed, n_agents, n_iter", CASES)
def test_cylinder_plans_are_unchanged(name, seed, n_agents, n_iter):
    ref = json.loads(DATA.read_text())[name]
    plan = plan_case(name, seed, n_agents, n_iter)
    assert plan.polygons == () and plan.area_m == ()
    np.testing.assert_array_equal(plan.waypoints_m, np.asarray(ref["waypoints_m"]))
    assert plan.fitness == ref["fitness"]
    np.testing.assert_array_equal(plan.convergence_best, np.asarray(ref["convergence_best"]))
