"""``gcs-planner plan`` through typer's CliRunner (in process)."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from gcs_planner.cli.app import app
from gcs_planner.plan_file import read_plan


def test_plan_writes_the_four_files_and_result_reads_back(tmp_path):
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["plan", "--iters", "5", "--pop", "20", "--seed", "3", "--out", str(out)])
    assert res.exit_code == 0, res.output
    for name in ("result.json", "paths3d.png", "top.png", "convergence.png"):
        f = out / name
        assert f.is_file() and f.stat().st_size > 0, name
    assert (out / "top.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    plan = read_plan(out / "result.json")
    assert plan.scenario_name == "paper-5uav-v-11nfz"
    assert plan.n_agents == 20 and plan.n_iter == 5 and plan.seed == 3
    assert plan.waypoints_m.shape == (5, 12, 3)
    assert plan.metrics["nfz_crossings"] == 0 and plan.metrics["conflicts"] == 0
    tree = json.loads((out / "result.json").read_text())
    assert tree["plan"]["scenario"]["name"] == "paper-5uav-v-11nfz"
    assert "fitness" in res.output and "crossings 0" in res.output and "result.json" in res.output
    # a feasible staged plan: the repair stage did not run, and the line says what it could spend
    from gcs_planner.planner import repair_budget_rows

    assert plan.metrics["repair"]["needed"] is False and plan.nfev == 20 * 5 + 491
    repair = [ln for ln in res.output.splitlines() if ln.startswith("repair ")]
    assert repair == [f"repair     not needed (budget {repair_budget_rows(20, 5)} evaluations)"]


def test_plan_no_plots_no_polish_named_scenario(tmp_path):
    out = tmp_path / "o"
    res = CliRunner().invoke(app, ["plan", "paper-3uav-v-11nfz", "--algorithm", "gwo", "--iters", "3", "--pop", "10",
                                   "--no-polish", "--no-plots", "--seed", "1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.iterdir()) == ["result.json"]
    plan = read_plan(out / "result.json")
    assert plan.algorithm == "gwo" and plan.nfev == 30 and plan.n_vehicles == 3
    assert plan.algorithm_params["stages"]["polish"] is False
    assert np.isfinite(plan.fitness)
    assert "repair" not in plan.metrics and not any(ln.startswith("repair ") for ln in res.output.splitlines())


def test_bad_scenario_path_exits_3_with_one_line(tmp_path):
    res = CliRunner().invoke(app, ["plan", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")])
    assert res.exit_code == 3
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "missing.toml" in lines[0]
    assert "Traceback" not in res.output


def test_unknown_algorithm_exits_3(tmp_path):
    res = CliRunner().invoke(app, ["plan", "--algorithm", "sa", "--out", str(tmp_path / "o")])
    assert res.exit_code == 3 and "unknown algorithm" in res.output


def test_export_writes_fleet(tmp_path):
    res = CliRunner().invoke(app, ["plan", "copter-3uav-v", "--iters", "3", "--pop", "10", "--no-plots", "--seed", "2",
                                   "--out", str(tmp_path / "o"), "--export", str(tmp_path / "m")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "m" / "fleet.json").is_file()
    assert any(p.suffix == ".plan" for p in (tmp_path / "m").iterdir())


def test_without_seed_a_fresh_seed_is_recorded_and_reproduces(tmp_path):
    from gcs_planner.plan_file import read_plan

    a, b = tmp_path / "a", tmp_path / "b"
    res = CliRunner().invoke(app, ["plan", "copter-3uav-v", "--iters", "3", "--pop", "10", "--no-plots", "--out", str(a)])
    assert res.exit_code == 0, res.output
    first = read_plan(a / "result.json")
    assert isinstance(first.seed, int)
    res = CliRunner().invoke(app, ["plan", "copter-3uav-v", "--iters", "3", "--pop", "10", "--no-plots",
                                   "--seed", str(first.seed), "--out", str(b)])
    assert res.exit_code == 0, res.output
    again = read_plan(b / "result.json")
    np.testing.assert_array_equal(again.waypoints_m, first.waypoints_m)


def test_an_infeasible_plan_says_where_and_what_the_repair_spent(tmp_path):
    """A zone 2.5 km wide 450 m ahead of the formation: no path misses it.  The one-line result
    names the zone and the depth; the repair line says what the stage spent (docs/model.md)."""
    import copy

    from gcs_planner.scenario import load_scenario, to_toml

    tree = copy.deepcopy(load_scenario("paper-3uav-v-7nfz").to_dict())
    s, g = np.array(tree["start_m"][:2]), np.array(tree["goal_m"][:2])
    c = s + (g - s) / np.linalg.norm(g - s) * 2950.0
    tree["nfz"] = [{"x_m": float(c[0]), "y_m": float(c[1]), "radius_m": 2500.0, "height_m": 2000.0}]
    path = tmp_path / "blocked.toml"
    path.write_text(to_toml(tree))
    out = tmp_path / "o"
    res = CliRunner().invoke(app, ["plan", str(path), "--iters", "4", "--pop", "20", "--seed", "0",
                                   "--no-plots", "--out", str(out)])
    assert res.exit_code == 0, res.output
    result = [ln for ln in res.output.splitlines() if ln.startswith("result ")]
    assert len(result) == 1 and "NOT FEASIBLE" in result[0] and "enters nfz[0] by " in result[0]
    repair = [ln for ln in res.output.splitlines() if ln.startswith("repair ")]
    assert len(repair) == 1 and "1 restart(s)" in repair[0] and "-> still: sysid" in repair[0]
    rec = read_plan(out / "result.json").metrics["repair"]
    assert rec["needed"] and not rec["feasible_after"] and 0 < rec["rows"] <= rec["budget_rows"]
    assert f"+{rec['rows']} evaluations of at most {rec['budget_rows']}" in repair[0]


def test_the_repair_line_of_a_repaired_plan():
    from gcs_planner.cli.plan_cmd import _repair_line

    rec = {"needed": True, "feasible_after": True, "rows": 666, "restarts": 0, "wall_s": 0.2199,
           "budget_rows": 15841, "before": "sysid 3 and 5 pass 247.6 m apart, 2.4 m inside the safety "
           "distance (segment 11 of 11)", "after": ""}
    assert _repair_line(rec) == ("repair     +666 evaluations of at most 15841, 0 restart(s), 0.22 s: sysid 3 and 5 "
                                 "pass 247.6 m apart, 2.4 m inside the safety distance (segment 11 of 11) -> feasible")
    assert _repair_line(None) == "" and _repair_line({}) == ""
