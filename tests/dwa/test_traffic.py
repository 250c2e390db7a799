"""Traffic TOML format: tracks, velocities, frames, and errors naming file and key."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_planner.errors import ConfigError
from gcs_planner.plan import GeoOrigin
from gcs_planner.dwa.traffic import Traffic, load_traffic

TOML = """
[[obstacle]]
icao = 0xABC001
callsign = "INTR1"
radius_m = 3.0
start_m = [0.0, -100.0, 30.0]
velocity_mps = [0.0, 8.0, 0.0]

[[obstacle]]
icao = "ABC002"
radius_m = 2.0
points_m = [[0, 0, 20], [100, 0, 20], [100, 100, 20]]
speed_mps = 5.0
start_s = 5.0
"""


def test_straight_and_track_positions_and_velocities(tmp_path):
    f = tmp_path / "moving.toml"
    f.write_text(TOML)
    tr = load_traffic(f)
    assert tr.ids == (0xABC001, 0xABC002) and tr.callsigns[0] == "INTR1"
    np.testing.assert_allclose(tr.radii_m, [3.0, 2.0])
    t = np.array([-10.0, 0.0, 5.0, 15.0, 25.0, 35.0, 100.0])
    p, v = tr.positions_m(t), tr.velocities_mps(t)
    assert p.shape == v.shape == (7, 2, 3)
    # straight line: extrapolated both ways at constant velocity
    np.testing.assert_allclose(p[:, 0], np.array([0, -100, 30]) + t[:, None] * np.array([0, 8, 0]))
    np.testing.assert_allclose(v[:, 0], np.broadcast_to([0, 8, 0], (7, 3)))
    # track: holds before start, 5 m/s along legs, holds at the end
    np.testing.assert_allclose(p[:, 1], [[0, 0, 20], [0, 0, 20], [0, 0, 20], [50, 0, 20], [100, 0, 20],
                                         [100, 50, 20], [100, 100, 20]])
    np.testing.assert_allclose(v[[0, 3, 5, 6], 1], [[0, 0, 0], [5, 0, 0], [0, 5, 0], [0, 0, 0]])
    # scalar time gives (K, 3) and agrees with the batch
    np.testing.assert_allclose(tr.positions_m(15.0), p[3])
    # velocity is the derivative of position (finite difference inside a leg)
    np.testing.assert_allclose((tr.positions_m(15.1) - tr.positions_m(14.9)) / 0.2, tr.velocities_mps(15.0),
                               atol=1e-9)


def test_round_trip_and_empty():
    tr = Traffic.from_dict({"obstacle": [{"icao": 1, "radius_m": 1.0, "points_m": [[0, 0, 0], [10, 0, 0]],
                                          "speeds_mps": [2.0], "ends": "continue"}]})
    tr2 = Traffic.from_dict(tr.to_dict())
    t = np.linspace(-3, 20, 41)
    np.testing.assert_allclose(tr2.positions_m(t), tr.positions_m(t))
    np.testing.assert_allclose(tr.positions_m(10.0)[0], [20, 0, 0])  # continue past the end
    empty = Traffic.from_dict({})
    assert empty.positions_m(3.0).shape == (0, 3) and empty.radii_m.shape == (0,)


def test_geodetic_points_and_rebased_origin():
    o = GeoOrigin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)
    tree = {"origin": {"lat_deg": o.lat_deg, "lon_deg": o.lon_deg, "alt_m": o.alt_m},
            "obstacle": [{"icao": 7, "radius_m": 1.0, "points_geo": [[47.397742, 8.545594, 498.0],
                                                                     [47.398642, 8.545594, 498.0]],
                          "speed_mps": 10.0}]}
    tr = Traffic.from_dict(tree, "f.toml")
    p = tr.positions_m(np.array([0.0, 1e3]))[:, 0]
    np.testing.assert_allclose(p[0], [0, 0, 10], atol=1e-6)
    assert abs(p[1, 1] - 100.1) < 0.5 and abs(p[1, 0]) < 1e-6  # 0.0009 deg north ~ 100 m
    # the same file expressed about an origin 100 m further north: points shift south by ~100 m
    o2 = GeoOrigin(lat_deg=47.398642, lon_deg=8.545594, alt_m=488.0)
    p2 = Traffic.from_dict(tree, "f.toml", origin=o2).positions_m(1e3)[0]
    assert abs(p2[1]) < 0.5


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('[[obstacle]]\nradius_m = 1.0\nstart_m = [0,0,0]\nvelocity_mps = [1,0,0]\n', "obstacle[0].icao"),
        ('[[obstacle]]\nicao = 1\nradius_m = -1.0\nstart_m = [0,0,0]\nvelocity_mps = [1,0,0]\n',
         "obstacle[0].radius_m"),
        ('[[obstacle]]\nicao = 1\nradius_m = 1.0\nstart_m = [0,0]\nvelocity_mps = [1,0,0]\n', "obstacle[0].start_m"),
        ('[[obstacle]]\nicao = 1\nradius_m = 1.0\nstart_m = [0,0,0]\n', "obstacle[0].velocity_mps"),
        ('[[obstacle]]\nicao = 0x1000000\nradius_m = 1.0\nstart_m = [0,0,0]\nvelocity_mps = [1,0,0]\n',
         "obstacle[0].icao"),
        ('[[obstacle]]\nicao = 1\nradius_m = 1.0\npoints_m = [[0,0,0],[1,0,0]]\nspeed_mps = 0.0\n',
         "obstacle[0].speed_mps"),
        ('[[obstacle]]\nicao = 1\nradius_m = 1.0\npoints_m = [[0,0,0],[1,0,0]]\nspeed_mps = 1.0\nwobble = 2\n',
         "obstacle[0].wobble"),
        ('[[obstacle]]\nicao = 1\nradius_m = 1.0\npoints_geo = [[47,8,0],[47.1,8,0]]\nspeed_mps = 1.0\n',
         "obstacle[0].points_geo"),
        ('[[obstacle]]\nicao = 1\nradius_m = 1.0\nstart_m = [0,0,0]\nvelocity_mps = [1,0,0]\n'
         '[[obstacle]]\nicao = 1\nradius_m = 1.0\nstart_m = [0,0,0]\nvelocity_mps = [1,0,0]\n', "obstacle[1].icao"),
        ('[[obstacle]]\nicao = 1\nradius_m = 1.0\npoints_m = [[0,0,0],[1,0,0]]\nspeeds_mps = [1.0, 2.0]\n',
         "obstacle[0].speeds_mps"),
        ('[[obstacle]]\nicao = 1\nradius_m = 1.0\npoints_m = [[0,0,0],[1,0,0]]\nspeed_mps = 1.0\nends = "loop"\n',
         "obstacle[0].ends"),
        ('speed = 3\n', "speed"),
    ],
)
def test_errors_name_file_and_key(tmp_path, text, field):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as ei:
        load_traffic(f)
    assert ei.value.field == field and ei.value.source == str(f)
    assert str(f) in str(ei.value) and field in str(ei.value)


def test_invalid_toml_and_missing_file(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[[obstacle]\nicao = 1\n")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_traffic(f)
    with pytest.raises(ConfigError, match="no such file"):
        load_traffic(tmp_path / "nope.toml")
