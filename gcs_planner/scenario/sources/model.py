"""What a zone reader returns: geographic zones (polygonal prisms and cylinders) and operating
areas, before any local frame is chosen (pure dataclasses, no I/O).

Heights: a :class:`Height` is metres above mean sea level (``amsl``) or above the ground under
the zone (``agl``); a missing floor means "from the ground", a missing ceiling "up to the
scenario's ``limits.alt_max_m``".  :meth:`GeoPolygon.toml_table` / :meth:`GeoCircle.toml_table`
give the table of the scenario TOML's geographic form (``docs/scenarios.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Any

from gcs_planner.scenario.sources.rings import EARTH_RADIUS_M, Ring

__all__ = ["AltRef", "GeoCircle", "GeoPolygon", "Height", "ZoneFile", "circle_ring"]


class AltRef(Enum):
    """What a height is measured from."""

    AMSL = "amsl"  # above mean sea level
    AGL = "agl"  # above the ground under the zone


@dataclass(frozen=True, slots=True, kw_only=True)
class Height:
    """A floor or ceiling: ``value_m`` metres above ``ref``."""

    value_m: float  # [m]
    ref: AltRef

    def key(self, which: str) -> str:
        """The TOML key of this height as ``which`` (floor / ceiling / height): ``ceiling_amsl_m``."""
        return f"{which}_{self.ref.value}_m"

    def __str__(self) -> str:
        return f"{self.value_m:g} m {self.ref.value.upper()}"


def _heights(tree: dict[str, Any], floor: Height | None, ceiling: Height | None, *, top_key: str) -> None:
    if floor is not None:
        tree[floor.key("floor")] = float(floor.value_m)
    if ceiling is not None:
        tree[ceiling.key(top_key)] = float(ceiling.value_m)


@dataclass(frozen=True, slots=True, kw_only=True)
class GeoPolygon:
    """A polygonal zone (or an operating area): outer ring and holes of (lat_deg, lon_deg), outer
    counter-clockwise and holes clockwise (the readers normalise), checked simple."""

    name: str  # the feature's name, or "" when the file gives none
    where: str  # the feature in its file, for messages: "zones.geojson feature 3 'stadium'"
    outer_deg: Ring
    holes_deg: tuple[Ring, ...] = ()
    floor: Height | None = None  # None: from the ground
    ceiling: Height | None = None  # None: up to limits.alt_max_m

    def toml_table(self) -> dict[str, Any]:
        """The ``[[nfz_polygon]]`` (or ``[area]``) table of the geographic TOML form."""
        t: dict[str, Any] = {}
        if self.name:
            t["name"] = self.name
        t["points_deg"] = [[lat, lon] for lat, lon in self.outer_deg]
        if self.holes_deg:
            t["holes_deg"] = [[[lat, lon] for lat, lon in h] for h in self.holes_deg]
        _heights(t, self.floor, self.ceiling, top_key="ceiling")
        return t


@dataclass(frozen=True, slots=True, kw_only=True)
class GeoCircle:
    """A cylindrical zone: centre, radius, floor and ceiling."""

    name: str
    where: str
    lat_deg: float
    lon_deg: float
    radius_m: float  # [m], > 0
    floor: Height | None = None
    ceiling: Height | None = None

    def toml_table(self) -> dict[str, Any]:
        """The ``[[nfz]]`` table of the geographic form.  A cylinder with a floor has no ``[[nfz]]``
        form (the scenario's cylinders reach the ground): it is written as the circumscribed
        32-gon (:meth:`as_polygon`) in ``[[nfz_polygon]]`` instead; see :meth:`toml_section`."""
        if self.floor is not None:
            return self.as_polygon().toml_table()
        t: dict[str, Any] = {}
        if self.name:
            t["name"] = self.name
        t.update(lat_deg=float(self.lat_deg), lon_deg=float(self.lon_deg), radius_m=float(self.radius_m))
        _heights(t, None, self.ceiling, top_key="height")
        return t

    def toml_section(self) -> str:
        """``nfz`` or ``nfz_polygon``: where :meth:`toml_table` goes."""
        return "nfz" if self.floor is None else "nfz_polygon"

    def as_polygon(self, n: int = 32) -> GeoPolygon:
        """The circumscribed regular ``n``-gon (it covers the whole disc), same heights."""
        return GeoPolygon(name=self.name, where=self.where, outer_deg=circle_ring(self.lat_deg, self.lon_deg,
                                                                                   self.radius_m, n, outside=True),
                          floor=self.floor, ceiling=self.ceiling)

    def as_inscribed_polygon(self, n: int = 32) -> GeoPolygon:
        """The inscribed regular ``n``-gon (inside the disc: an inclusion circle as an area)."""
        return GeoPolygon(name=self.name, where=self.where, outer_deg=circle_ring(self.lat_deg, self.lon_deg,
                                                                                   self.radius_m, n, outside=False))


def circle_ring(lat_deg: float, lon_deg: float, radius_m: float, n: int = 32, *, outside: bool) -> Ring:
    """A regular ``n``-gon about a circle, counter-clockwise: circumscribed (``outside``: it covers
    the disc, for a zone) or inscribed (inside the disc, for an inclusion area)."""
    r = radius_m / math.cos(math.pi / n) if outside else radius_m
    k = 180.0 / (math.pi * EARTH_RADIUS_M)
    c = math.cos(math.radians(lat_deg))
    pts = []
    for i in range(n):
        a = 2.0 * math.pi * i / n
        pts.append((round(lat_deg + r * math.sin(a) * k, 9), round(lon_deg + r * math.cos(a) * k / c, 9)))
    return tuple(pts)


@dataclass(frozen=True, slots=True, kw_only=True)
class ZoneFile:
    """Everything one file holds: no-fly zones and operating areas (inclusion polygons)."""

    path: str
    zones: tuple[GeoPolygon | GeoCircle, ...] = ()
    areas: tuple[GeoPolygon, ...] = ()
