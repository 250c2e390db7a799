"""Geodetic conversion between the local ENU frame of a plan and WGS-84, through pymap3d.

Pure functions (pymap3d does the ellipsoid maths; nothing hand-written).  Shapes: (..., 3).
NED helpers are for MAVLink (LOCAL_POSITION_NED, SET_POSITION_TARGET_LOCAL_NED).
"""

from __future__ import annotations

import numpy as np
import pymap3d

from gcs_planner.plan import GeoOrigin


def enu_to_geodetic(enu_m: np.ndarray, origin: GeoOrigin) -> np.ndarray:
    """(..., 3) ENU [m] about ``origin`` -> (..., 3) (lat_deg, lon_deg, alt_amsl_m)."""
    p = np.asarray(enu_m, dtype=float)
    lat, lon, alt = pymap3d.enu2geodetic(
        p[..., 0], p[..., 1], p[..., 2], origin.lat_deg, origin.lon_deg, origin.alt_m
    )
    return np.stack([np.asarray(lat), np.asarray(lon), np.asarray(alt)], axis=-1)


def geodetic_to_enu(geo: np.ndarray, origin: GeoOrigin) -> np.ndarray:
    """(..., 3) (lat_deg, lon_deg, alt_amsl_m) -> (..., 3) ENU [m] about ``origin``."""
    g = np.asarray(geo, dtype=float)
    e, n, u = pymap3d.geodetic2enu(
        g[..., 0], g[..., 1], g[..., 2], origin.lat_deg, origin.lon_deg, origin.alt_m
    )
    return np.stack([np.asarray(e), np.asarray(n), np.asarray(u)], axis=-1)


def enu_to_ned(v: np.ndarray) -> np.ndarray:
    """(..., 3) ENU -> NED (positions or velocities)."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def ned_to_enu(v: np.ndarray) -> np.ndarray:
    """(..., 3) NED -> ENU (positions or velocities)."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)
