"""Every embedded scenario loads, validates, and is flyable in sync."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from gcs_planner.scenario.formation import min_pairwise_distance_m
from gcs_planner.scenario import DEFAULT_SCENARIO, Scenario, list_scenarios, load_scenario

EXPECTED = {
    "paper-3uav-v-11nfz": (3, 11),
    "paper-5uav-v-11nfz": (5, 11),
    "paper-7uav-v-11nfz": (7, 11),
    "paper-5uav-v-15nfz": (5, 15),
    "paper-5uav-v-19nfz": (5, 19),
    "paper-7uav-echelon-11nfz": (7, 11),
    "paper-7uav-diamond-11nfz": (7, 11),
    "paper-3uav-v-7nfz": (3, 7),
    "paper-5uav-v-7nfz": (5, 7),
    "copter-3uav-v": (3, 3),
    "fleet-20uav-v-8nfz": (20, 8),
    "fleet-50uav-v-8nfz": (50, 8),
    "fleet-100uav-v-10nfz": (100, 10),
}
# polygon sites (geographic form; tests/scenario/test_site.py): (M, cylinders)
POLYGON_SITES = {"site-airfield-3uav-v": (3, 0)}


def test_registry_lists_exactly_the_contract_names():
    names = [n for n, _ in list_scenarios()]
    assert sorted(names) == sorted(EXPECTED | POLYGON_SITES)
    assert DEFAULT_SCENARIO in names
    assert all(desc for _, desc in list_scenarios())


@pytest.mark.parametrize("name", sorted(EXPECTED | POLYGON_SITES))
def test_embedded_scenario_is_valid(name):
    s = load_scenario(name)
    assert isinstance(s, Scenario) and s.name == name and s.source == f"<embedded:{name}>"
    assert (s.n_uav, len(s.nfz)) == (EXPECTED | POLYGON_SITES)[name]
    t_min, t_max = s.timestamp_range_s()
    assert 0 < t_min <= t_max
    lm = s.straight_lengths_m()
    seg = s.n_waypoints + 1
    # along-track speed at either end of the range is within the speed limits for every UAV
    for t in (t_min, t_max):
        v = lm / (seg * t)
        assert np.all(v >= s.limits.speed_min_mps - 1e-9) and np.all(v <= s.limits.speed_max_mps + 1e-9)
    for pts in (s.starts_m(), s.goals_m()):
        assert pts.shape == (s.n_uav, 3)
        assert min_pairwise_distance_m(pts) >= s.limits.safety_distance_m
        assert np.all(pts[:, 2] >= s.terrain.height_m(pts[:, 0], pts[:, 1]) + s.limits.clearance_m)
        assert np.all(pts[:, 2] <= s.limits.alt_max_m)
    # from_dict(to_dict(s)) == s
    assert Scenario.from_dict(s.to_dict(), "<roundtrip>") == s


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_straight_line_blocked_but_a_way_around_exists(name):
    """The direct start->goal lines (of the centres, and of each UAV: a fleet spreads wider than
    its centre line) cross several zones, yet free space connects start and goal.

    Free space: the bounds minus every zone inflated by the safety distance, on a 400 x 400 raster.
    """
    s = load_scenario(name)
    z = s.nfz_array()
    a, b = np.array(s.start_m[:2]), np.array(s.goal_m[:2])
    crossed = np.zeros(len(z), dtype=bool)
    for p, q in [(a, b), *zip(s.starts_m()[:, :2], s.goals_m()[:, :2])]:
        d = q - p
        t = np.clip(((z[:, :2] - p) @ d) / (d @ d), 0.0, 1.0)
        closest = p + t[:, None] * d
        crossed |= np.linalg.norm(closest - z[:, :2], axis=1) < z[:, 2]
    assert crossed.sum() >= 3
    bo = s.bounds
    n = 400
    xs = np.linspace(bo.x_min_m, bo.x_max_m, n)
    ys = np.linspace(bo.y_min_m, bo.y_max_m, n)
    X, Y = np.meshgrid(xs, ys)
    blocked = np.any(
        np.hypot(X[..., None] - z[:, 0], Y[..., None] - z[:, 1]) < z[:, 2] + s.limits.safety_distance_m, axis=-1
    )
    labels, _ = ndimage.label(~blocked)

    def cell(p):
        return int(np.abs(ys - p[1]).argmin()), int(np.abs(xs - p[0]).argmin())

    assert labels[cell(a)] != 0 and labels[cell(a)] == labels[cell(b)]


def test_nfz_maps_extend_each_other():
    z7 = load_scenario("paper-5uav-v-7nfz").nfz
    z11 = load_scenario("paper-5uav-v-11nfz").nfz
    z15 = load_scenario("paper-5uav-v-15nfz").nfz
    z19 = load_scenario("paper-5uav-v-19nfz").nfz
    assert z11[:7] == z7 and z15[:11] == z11 and z19[:15] == z15


def test_paper_scale_parameters():
    s = load_scenario(DEFAULT_SCENARIO)
    lim = s.limits
    assert s.cell_size_m == 10.0 and (s.bounds.x_max_m - s.bounds.x_min_m) == 10000.0
    assert (lim.speed_min_mps, lim.speed_max_mps) == (102.1, 238.2)
    assert (lim.yaw_max_deg, lim.pitch_max_deg, lim.safety_distance_m) == (60.0, 45.0, 250.0)
    assert s.weights.as_tuple() == (0.05, 0.15, 0.70, 0.10)
    assert all(z.height_m == lim.alt_max_m for z in s.nfz)


def test_scenario_modules_stay_pure():
    """Importing and loading a scenario pulls in no MAVLink, CLI or plotting library."""
    import subprocess
    import sys

    code = (
        "import sys; from gcs_planner.scenario import load_scenario; load_scenario('copter-3uav-v'); "
        "bad = [m for m in ('pymavlink', 'mavsdk', 'typer', 'matplotlib') if m in sys.modules]; "
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == ""
