import numpy as np

from gcs_planner.geo import enu_to_geodetic, enu_to_ned, geodetic_to_enu, ned_to_enu
from gcs_planner.plan import GeoOrigin

O = GeoOrigin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)


def test_altitude_is_origin_plus_z_even_far_away():
    p = np.array([[10000.0, 10000.0, 400.0], [0.0, 0.0, 0.0], [-250.0, 30.0, 12.5]])
    g = enu_to_geodetic(p, O)
    np.testing.assert_allclose(g[:, 2], O.alt_m + p[:, 2], atol=1e-9)
    assert abs(g[1, 0] - O.lat_deg) < 1e-12 and abs(g[1, 1] - O.lon_deg) < 1e-12
    # 10 km north-east: about 0.0899 deg of latitude
    assert 0.089 < g[0, 0] - O.lat_deg < 0.091


def test_round_trip_sub_millimetre():
    rng = np.random.default_rng(1)
    p = rng.uniform(-12000, 12000, size=(200, 3))
    q = geodetic_to_enu(enu_to_geodetic(p, O), O)
    np.testing.assert_allclose(q, p, atol=1e-3)


def test_ned_enu_swap():
    v = np.array([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(enu_to_ned(v), [2.0, 1.0, -3.0])
    np.testing.assert_array_equal(ned_to_enu(enu_to_ned(v)), v)
