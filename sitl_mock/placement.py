"""Where the mock's vehicles stand: at a plan's start slots, with the plan's sysids.

``gcs-planner mock --plan RESULT_OR_FLEET_JSON`` puts vehicle i on the ground under the plan's
start slot i (as a user places real vehicles on their launch spots before a formation flight) and
gives it the plan's sysid, so ``fly`` or ``upload`` against the mock starts where the plan begins.

* a ``result.json`` (:func:`gcs_planner.plan_file.read_plan`): the start node's east/north, on the
  ground as the export computes it (:func:`mission_io.convert.ground_heights`: the plan's scenario
  terrain, else the origin's altitude);
* a ``fleet.json`` (:func:`mission_io.fleet.read_fleet`): each vehicle's ``home`` as exported (the
  same spot, and the reference of the missions' relative altitudes).

The mock numbers its vehicles ``sysid_base + i``, so the plan's sysids must be consecutive.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs_planner.errors import PlanFileError
from gcs_planner.geo import enu_to_geodetic


@dataclass(frozen=True, slots=True, kw_only=True)
class Placement:
    """Homes and sysids of a mock fleet laid out from a plan."""

    homes: tuple[tuple[float, float, float], ...]  # (lat_deg, lon_deg, alt_amsl_m) per vehicle
    sysid_base: int  # sysid of vehicle 0; vehicle i is sysid_base + i
    source: str  # the file it came from

    @property
    def n_vehicles(self) -> int:
        return len(self.homes)


def _is_fleet_manifest(path: Path) -> bool:
    try:
        tree = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False  # read_plan reports it properly
    return isinstance(tree, dict) and tree.get("format") == "gcs-planner/fleet"


def placement_from_file(path: str | Path) -> Placement:
    """A :class:`Placement` from a ``result.json`` or an export's ``fleet.json`` (or its folder).

    Raises :class:`~gcs_planner.errors.PlanFileError` (one line, naming the file) for a file that is
    neither, or sysids the mock cannot number (not consecutive).
    """
    p = Path(path)
    if p.is_dir():
        p = p / "fleet.json"
    if not p.is_file():
        raise PlanFileError("no such file", path=p)
    if _is_fleet_manifest(p):
        from mission_io.fleet import read_fleet

        manifest = read_fleet(p)
        vs = sorted(manifest.vehicles, key=lambda v: v.index)
        sysids = [v.sysid for v in vs]
        homes = tuple((v.home.lat_deg, v.home.lon_deg, v.home.alt_amsl_m) for v in vs)
    else:
        from gcs_planner.plan_file import read_plan
        from mission_io.convert import ConvertOptions, ground_heights

        plan = read_plan(p)
        ground, _goal, _src = ground_heights(plan, ConvertOptions())
        enu = plan.waypoints_m[:, 0, :].copy()
        enu[:, 2] = ground
        geo = enu_to_geodetic(enu, plan.origin).reshape(-1, 3)
        sysids = list(plan.vehicle_sysids)
        homes = tuple((float(a), float(b), float(c)) for a, b, c in geo)
    if not sysids:
        raise PlanFileError("the plan has no vehicles", path=p)
    if sysids != list(range(sysids[0], sysids[0] + len(sysids))):
        raise PlanFileError(f"the mock numbers its vehicles consecutively; this plan's sysids are {sysids}",
                            path=p, key="sysids")
    if not np.all(np.isfinite(np.asarray(homes, dtype=float))):
        raise PlanFileError("a start slot has no finite position", path=p)
    return Placement(homes=homes, sysid_base=sysids[0], source=str(p))
