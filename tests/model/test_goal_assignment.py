"""Formation slots assigned to goals jointly: straight synchronised tracks never cross.

``build_problem`` matches the UAVs to the goal slots by ``assign_goal_slots`` (minimum sum of
squared start-goal distances) for a real Scenario; the matching is reported in
``Problem.goal_slots`` and ``Plan.metrics["goal_slots"]`` (and so in the plan file).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from gcs_planner.model import build_problem
from gcs_planner.model.encoding import assign_goal_slots
from gcs_planner.plan_file import plan_from_dict, plan_to_dict
from gcs_planner.planner import plan_mission
from gcs_planner.scenario import Scenario, list_scenarios, load_scenario

from _model_scenarios import make_scenario


def _min_distance_straight(p) -> float:
    """Smallest distance [m] between any two UAVs flying the straight row (X = 0), sampled finely
    along the shared timed segments."""
    wp = p.decode(np.zeros((1, p.dim)))[0]
    f = np.linspace(0.0, 1.0, 101)
    P = (wp[:, :-1, None, :] + f[None, None, :, None] * np.diff(wp, axis=1)[:, :, None, :]).reshape(len(wp), -1, 3)
    d = np.linalg.norm(P[:, None] - P[None], axis=3)
    d[np.arange(len(wp)), np.arange(len(wp))] = np.inf
    return float(d.min())


@pytest.fixture(scope="module")
def reversed_echelon():
    """The 7-UAV echelon arriving turned by 180 deg (400 m spacing): slot m's goal lies across
    the formation, so UAV m -> goal slot m makes every track cross the others."""
    base = load_scenario("paper-7uav-echelon-11nfz")
    t = copy.deepcopy(base.to_dict())
    t["formation"].update(goal_heading_deg=base.heading_deg + 180.0, spacing_m=400.0)
    return Scenario.from_dict(t, "<reversed-echelon>")


def test_identity_crosses_and_the_assignment_does_not(reversed_echelon):
    same = build_problem(reversed_echelon, assign_goals=False)
    joint = build_problem(reversed_echelon)
    assert same.goal_slots is None
    assert sorted(joint.goal_slots.tolist()) == list(range(7))
    assert joint.goal_slots.tolist() != list(range(7))
    straight = np.zeros((1, joint.dim))
    assert same.metrics(same.decode(straight)[0])["conflicts"] > 0
    assert _min_distance_straight(same) < 1.0  # the tracks cross
    assert joint.metrics(joint.decode(straight)[0])["conflicts"] == 0
    assert _min_distance_straight(joint) >= 400.0 / np.sqrt(2.0) - 1e-6
    np.testing.assert_allclose(joint.enc.goals_m, reversed_echelon.goals_m()[joint.goal_slots])


def test_plan_and_plan_file_report_the_slots(reversed_echelon):
    plan = plan_mission(reversed_echelon, n_agents=20, n_iter=3, seed=0)
    slots = build_problem(reversed_echelon).goal_slots
    assert plan.metrics["goal_slots"] == slots.tolist()
    np.testing.assert_allclose(plan.waypoints_m[:, 0], reversed_echelon.starts_m())
    np.testing.assert_allclose(plan.waypoints_m[:, -1], reversed_echelon.goals_m()[slots])
    back = plan_from_dict(plan_to_dict(plan))
    assert back.metrics["goal_slots"] == slots.tolist()


def test_embedded_formations_keep_their_slots():
    """Every embedded scenario translates its formation: the identity is the optimum, so the
    paper plans do not change."""
    for name, _ in list_scenarios():
        p = build_problem(load_scenario(name))
        assert p.goal_slots.tolist() == list(range(p.enc.n_uav)), name


def test_a_duck_typed_scenario_keeps_its_goals():
    """Goals that are not interchangeable slots (a replan's remaining problem) are not matched."""
    assert build_problem(make_scenario()).goal_slots is None


@pytest.mark.parametrize("seed", range(5))
def test_synchronised_tracks_keep_the_capt_separation(seed):
    """Random starts and goals at least 300 m apart: after the assignment the straight tracks,
    flown in the same time, stay at least 300 / sqrt(2) m apart."""
    rng = np.random.default_rng(seed)

    def spread(n):
        pts = []
        while len(pts) < n:
            q = rng.uniform(0.0, 3000.0, 2)
            if all(np.hypot(*(q - r)) >= 300.0 for r in pts):
                pts.append(q)
        return np.array(pts)

    S, G = spread(12), spread(12) + [5000.0, 0.0]
    slots = assign_goal_slots(S, G)
    assert sorted(slots.tolist()) == list(range(12))
    t = np.linspace(0.0, 1.0, 401)
    P = S[:, None, :] + t[None, :, None] * (G[slots] - S)[:, None, :]  # (M, T, 2)
    d = np.linalg.norm(P[:, None] - P[None], axis=3)
    d[np.arange(12), np.arange(12)] = np.inf
    assert d.min() >= 300.0 / np.sqrt(2.0) - 1e-6


# ------------------------------------------------- the matching itself, against scipy's

@pytest.mark.parametrize("seed", range(40))
def test_linear_sum_assignment_equals_scipy_on_random_matrices(seed):
    """Same pairs as scipy.optimize.linear_sum_assignment: real-valued squared-distance matrices
    (the planner's input) and small-integer matrices with many ties (where only the same
    algorithm in the same order gives the same answer)."""
    scipy_lsa = pytest.importorskip("scipy.optimize").linear_sum_assignment
    from gcs_planner.model.encoding import linear_sum_assignment

    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 30))
    P, Q = rng.uniform(0, 1e4, (n, 2)), rng.uniform(0, 1e4, (n, 2))
    cases = [((P[:, None] - Q[None]) ** 2).sum(axis=2),
             rng.integers(0, 4, (n, n)).astype(float),
             np.full((n, n), 7.0),
             rng.integers(0, 2, (n, n)) * 1e6 + rng.integers(0, 3, (n, n))]
    for C in cases:
        r_ref, c_ref = scipy_lsa(C)
        r, c = linear_sum_assignment(C)
        assert r.tolist() == r_ref.tolist()
        assert c.tolist() == c_ref.tolist(), C
        assert C[r, c].sum() == C[r_ref, c_ref].sum()


def test_linear_sum_assignment_rejects_bad_matrices():
    from gcs_planner.model.encoding import linear_sum_assignment

    with pytest.raises(ValueError):
        linear_sum_assignment(np.zeros((2, 3)))
    with pytest.raises(ValueError):
        linear_sum_assignment(np.array([[0.0, np.nan], [1.0, 2.0]]))
    with pytest.raises(ValueError):
        linear_sum_assignment(np.array([[np.inf, np.inf], [1.0, 2.0]]))
    assert linear_sum_assignment(np.zeros((0, 0)))[1].tolist() == []


def test_planning_does_not_import_scipy_optimize():
    """The goal assignment of a handful of slots does not pull scipy.optimize (1-1.5 s) into
    ``gcs-planner plan``."""
    import subprocess
    import sys

    code = ("import sys\nfrom gcs_planner.scenario import load_scenario, DEFAULT_SCENARIO\n"
            "from gcs_planner.model import build_problem\nbuild_problem(load_scenario(DEFAULT_SCENARIO))\n"
            "print('scipy.optimize' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().splitlines()[-1] == "False"
