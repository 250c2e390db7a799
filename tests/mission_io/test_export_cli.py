"""CLI: `export` from a result.json written by write_plan, `show` tables and drawing, one-line errors."""

import json

import pytest
from typer.testing import CliRunner

from gcs_planner.cli.app import app
from gcs_planner.plan_file import write_plan
from mission_io.fleet import load_fleet_missions, read_fleet
from mio_plans import make_plan

runner = CliRunner()


@pytest.fixture
def result_json(tmp_path):
    return write_plan(make_plan(), tmp_path / "out" / "result.json")


def test_export_writes_files_and_manifest(tmp_path, result_json):
    out = tmp_path / "missions"
    r = runner.invoke(app, ["export", str(result_json), "--format", "plan,waypoints", "--dir", str(out)])
    assert r.exit_code == 0, r.output
    names = sorted(p.name for p in out.iterdir())
    assert names == ["fleet.json", "uav1.fence.waypoints", "uav1.plan", "uav1.waypoints",
                     "uav2.fence.waypoints", "uav2.plan", "uav2.waypoints"]
    m = read_fleet(out / "fleet.json")
    assert [v.sysid for v in m.vehicles] == [1, 2] and all(v.takeoff_offset_s == 0.0 for v in m.vehicles)
    assert m.source["algorithm"] == "ni-gwo" and m.source["seed"] == 7 and m.source["fitness"] == 12.5
    assert m.source["metrics"] == {"crossings": 0} and m.source["path"] == "../out/result.json"  # from fleet.json's folder
    legs = m.vehicles[0].legs
    assert [(l.start_s, l.end_s) for l in legs] == [(0.0, 10.0), (10.0, 20.0), (20.0, 30.0), (30.0, 45.0)]
    assert m.arrival_time_s == 45.0 and m.options["flavour"] == "px4"
    # every leg's target waypoint seq points at a NAV_WAYPOINT
    _, missions = load_fleet_missions(out)
    assert all(missions[0].items[l.waypoint_seq].command == 16 for l in legs)
    assert "uav1 sysid 1" in r.output


def test_export_only_plan_format_and_ardupilot(tmp_path, result_json):
    out = tmp_path / "m"
    r = runner.invoke(app, ["export", str(result_json), "-f", "plan", "-d", str(out), "--flavour", "ardupilot"])
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.iterdir()) == ["fleet.json", "uav1.plan", "uav2.plan"]
    assert json.loads((out / "uav1.plan").read_text())["mission"]["firmwareType"] == 3


def test_over_zone_conflict_exits_3_with_one_line_and_writes_nothing(tmp_path):
    res = write_plan(make_plan(nfz_over=True), tmp_path / "r.json")
    out = tmp_path / "m"
    r = runner.invoke(app, ["export", str(res), "-d", str(out)])
    assert r.exit_code == 3 and not out.exists()
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "uav1" in lines[0] and "no-fly zone 0" in lines[0] and "--over-zone" in lines[0]
    r = runner.invoke(app, ["export", str(res), "-d", str(out), "--over-zone", "exclude"])
    assert r.exit_code == 0 and "warning: uav1 passes over no-fly zone 0" in r.stderr
    assert not (out / "uav1.fence.waypoints").exists()
    assert read_fleet(out).vehicles[0].excluded_zones == (0,)


def test_show_prints_a_table_and_draws(tmp_path, result_json):
    out = tmp_path / "m"
    assert runner.invoke(app, ["export", str(result_json), "-d", str(out)]).exit_code == 0
    r = runner.invoke(app, ["show", str(out / "uav1.plan"), "--draw", str(tmp_path / "top.png")])
    assert r.exit_code == 0, r.output
    assert "TAKEOFF (22)" in r.output and "DO_CHANGE_SPEED (178)" in r.output and "LAND (21)" in r.output
    assert "FENCE_CIRCLE_EXCL (5004)" in r.output and "47.3977420" in r.output
    assert (tmp_path / "top.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = runner.invoke(app, ["show", str(out / "uav2.waypoints")])
    assert r.exit_code == 0 and "row 0 = home" in r.output and "488.000" in r.output
    assert runner.invoke(app, ["show", str(out)]).exit_code == 0


@pytest.mark.parametrize("name, text, where", [
    ("bad.waypoints", "QGC WPL 110\n0\t1\t0\t16\n", "bad.waypoints:2: wrong field count"),
    ("bad.plan", '{"fileType": "Plan", "version": 1}', "bad.plan: mission: missing key"),
])
def test_show_bad_file_exits_4_with_one_line(tmp_path, name, text, where):
    p = tmp_path / name
    p.write_text(text)
    r = runner.invoke(app, ["show", str(p)])
    assert r.exit_code == 4
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and where in lines[0]


def test_export_bad_option_exits_3(tmp_path, result_json):
    r = runner.invoke(app, ["export", str(result_json), "-d", str(tmp_path / "m"), "--end-action", "crash"])
    assert r.exit_code == 3 and "end_action" in r.stderr
