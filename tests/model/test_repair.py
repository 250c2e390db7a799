"""The planner's repair stage (issue 22, ``gcs_planner/model/repair.py``): violations from the exact
metrics with how much they miss by, the aimed search on two random layouts whose construction
keeps a crossing / a conflict, the stage inside ``plan_mission``, plans that were feasible left
exactly as they were, and a plan that stays infeasible saying where and by how much."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import gcs_planner.planner as planner
from gcs_planner.model import build_problem
from gcs_planner.model.metrics import evaluate_metrics, segment_zone_depth_m
from gcs_planner.model.repair import candidates, describe, separation_polish, severity, violations
from gcs_planner.planner import construct_detour, plan_mission
from gcs_planner.scenario import DEFAULT_SCENARIO, Scenario, load_scenario

# Zones (x_m, y_m, radius_m) of layouts 107 and 169 of `benchmarks/random_layouts.py --zones 11-13
# --radius 300-800` (the default scenario otherwise), where the default planner kept a conflict
# (two V wingmen sharing a lane 247.6 m apart near the goal) and a crossing (a 49 m wide window
# for the first segment between two zones near the start, which the 94 m grid steps over).
LAYOUTS = {
    "conflict-107": [[2699.2, 3794.9, 345.6], [4802.8, 6773.3, 412.3], [1196.1, 6989.5, 679.0],
                     [8337.3, 6964.9, 361.2], [5870.3, 6620.8, 665.0], [8790.1, 5993.6, 379.3],
                     [8715.0, 7094.9, 624.1], [2449.7, 6889.9, 383.1], [7411.0, 4792.8, 450.5],
                     [3091.8, 8617.1, 469.2], [4197.6, 5775.2, 463.3], [7454.8, 8491.6, 721.6]],
    "crossing-169": [[2608.7, 1524.1, 588.0], [6225.0, 8997.7, 770.1], [3615.6, 3069.8, 692.1],
                     [4781.8, 5639.8, 507.7], [5659.8, 7274.2, 392.5], [7928.4, 1838.5, 527.6],
                     [1507.7, 2124.4, 509.1], [6464.7, 8084.2, 319.6], [7924.8, 2855.9, 783.0],
                     [7783.6, 1640.0, 508.3], [7699.9, 8849.4, 451.1], [5227.5, 8129.1, 492.8],
                     [7655.3, 5269.9, 748.8]],
}


def _scenario(zones, name="paper-5uav-v-11nfz"):
    tree = copy.deepcopy(load_scenario(name).to_dict())
    tree["nfz"] = [{"x_m": x, "y_m": y, "radius_m": r, "height_m": 2000.0} for x, y, r in zones]
    return Scenario.from_dict(tree, "<test layout>")


@pytest.fixture(scope="module", params=sorted(LAYOUTS))
def layout(request):
    sc = _scenario(LAYOUTS[request.param])
    return request.param, sc, build_problem(sc)


def test_metrics_list_each_crossing_with_its_depth():
    nfz = np.array([[0.0, 0.0, 100.0, 500.0], [0.0, 300.0, 50.0, 500.0]])
    wp = np.array([[[-200.0, 0.0, 10.0], [200.0, 0.0, 10.0], [200.0, 250.0, 10.0]],  # through zone 0's axis
                   [[-200.0, 100.0, 10.0], [200.0, 100.0, 10.0], [200.0, 600.0, 10.0]]])  # tangent: none
    met = evaluate_metrics(wp, np.arange(3.0), nfz=nfz)
    assert met["nfz_crossing_list"] == [{"uav": 0, "segment": 0, "zone": 0, "depth_m": 100.0, "radius_m": 100.0}]
    d = segment_zone_depth_m(wp[:, :-1], wp[:, 1:], nfz)
    assert d.shape == (2, 2, 2) and d[1, 0, 0] == pytest.approx(0.0) and d[0, 1, 1] < 0


def test_violations_say_who_where_and_how_much():
    sc = _scenario([[3000.0, 3000.0, 400.0]])
    pb = build_problem(sc)
    lat, z = pb.enc.local(construct_detour(pb)[None])
    lat[0, 0, 1:-1] = 0.0  # the leader straight along its track: through the zone at (3000, 3000)
    x = pb.enc.clip(pb.enc.encode_local(lat, z))[0]
    v, met = violations(pb, x)
    crossings = [a for a in v if a.kind == "crossing"]
    assert len(crossings) == met["nfz_crossings"] >= 1 and {a.zone for a in crossings} == {0}
    assert all(a.uavs == (0,) and 0 < a.miss_m <= 400.0 for a in crossings)
    text = describe(v, pb.enc.n_nodes - 1)
    assert text.startswith("sysid 1 enters nfz[0] by ") and "of 11)" in text
    assert severity(v) > severity([])


def test_a_conflict_says_which_pair_how_close_and_how_far_inside():
    """Layout 107's construction keeps two V wingmen in one lane near the goal: the description
    names the pair by sysid, the segment, the closest approach and the metres inside the safety
    distance, and those figures match the two paths sampled densely (shared times, straight
    segments flown at constant speed)."""
    pb = build_problem(_scenario(LAYOUTS["conflict-107"]))
    x = construct_detour(pb, "index")
    v, _ = violations(pb, x)
    safety = float(pb.model.safety_distance_m)
    wp = pb.decode(x[None])[0]
    s = np.linspace(0.0, 1.0, 20_001)[:, None]
    conflicts = [a for a in v if a.kind == "conflict"]
    assert conflicts and all(a.zone == -1 and len(a.uavs) == 2 for a in conflicts)
    for a in conflicts:
        i, j, k = a.uavs[0], a.uavs[1], a.segment
        pi = wp[i, k] + s * (wp[i, k + 1] - wp[i, k])
        pj = wp[j, k] + s * (wp[j, k + 1] - wp[j, k])
        closest = float(np.min(np.linalg.norm(pi - pj, axis=1)))
        assert a.distance_m == pytest.approx(closest, abs=0.05) and closest < safety
        assert a.miss_m == pytest.approx(safety - closest, abs=0.05) and a.miss_m > 0
    text = describe(v, pb.enc.n_nodes - 1, limit=len(v))
    for a in conflicts:
        assert (f"sysid {a.uavs[0] + 1} and {a.uavs[1] + 1} pass {a.distance_m:.1f} m apart, "
                f"{a.miss_m:.1f} m inside the safety distance (segment {a.segment + 1} of 11)") in text
    assert "sysid 3 and 5 pass 247.7 m apart, 2.3 m inside the safety distance (segment 11 of 11)" in text
    assert describe(v, 11, limit=1).endswith(f"; and {len(v) - 1} more")


def test_aimed_search_clears_what_the_construction_could_not(layout):
    name, sc, pb = layout
    for order in ("index", "sweep"):
        x = construct_detour(pb, order)  # deterministic: no random numbers in the construction
        before, _ = violations(pb, x)
        assert before, f"{name}: the construction row is clean, the test proves nothing"
        f = float(pb.fun(x[None])[0])
        x2, f2, rows, after = separation_polish(pb, x, f, max_rows=planner.REPAIR_SEARCH_ROWS)
        assert after == [] and violations(pb, x2)[0] == []
        assert 0 < rows <= planner.REPAIR_SEARCH_ROWS and f2 < f
        assert np.all(x2 >= pb.bounds[:, 0]) and np.all(x2 <= pb.bounds[:, 1])


def test_candidates_move_only_the_violating_uav_near_its_segment(layout):
    _, sc, pb = layout
    x = construct_detour(pb)
    v, _ = violations(pb, x)
    target = v[0]
    C = candidates(pb, x, [target])
    assert C.shape[0] > 100
    assert np.all(C >= pb.bounds[:, 0]) and np.all(C <= pb.bounds[:, 1])
    wp0 = pb.decode(x[None])[0]
    changed = np.any(np.abs(pb.decode(C) - wp0[None]) > 1e-6, axis=3)  # (k, M, N)
    others = [m for m in range(pb.enc.n_uav) if m not in target.uavs]
    assert not changed[:, others].any()
    near = np.zeros(pb.enc.n_nodes, dtype=bool)
    near[max(1, target.segment - 1): target.segment + 3] = True
    assert not changed[:, :, ~near].any()


def test_plan_mission_repairs_a_plan_left_infeasible(monkeypatch):
    sc = _scenario(LAYOUTS["crossing-169"])
    pb = build_problem(sc)
    bad = construct_detour(pb)
    real = planner._polish
    calls = []

    def polish_that_keeps_the_construction(problem, x, fx, rng):  # the first (main) polish only
        calls.append(1)
        if len(calls) == 1:
            return bad.copy(), float(problem.fun(bad[None])[0]), 7
        return real(problem, x, fx, rng)

    monkeypatch.setattr(planner, "_polish", polish_that_keeps_the_construction)
    plan = plan_mission(sc, n_agents=20, n_iter=4, seed=0, problem=pb)
    rec = plan.metrics["repair"]
    assert plan.success and plan.metrics["feasible"] and "feasible" in plan.message
    assert rec["needed"] and rec["feasible_after"] and "enters nfz[6]" in rec["before"]
    assert 0 < rec["rows"] <= rec["budget_rows"] == planner.repair_budget_rows(20, 4)
    assert plan.nfev == 20 * 4 + 7 + rec["rows"]
    assert plan.algorithm_params["stages"]["repair"] == rec


@pytest.mark.parametrize("name", ["paper-3uav-v-7nfz", "paper-5uav-v-11nfz"])
def test_feasible_plans_are_exactly_what_they_were(name, monkeypatch):
    """The paper reproduction (docs/results.md) must not move: a plan that is feasible before the
    repair stage comes out bit for bit the same, with only metrics["repair"] added."""
    sc = load_scenario(name)
    pb = build_problem(sc)
    with_stage = plan_mission(sc, seed=0, problem=pb)
    monkeypatch.setattr(planner, "_repair_stage", lambda plan, *a, **k: plan)
    without = plan_mission(sc, seed=0, problem=pb)
    assert without.success and "repair" not in without.metrics
    assert with_stage.metrics["repair"] == {"needed": False, "rows": 0, "restarts": 0, "wall_s": 0.0,
                                            "budget_rows": planner.repair_budget_rows(245, 60)}
    np.testing.assert_array_equal(with_stage.waypoints_m, without.waypoints_m)
    assert (with_stage.fitness, with_stage.nfev, with_stage.message) == (without.fitness, without.nfev,
                                                                         without.message)
    np.testing.assert_array_equal(with_stage.convergence_best, without.convergence_best)
    assert {k: v for k, v in with_stage.metrics.items() if k != "repair"} == without.metrics


def test_a_plan_that_stays_infeasible_says_where_and_by_how_much():
    tree = copy.deepcopy(load_scenario("paper-3uav-v-7nfz").to_dict())
    s, g = np.array(tree["start_m"][:2]), np.array(tree["goal_m"][:2])
    c = s + (g - s) / np.linalg.norm(g - s) * 2950.0  # 2500 m radius, its wall 450 m ahead
    tree["nfz"] = [{"x_m": float(c[0]), "y_m": float(c[1]), "radius_m": 2500.0, "height_m": 2000.0}]
    sc = Scenario.from_dict(tree, "<blocked>")
    plan = plan_mission(sc, n_agents=20, n_iter=4, seed=0)
    rec = plan.metrics["repair"]
    assert not plan.success and rec["needed"] and not rec["feasible_after"] and rec["restarts"] == 1
    assert rec["rows"] <= rec["budget_rows"]
    assert "enters nfz[0] by " in plan.message and " m (segment " in plan.message
    assert plan.message.split(": ", 1)[1].startswith(f"{plan.metrics['nfz_crossings']} no-fly-zone")
