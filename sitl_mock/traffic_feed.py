"""Traffic (moving obstacles from :mod:`gcs_planner.dwa.traffic`) as ADSB_VEHICLE messages, delivered
the way real receivers deliver them (``/work/shared/reference/mavlink-live.md``, "ADS-B traffic as
real receivers deliver it").

ADSB_VEHICLE: lat/lon degE7, altitude mm AMSL (altitude_type 1 = geometric), heading cdeg = course over ground, hor_velocity cm/s, ver_velocity cm/s positive
up, flags COORDS | ALTITUDE | HEADING | VELOCITY | SIMULATED | VERTICAL_VELOCITY_VALID, tslc whole seconds.

What :class:`AdsbReporter` models, each point measured on real receivers / autopilots:

* about one report per aircraft and second (``rate_hz``, default 1): ADS-B Out broadcasts about
  twice a second, receivers and autopilots forward about once a second;
* each report already ``tslc_s`` old (default 1 s, "commonly 1, sometimes more"): the position and
  velocity sent are the aircraft's ``tslc_s`` before the report, and the message's ``tslc`` field
  is that age truncated to whole seconds (MAVLink carries tslc as uint8 seconds);
* reports lost at random (``loss``, seeded): gaps of 2-3 s are normal;
* an aircraft leaving coverage (the traffic file's ``t_end_s``) is no longer reported.

Not modelled (not measured): per-aircraft phase jitter between reports, position noise (NACp),
receivers that repeat a stale report.  A ground receiver (:data:`RECEIVER_TYPE`, its own sysid and
port) sends its own HEARTBEAT as a non-autopilot component at 1 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs_planner import geo
from gcs_planner.errors import ConfigError
from gcs_planner.plan import GeoOrigin

ADSB_FLAGS = 1 | 2 | 4 | 8 | 64 | 128
EMITTER_UAV = 14  # ADSB_EMITTER_TYPE_UAV
RECEIVER_TYPE = 27  # MAV_TYPE_ADSB: a ground receiver's HEARTBEAT type
RECEIVER_AUTOPILOT = 8  # MAV_AUTOPILOT_INVALID: no autopilot
RECEIVER_COMPID = 156  # MAV_COMP_ID_ADSB
RECEIVER_SYSID = 200  # default system id of the mock's ground receiver


def adsb_messages(traffic, t_s: float, origin: GeoOrigin, mav, *, tslc_s: int = 0,
                  keep: np.ndarray | None = None) -> list:
    """One ADSB_VEHICLE per obstacle at traffic time ``t_s`` [s] (only where ``keep`` (K,) is True);
    ``mav`` is a message factory; ``tslc_s`` goes into the ``tslc`` field [whole s]."""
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
        if keep is not None and not keep[k]:
            continue
        cs = (calls[k] or f"T{icao:06X}")[:8].encode()
        out.append(mav.adsb_vehicle_encode(
            int(icao), int(round(g[k, 0] * 1e7)), int(round(g[k, 1] * 1e7)), 1,
            int(round(g[k, 2] * 1000)), int(round(hdg[k] * 100)) % 36000,
            int(round(hspeed[k] * 100)), int(round(vel[k, 2] * 100)), cs, EMITTER_UAV, int(tslc_s),
            ADSB_FLAGS, 0))
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class ReceiverModel:
    """How a receiver forwards traffic: reports per aircraft and second, their age, their loss."""

    rate_hz: float = 1.0  # reports per aircraft per second [Hz]
    tslc_s: float = 1.0  # age of a report when it is sent [s]
    loss: float = 0.0  # fraction of reports dropped at random, 0 <= loss < 1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and 0 < self.rate_hz <= 50):
            raise ConfigError(f"must be within (0, 50] Hz, got {self.rate_hz:g}", field="adsb_rate")
        if not (math.isfinite(self.tslc_s) and 0 <= self.tslc_s <= 255):
            raise ConfigError(f"must be within 0 .. 255 s, got {self.tslc_s:g}", field="adsb_tslc")
        if not (math.isfinite(self.loss) and 0 <= self.loss < 1):
            raise ConfigError(f"must be within [0, 1), got {self.loss:g}", field="adsb_loss")


class AdsbReporter:
    """Turns the traffic's true motion into the reports a receiver forwards (see the module doc)."""

    def __init__(self, model: ReceiverModel, rng: np.random.Generator):
        self.model = model
        self.rng = rng
        self.next_s = 0.0  # fleet clock time of the next report round [s]
        self.n_sent = 0  # reports sent
        self.n_lost = 0  # reports dropped by the loss model

    def due(self, now_s: float) -> bool:
        """True (and the next round scheduled) when a report round is due at ``now_s``."""
        if now_s < self.next_s:
            return False
        self.next_s = max(self.next_s + 1.0 / self.model.rate_hz, now_s)
        return True

    def reports(self, traffic, t_traffic_s: float, origin: GeoOrigin, mav) -> list:
        """The ADSB_VEHICLE of one round at traffic time ``t_traffic_s`` [s]: each aircraft as it was
        ``tslc_s`` earlier, those out of coverage then (``t_end_s``) and the lost ones left out."""
        t_meas = t_traffic_s - self.model.tslc_s
        covered = traffic.reported(t_meas)
        kept = covered & (self.rng.random(traffic.n_obstacles) >= self.model.loss)
        self.n_lost += int(np.count_nonzero(covered & ~kept))
        msgs = adsb_messages(traffic, t_meas, origin, mav, tslc_s=int(math.floor(self.model.tslc_s)), keep=kept)
        self.n_sent += len(msgs)
        return msgs
