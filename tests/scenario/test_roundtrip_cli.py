"""to_dict / from_dict round trip, the TOML writer, and the `gcs-planner scenarios` command."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
from typer.testing import CliRunner

from gcs_planner.cli.app import app
from gcs_planner.scenario.formation import FormationKind
from gcs_planner.plan import GeoOrigin
from gcs_planner.scenario import (
    Bounds,
    CostWeights,
    Formation,
    NoFlyZone,
    Scenario,
    VehicleLimits,
    list_scenarios,
    load_scenario,
    to_toml,
)
from gcs_planner.scenario.terrain import AnalyticTerrain, GridTerrain


def _made_in_python(terrain):
    return Scenario(
        name="py",
        description="built in Python",
        bounds=Bounds(x_min_m=-100.0, x_max_m=300.0, y_min_m=-100.0, y_max_m=100.0),
        terrain=terrain,
        nfz=(NoFlyZone(x_m=100.0, y_m=0.0, radius_m=20.0, height_m=60.0),),
        formation=Formation(kind=FormationKind.DIAMOND, n_uav=4, spacing_m=10.0, heading_deg=80.0),
        start_m=(0.0, 0.0, 20.0),
        goal_m=(200.0, 0.0, 25.0),
        limits=VehicleLimits(speed_min_mps=2.0, speed_max_mps=12.0, yaw_max_deg=60.0, pitch_max_deg=30.0,
                             alt_max_m=60.0, clearance_m=10.0, safety_distance_m=5.0),
        n_waypoints=6,
        weights=CostWeights(coord_penalty=55.0),
        origin=GeoOrigin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0),
        cell_size_m=2.0,
    )


@pytest.mark.parametrize("terrain", [
    AnalyticTerrain(base_m=1.0, hills=((50.0, 50.0, 5.0, 20.0, 30.0),)),
    GridTerrain(heights_m=np.array([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]]), x0_m=-100.0, y0_m=-100.0, cell_m=150.0),
])
def test_to_dict_from_dict_round_trip_through_json_and_toml(terrain, tmp_path):
    s = _made_in_python(terrain)
    d = s.to_dict()
    assert Scenario.from_dict(d) == s
    again = Scenario.from_dict(json.loads(json.dumps(d)), "<json>")  # the result JSON embeds it
    assert again == s and again.source == "<json>"
    assert tomllib.loads(to_toml(d)) == d
    p = tmp_path / "py.toml"
    p.write_text(to_toml(d))
    assert load_scenario(p) == s


def test_inequality_is_detected():
    import dataclasses

    s = load_scenario("copter-3uav-v")
    assert s != dataclasses.replace(s, n_waypoints=s.n_waypoints + 1)
    g1 = GridTerrain(heights_m=np.zeros((2, 2)), cell_m=1.0)
    g2 = GridTerrain(heights_m=np.ones((2, 2)), cell_m=1.0)
    assert g1 != g2 and g1 == GridTerrain(heights_m=np.zeros((2, 2)), cell_m=1.0)


def test_nfz_array_and_plan_nfz():
    s = load_scenario("paper-5uav-v-19nfz")
    a = s.nfz_array()
    assert a.shape == (19, 4)
    assert tuple(a[3]) == (s.nfz[3].x_m, s.nfz[3].y_m, s.nfz[3].radius_m, s.nfz[3].height_m)
    assert s.plan_nfz()[3].radius_m == s.nfz[3].radius_m


runner = CliRunner()


def test_cli_lists_every_embedded_scenario():
    res = runner.invoke(app, ["scenarios"])
    assert res.exit_code == 0, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == len(list_scenarios())
    for (name, desc), line in zip(list_scenarios(), lines):
        assert line.startswith(name) and desc in line
    assert "(default)" in next(line for line in lines if line.startswith("paper-5uav-v-11nfz "))


def test_cli_show_prints_the_toml():
    res = runner.invoke(app, ["scenarios", "--show", "copter-3uav-v"])
    assert res.exit_code == 0
    tree = tomllib.loads(res.output)
    assert tree["name"] == "copter-3uav-v" and tree["formation"]["n_uav"] == 3


def test_cli_show_unknown_name_exits_3_with_one_line():
    res = runner.invoke(app, ["scenarios", "--show", "no-such-scenario"])
    assert res.exit_code == 3
    out = res.output.strip()  # CliRunner mixes stderr in by default
    assert len(out.splitlines()) == 1 and out.startswith("error: ") and "no-such-scenario" in out
    assert "paper-5uav-v-11nfz" in out and "Traceback" not in out


def test_cli_check_validates_a_broken_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('name = "bad"\n')
    res = runner.invoke(app, ["scenarios", "--show", str(p), "--check"])
    assert res.exit_code == 3 and "missing required key" in res.output
