"""From zone files to a flight around concave polygon zones, the CLI as a user runs it, against
sitl_mock over 127.0.0.1 (real MAVLink packets):

``gcs-planner scenario --zones airfield_zones.geojson ... --formation v:5 -o site.toml``, ``plan
site.toml`` (0 crossings by the exact polygon test), ``export`` (polygon fences in the .plan and
WPL files), then ``start --upload`` on five mock PX4 vehicles standing on the start slots (verified
upload of the fences, the missions flown in AUTO on the tests' 3x clock, ``--clock-rate``): no
vehicle breaks its fence and no sampled position is inside a prism.  ``fly`` (the live DWA loop) flies a short leg of the site
the same way (``slow``: a 30 s real-time flight; the sitl tests fly it on ArduCopter and PX4).  Ports 29300-29349 (this file's range).
"""

from __future__ import annotations

import json
import os

os.environ.setdefault("MAVLINK20", "1")

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from gcs_planner.cli.app import app  # noqa: E402
from gcs_planner.model.polygons import area_set, segment_crosses, segment_exits_area  # noqa: E402
from gcs_planner.plan import Plan  # noqa: E402
from gcs_planner.plan_file import read_plan  # noqa: E402
from gcs_planner.scenario import load_scenario  # noqa: E402
from mission_io.fence_zones import polygon_crossings  # noqa: E402
from sitl_mock.fleet import MockFleet  # noqa: E402
from sitl_mock.placement import placement_from_file  # noqa: E402

ZONES = Path(__file__).resolve().parents[1] / "scenario" / "data" / "airfield_zones.geojson"
START, GOAL = "47.397742,8.545594", "47.4000804,8.5490381"  # the embedded site's
runner = CliRunner()


def _ok(args):
    r = runner.invoke(app, [str(a) for a in args])
    assert r.exit_code == 0, r.output
    return r.output


def _inside_any_prism(plan: Plan, pts: np.ndarray) -> bool:
    from gcs_planner.model.polygons import points_inside, polygon_set

    return bool(points_inside(pts, polygon_set(plan.polygons)).any())


def test_zone_files_to_a_verified_fence_and_a_flight_that_keeps_out(tmp_path):
    site = tmp_path / "site.toml"
    out = _ok(["scenario", "--zones", ZONES, "--start", START, "--goal", GOAL, "--formation", "v:5", "--alt", 25,
               "--ground-amsl", 488, "--speed-min", 6, "--speed-max", 10, "--waypoints", 9, "--safety", 8, "-o", site])
    assert "zone 'hangar row': polygon 8 vertices" in out and "area 'operating area'" in out
    sc = load_scenario(site)
    assert sc.n_uav == 5 and len(sc.polygons) == 5 and len(sc.area_m) == 6

    res = tmp_path / "out"
    out = _ok(["plan", site, "--seed", 2, "--out", res, "--no-plots"])
    plan = read_plan(res / "result.json")
    assert plan.success and plan.metrics["nfz_crossings"] == 0, out
    a, b = plan.waypoints_m[:, :-1].reshape(-1, 3), plan.waypoints_m[:, 1:].reshape(-1, 3)
    for z in plan.polygons:  # the exact polygon test, leg by leg, not circles
        assert not segment_crosses(z, a, b).any(), z.name
    assert not segment_exits_area(a, b, area_set(plan.area_m)).any()
    # the straight lines would have gone into the U: the plan went around it
    straight = Plan(scenario_name="s", origin=plan.origin, waypoints_m=plan.waypoints_m[:, [0, -1]],
                    times_s=np.array([0.0, 1.0]), polygons=plan.polygons, area_m=plan.area_m)
    assert any(plan.polygons[x.polygon].name == "hangar row" and x.how == "through" for x in polygon_crossings(straight))

    missions = tmp_path / "missions"
    out = _ok(["export", res / "result.json", "--dir", missions, "--over-zone", "exclude"])
    tree = json.loads((missions / "uav1.plan").read_text())
    polys = tree["geoFence"]["polygons"]
    assert polys[0]["inclusion"] is True and len(polys[0]["polygon"]) == 6  # the operating area
    assert sum(not p["inclusion"] for p in polys) >= 3  # hangar row, stadium, prison (at least)
    fence_rows = (missions / "uav1.fence.waypoints").read_text().splitlines()[1:]
    assert {r.split("\t")[3] for r in fence_rows} == {"5001", "5002"}

    pl = placement_from_file(missions)
    from tests.live.helpers import FAST, Sampler

    with MockFleet(n_vehicles=pl.n_vehicles, flavour="px4", base_port=29300, gcs_port=29310, homes=list(pl.homes),
                   sysid_base=pl.sysid_base, arm_delay_s=0.5, clock=FAST) as fleet:
        with Sampler(fleet, plan, period_s=0.05) as smp:
            r = runner.invoke(app, ["start", str(missions), "--connect", fleet.gcs_url(), "--upload", "--keep-time",
                                    "--quiet", "--timeout", "120", "--clock-rate", str(FAST.rate)])
        held = {v.sysid: v.mission(1) for v in fleet.vehicles}
        breaches = [v.fence_breach_count for v in fleet.vehicles]
    assert r.exit_code == 0, r.output
    assert "fence breaches 0" in r.output and "fence breaches 1" not in r.output, r.output
    from mission_io.fleet import read_fleet

    for v in read_fleet(missions).vehicles:  # each vehicle holds its exported fence (verified by upload)
        assert len(held[v.sysid]) == v.n_fence_items > 20
    assert breaches == [0] * 5, breaches
    pts = np.concatenate(smp.s.enu)
    assert len(pts) > 100 and not _inside_any_prism(plan, pts)


@pytest.mark.slow  # a 30 s real-time flight (on the 3x clock the mock PX4s left offboard at load 12)
def test_fly_keeps_out_of_the_polygon_zones_on_the_mock(tmp_path):
    """``fly`` (the live DWA loop, offboard velocity setpoints) on a short leg of the site: into the
    U's cup and over the car park, three mock PX4 vehicles on the start slots; the tracks measured
    at the mock never enter a prism."""
    site = tmp_path / "leg.toml"
    _ok(["scenario", "--zones", ZONES, "--start", "47.3978692,8.5457813", "--goal", "47.3992683,8.5478420",
         "--formation", "v:3", "--alt", 25, "--ground-amsl", 488, "--speed-min", 6, "--speed-max", 10,
         "--waypoints", 7, "--safety", 8, "-o", site])
    res = tmp_path / "out"
    _ok(["plan", site, "--seed", 1, "--out", res, "--no-plots"])
    plan = read_plan(res / "result.json")
    assert plan.success and plan.metrics["nfz_crossings"] == 0
    straight = Plan(scenario_name="s", origin=plan.origin, waypoints_m=plan.waypoints_m[:, [0, -1]],
                    times_s=np.array([0.0, 1.0]), polygons=plan.polygons, area_m=plan.area_m)
    assert any(plan.polygons[x.polygon].name == "hangar row" and x.how == "through" for x in polygon_crossings(straight))
    from tests.live.helpers import Sampler, ensure_avoidance_param, homes_for

    with MockFleet(n_vehicles=3, flavour="px4", base_port=29320, homes=homes_for(plan), arm_delay_s=0.5) as fleet:
        ensure_avoidance_param(fleet, "px4", 0.0)
        with Sampler(fleet, plan, period_s=0.05) as smp:
            r = runner.invoke(app, ["fly", str(res / "result.json"), *sum((["--connect", fleet.url(s)] for s in (1, 2, 3)),
                                                                            []),
                                    "--backend", "pymavlink", "--on-arrival", "hold", "--quiet", "--connect-timeout",
                                    "20"])
    assert r.exit_code == 0, r.output
    assert r.output.count("goal reached") == 3, r.output
    pts = np.concatenate(smp.s.enu)
    assert len(pts) > 100 and not _inside_any_prism(plan, pts)
