"""Top view of one or more missions (matplotlib imported lazily, headless Agg backend).

Positions are drawn in metres east / north of the first mission's home (through pymap3d), fence
circles at their true radius, rally points as triangles.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from gcs_planner.errors import MissionFormatError
from gcs_planner.geo import geodetic_to_enu
from gcs_planner.plan import GeoOrigin
from mission_io.items import Cmd, Frame, MissionItem
from mission_io.mission import VehicleMission

POSITIONAL = {int(Cmd.NAV_WAYPOINT), int(Cmd.NAV_TAKEOFF), int(Cmd.NAV_LAND), int(Cmd.NAV_LOITER_UNLIM)}


def _enu(items: Sequence[MissionItem], origin: GeoOrigin) -> np.ndarray:
    if not items:
        return np.zeros((0, 3))
    geo = np.array([[it.lat_deg, it.lon_deg, origin.alt_m] for it in items])
    return geodetic_to_enu(geo, origin)


def draw_missions(missions: Sequence[VehicleMission], path: str | Path, *, title: str = "") -> Path:
    """Write a PNG top view of ``missions`` to ``path`` (atomically); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not missions:
        raise MissionFormatError("nothing to draw (no mission, fence or rally items)", path=path)
    h = missions[0].home
    origin = GeoOrigin(lat_deg=h.lat_deg, lon_deg=h.lon_deg, alt_m=h.alt_amsl_m)
    fig, ax = plt.subplots(figsize=(7, 6))
    drawn_fences: set[tuple[int, int, float]] = set()
    for m in missions:
        pos = [it for it in m.body_items if it.command in POSITIONAL and it.frame != Frame.MISSION]
        p = _enu(pos, origin)
        if len(p):
            (line,) = ax.plot(p[:, 0], p[:, 1], "-o", ms=3, lw=1.2, label=f"{m.name} (sysid {m.sysid})")
            ax.plot(p[0, 0], p[0, 1], "^", color=line.get_color(), ms=8)
            ax.plot(p[-1, 0], p[-1, 1], "s", color=line.get_color(), ms=7)
        for it, c in zip(m.fence_items, _enu(m.fence_items, origin)):
            key = (it.x, it.y, it.param1)
            if it.command in (5003, 5004) and key not in drawn_fences:
                drawn_fences.add(key)
                excl = it.command == 5004
                ax.add_patch(plt.Circle((c[0], c[1]), it.param1, color="red" if excl else "green",
                                        alpha=0.25 if excl else 0.1, lw=1))
        r = _enu(m.rally_items, origin)
        if len(r):
            ax.plot(r[:, 0], r[:, 1], "v", color="purple", ms=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east of home [m]")
    ax.set_ylabel("north of home [m]")
    ax.set_title(title or "mission top view")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    from gcs_planner.figures.plan import save_figure

    return save_figure(fig, path, dpi=110)
