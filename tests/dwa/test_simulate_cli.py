"""`gcs-planner simulate` on a synthetic result.json: files, metrics, one-line errors."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from gcs_planner.cli.app import app
from gcs_planner.plan_file import write_plan

from dwa_synth import v_plan

TRAFFIC = """
[[obstacle]]
icao = 0xABC001
radius_m = 2.0
start_m = [80.0, -80.0, 20.0]
velocity_mps = [0.0, 8.0, 0.0]
"""


def test_simulate_traffic_file_writes_json_and_png(tmp_path):
    res = write_plan(v_plan(length_m=120.0), tmp_path / "result.json")
    tr = tmp_path / "moving.toml"
    tr.write_text(TRAFFIC)
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["simulate", str(res), "--traffic", str(tr), "--out", str(out), "--strict"])
    assert r.exit_code == 0, r.output
    doc = json.loads((out / "sim.json").read_text())
    assert doc["format"] == "gcs-planner/sim" and doc["traffic"] == str(tr)
    m = doc["metrics"]
    assert m["collisions_obstacle"] == 0 and m["collisions_vehicle"] == 0 and m["n_arrived"] == 3
    assert len(doc["tracks"]["vehicles_m"]) == 3 and doc["tracks"]["obstacle_ids"] == [0xABC001]
    png = (out / "sim.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert "collisions" in r.output and "arrival delay" in r.output


def test_simulate_encounters_summary(tmp_path):
    res = write_plan(v_plan(length_m=100.0), tmp_path / "result.json")
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["simulate", str(res), "--encounters", "2", "--seed", "3", "--out", str(out),
                                 "--no-plot"])
    assert r.exit_code == 0, r.output
    doc = json.loads((out / "sim.json").read_text())
    assert doc["summary"]["n_runs"] == 2 and len(doc["runs"]) == 2
    assert doc["summary"]["runs_with_collision"] == 0
    assert not (out / "sim.png").exists()
    # --together: the same obstacles in one run (one picture, one metrics block)
    r2 = CliRunner().invoke(app, ["simulate", str(res), "--encounters", "2", "--seed", "3", "--together",
                                  "--out", str(out)])
    assert r2.exit_code == 0, r2.output
    doc2 = json.loads((out / "sim.json").read_text())
    assert doc2["metrics"]["n_obstacles"] == 2 and doc2["metrics"]["collisions_obstacle"] == 0
    assert (out / "sim.png").exists()


def test_simulate_errors_are_one_line(tmp_path):
    res = write_plan(v_plan(length_m=100.0), tmp_path / "result.json")
    bad = tmp_path / "bad.toml"
    bad.write_text("[[obstacle]]\nicao = 1\nradius_m = 1.0\nstart_m = [0, 0, 0]\n")
    r = CliRunner().invoke(app, ["simulate", str(res), "--traffic", str(bad), "--out", str(tmp_path / "o")])
    assert r.exit_code == 3
    assert "obstacle[0].velocity_mps" in r.output and "Traceback" not in r.output
    r2 = CliRunner().invoke(app, ["simulate", str(tmp_path / "missing.json")])
    assert r2.exit_code == 4 and "no such file" in r2.output
    r3 = CliRunner().invoke(app, ["simulate", str(res), "--together"])
    assert r3.exit_code == 3 and "--together" in r3.output
