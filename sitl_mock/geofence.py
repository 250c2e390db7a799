"""Geofence of one mock vehicle: the uploaded fence, the inside test and the breach action.

Models PX4 / ArduCopter fences from the MAV_MISSION_TYPE_FENCE items (inclusion / exclusion
circles 5003 / 5004 and polygons 5001 / 5002): a breach sends STATUSTEXT, SYS_STATUS (and
FENCE_STATUS on ArduPilot) and takes the failsafe mode of GF_ACTION (PX4) or FENCE_ACTION
(ArduCopter, only with FENCE_ENABLE); coming back inside clears the breach.

:class:`FenceMixin` is a mixin of :class:`~sitl_mock.vehicle.MockVehicle`: its methods use the
state set in ``MockVehicle.__init__`` (``_fence``, ``fence_breached``, ``fence_breach_count``,
``fence_breach_time_s``, ``missions``, ``pos``, ``home``, ``params``, ``telemetry``...) and methods
of the vehicle and the other mixins (``ned_of``, ``uptime_s``, ``statustext``, ``emit``,
``_set_mode``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sitl_mock.modes import ApMode, Flavour, Px4Mode


class FenceMixin:
    """Fence rebuild, inside test and breach check for :class:`MockVehicle`."""

    # ------------------------------------------------------------------ geofence
    def fence_enabled(self) -> bool:
        if self.flavour is Flavour.ARDUPILOT:
            return self.params.get("FENCE_ENABLE") >= 1
        return bool(self._fence)

    def _rebuild_fence(self) -> None:
        fence: list[tuple[str, bool, Any]] = []
        items = self.missions.held[1]
        i = 0
        while i < len(items):
            it = items[i]
            if it.command in (5003, 5004):
                ned = self.ned_of(it.lat_deg, it.lon_deg, self.home[2])
                fence.append(("circle", it.command == 5003, (float(ned[0]), float(ned[1]),
                                                              float(it.param1))))
                i += 1
            elif it.command in (5001, 5002):
                n = max(3, int(it.param1))
                pts = items[i:i + n]
                poly = np.array([self.ned_of(p.lat_deg, p.lon_deg, self.home[2])[:2] for p in pts])
                fence.append(("polygon", it.command == 5001, poly))
                i += n
            else:
                i += 1
        self._fence = fence

    def _inside_fence(self) -> bool:
        """True when the current position violates a fence element."""
        n, e = float(self.pos[0]), float(self.pos[1])
        for kind, inclusion, g in self._fence:
            if kind == "circle":
                inside = math.hypot(n - g[0], e - g[1]) <= g[2]
            else:
                inside = _point_in_polygon(n, e, g)
            if inside != inclusion:
                return True
        return False

    def _check_fence(self, now: float) -> None:
        if self.flavour is Flavour.ARDUPILOT and not self.fence_enabled():
            return
        breach = self._inside_fence()
        if breach and not self.fence_breached:
            self.fence_breached = True
            self.fence_breach_count += 1
            self.fence_breach_time_s = self.uptime_s()
            if self.flavour is Flavour.PX4:
                self.statustext(None, 2, "Geofence violation")
                act = int(self.params.get("GF_ACTION"))
                nxt = {2: Px4Mode.HOLD, 3: Px4Mode.RTL, 5: Px4Mode.LAND}.get(act)
            else:
                self.statustext(None, 2, "Fence Breached")
                act = int(self.params.get("FENCE_ACTION"))
                nxt = {1: ApMode.RTL, 2: ApMode.LAND, 3: ApMode.SMART_RTL, 4: ApMode.BRAKE,
                       5: ApMode.SMART_RTL}.get(act)
            self.emit(self.telemetry.sys_status())
            if self.flavour is Flavour.ARDUPILOT:
                self.emit(self.telemetry.fence_status())
            if nxt is not None:
                self._set_mode(nxt, "geofence")
        elif not breach and self.fence_breached:
            self.fence_breached = False
            self.statustext(None, 6, "Geofence: back inside" if self.flavour is Flavour.PX4
                            else "Fence breach cleared")
            self.emit(self.telemetry.sys_status())


def _point_in_polygon(x: float, y: float, poly: np.ndarray) -> bool:
    """Even-odd rule; ``poly`` (P, 2)."""
    inside = False
    n = len(poly)
    for i in range(n):
        x1, y1 = poly[i]
        x2, y2 = poly[(i + 1) % n]
        if (y1 > y) != (y2 > y):
            xi = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if xi > x:
                inside = not inside
    return inside
