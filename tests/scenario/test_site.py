"""The embedded polygon site (``site-airfield-3uav-v``, made up, not a real place): what it is made
of, that ``gcs-planner scenario`` writes it from ``data/airfield_zones.geojson`` byte for byte, and
that its start slots are the SITL rigs' homes (copter-3uav-v's start slots)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from gcs_planner.geo import enu_to_geodetic, geodetic_to_enu
from gcs_planner.plan import Plan, points_in_ring, ring_area_m2
from gcs_planner.scenario import load_scenario
from gcs_planner.scenario.embedded import embedded_dir
from mission_io.fence_zones import polygon_crossings

DATA = Path(__file__).parent / "data"
NAME = "site-airfield-3uav-v"


def test_the_scenario_command_writes_the_embedded_site(tmp_path):
    out = tmp_path / f"{NAME}.toml"
    venv_bin = Path(__import__("sys").executable).parent
    env = {"PATH": f"{venv_bin}:/usr/bin:/bin", "MAVLINK20": "1"}
    proc = subprocess.run(["bash", "regen.sh", str(out)], cwd=DATA, capture_output=True, text=True, env=env,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    want = (embedded_dir() / f"{NAME}.toml").read_text()
    assert out.read_text() == want


def _concave(ring) -> bool:
    p = np.asarray(ring)
    a, b, c = p, np.roll(p, -1, axis=0), np.roll(p, -2, axis=0)
    turn = (b[:, 0] - a[:, 0]) * (c[:, 1] - b[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - b[:, 0])
    return bool((turn < 0).any())  # a right turn on a counter-clockwise ring


def test_the_site_holds_concave_zones_a_hole_a_floor_a_low_ceiling_and_an_area():
    s = load_scenario(NAME)
    z = {p.name: p for p in s.polygons}
    assert set(z) == {"hangar row", "stadium", "prison", "approach funnel", "car park"} and not s.nfz
    assert _concave(z["hangar row"].outer_m) and _concave(z["prison"].outer_m)  # a U and an L
    assert len(z["stadium"].holes_m) == 1
    assert z["approach funnel"].floor_m == pytest.approx(60.0) and z["car park"].ceiling_m == pytest.approx(12.0)
    assert len(s.area_m) == 6 and ring_area_m2(s.area_m) > 0
    for p in s.polygons:  # every zone inside the operating area
        assert points_in_ring(np.asarray(p.outer_m), s.area_m).all()


def test_its_start_slots_are_the_sitl_homes():
    """The rigs put their vehicles on copter-3uav-v's start slots (tests/sitl): so does the site."""
    site, copter = load_scenario(NAME), load_scenario("copter-3uav-v")
    a = enu_to_geodetic(site.starts_m(), site.origin)[:, :2]
    b = enu_to_geodetic(copter.starts_m(), copter.origin)[:, :2]
    back = geodetic_to_enu(np.c_[a, np.full(len(a), copter.origin.alt_m)], copter.origin)
    np.testing.assert_allclose(back[:, :2], copter.starts_m()[:, :2], atol=0.05)
    np.testing.assert_allclose(a, b, atol=1e-6)


def test_the_straight_lines_cross_the_u_and_pass_under_and_over_the_others():
    """The direct start -> goal legs go into the U's cup (exact polygon test): a plan must go around."""
    s = load_scenario(NAME)
    st, go = s.starts_m(), s.goals_m()
    wp = np.stack([st, go], axis=1)
    plan = Plan(scenario_name=NAME, origin=s.origin, waypoints_m=wp, times_s=np.array([0.0, 40.0]),
                polygons=s.plan_polygons(), area_m=s.area_m)
    hows = {(plan.polygons[x.polygon].name, x.how) for x in polygon_crossings(plan)}
    assert ("hangar row", "through") in hows
    assert ("approach funnel", "under") in hows  # 25 m legs under its 60 m floor
    assert ("car park", "over") in hows  # over its 12 m ceiling
    assert not any(name in ("stadium", "prison") for name, _ in hows)
