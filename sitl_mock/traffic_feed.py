"""Traffic (moving obstacles from :mod:`gcs_planner.dwa.traffic`) as ADSB_VEHICLE messages.

ADSB_VEHICLE: lat/lon degE7, altitude mm AMSL (altitude_type 1 = geometric), heading cdeg = course over ground, hor_velocity cm/s, ver_velocity cm/s positive
up, flags COORDS | ALTITUDE | HEADING | VELOCITY | SIMULATED | VERTICAL_VELOCITY_VALID.
"""

from __future__ import annotations

import numpy as np

from gcs_planner import geo
from gcs_planner.plan import GeoOrigin

ADSB_FLAGS = 1 | 2 | 4 | 8 | 64 | 128
EMITTER_UAV = 14  # ADSB_EMITTER_TYPE_UAV


def adsb_messages(traffic, t_s: float, origin: GeoOrigin, mav) -> list:
    """One ADSB_VEHICLE per obstacle at traffic time ``t_s`` [s]; ``mav`` is a message factory."""
    if traffic.n_obstacles == 0:
        return []
    pos = np.asarray(traffic.positions_m(t_s), dtype=float).reshape(-1, 3)  # (K, 3) ENU
    vel = np.asarray(traffic.velocities_mps(t_s), dtype=float).reshape(-1, 3)
    g = geo.enu_to_geodetic(pos, origin).reshape(-1, 3)
    hspeed = np.hypot(vel[:, 0], vel[:, 1])
    hdg = np.degrees(np.arctan2(vel[:, 0], vel[:, 1])) % 360.0  # from north, clockwise
    out = []
    calls = traffic.callsigns
    for k, icao in enumerate(traffic.ids):
        cs = (calls[k] or f"T{icao:06X}")[:8].encode()
        out.append(mav.adsb_vehicle_encode(
            int(icao), int(round(g[k, 0] * 1e7)), int(round(g[k, 1] * 1e7)), 1,
            int(round(g[k, 2] * 1000)), int(round(hdg[k] * 100)) % 36000,
            int(round(hspeed[k] * 100)), int(round(vel[k, 2] * 100)), cs, EMITTER_UAV, 0,
            ADSB_FLAGS, 0))
    return out

