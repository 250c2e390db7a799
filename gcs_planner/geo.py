"""Geodetic conversion between the local ENU frame of a plan and WGS-84, through pymap3d.

Pure functions (pymap3d does the ellipsoid maths; nothing hand-written).  Shapes: (..., 3).
NED helpers are for MAVLink (LOCAL_POSITION_NED, SET_POSITION_TARGET_LOCAL_NED).
"""

from __future__ import annotations

import numpy as np

from gcs_planner.plan import GeoOrigin


def enu_to_geodetic(enu_m: np.ndarray, origin: GeoOrigin) -> np.ndarray:
    """(..., 3) local ENU [m] about ``origin`` -> (..., 3) (lat_deg, lon_deg, alt_amsl_m).

    Convention (the ``Plan`` frame): east/north are tangent-plane coordinates at the origin
    (pymap3d), z is height above the origin's altitude, so ``alt_amsl_m = origin.alt_m + z``
    exactly, as ground stations treat relative altitude.  (A pure tangent-plane "up" would sag
    by about 7.8 m at 10 km from the origin through the Earth's curvature.)
    """
    import pymap3d  # here, not at import: 0.05-0.15 s that a plan without a geo origin never needs

    p = np.asarray(enu_m, dtype=float)
    lat, lon, _ = pymap3d.enu2geodetic(
        p[..., 0], p[..., 1], np.zeros_like(p[..., 0]), origin.lat_deg, origin.lon_deg, origin.alt_m
    )
    alt = origin.alt_m + p[..., 2]
    return np.stack([np.asarray(lat, dtype=float), np.asarray(lon, dtype=float), alt], axis=-1)


def geodetic_to_enu(geo: np.ndarray, origin: GeoOrigin) -> np.ndarray:
    """(..., 3) (lat_deg, lon_deg, alt_amsl_m) -> (..., 3) local ENU [m]; inverse of
    :func:`enu_to_geodetic` (z = alt_amsl_m - origin.alt_m; east/north to well under 1 mm)."""
    import pymap3d

    g = np.asarray(geo, dtype=float)
    lat, lon = g[..., 0], g[..., 1]
    # east/north of the point on the tangent plane's z = 0 surface: the ellipsoidal height of
    # that surface point is found by one forward pass, then the projection is exact.
    e0, n0, _ = pymap3d.geodetic2enu(lat, lon, np.full_like(lat, origin.alt_m),
                                     origin.lat_deg, origin.lon_deg, origin.alt_m)
    _, _, h_plane = pymap3d.enu2geodetic(e0, n0, np.zeros_like(lat), origin.lat_deg, origin.lon_deg, origin.alt_m)
    e, n, _ = pymap3d.geodetic2enu(lat, lon, h_plane, origin.lat_deg, origin.lon_deg, origin.alt_m)
    z = g[..., 2] - origin.alt_m
    return np.stack([np.asarray(e, dtype=float), np.asarray(n, dtype=float), z], axis=-1)


def enu_to_ned(v: np.ndarray) -> np.ndarray:
    """(..., 3) ENU -> NED (positions or velocities)."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def ned_to_enu(v: np.ndarray) -> np.ndarray:
    """(..., 3) NED -> ENU (positions or velocities)."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)
