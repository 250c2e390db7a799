"""No-fly zones that appear during a flight: the zones file ``fly --zones-updates`` watches and the
zone-events file of ``simulate --zone-events``, read with the scenario reader's rules (every key
checked, one :class:`~gcs_planner.errors.ConfigError` naming the file and the dotted key).

Zones file (zones appended while flying; each ``[[nfz]]`` table exactly as in a scenario TOML,
in the plan's ENU frame)::

    [[nfz]]
    x_m = 120.0        # centre east [m]
    y_m = 80.0         # centre north [m]
    radius_m = 15.0    # [m], > 0
    height_m = 60.0    # top [m, frame z]; optional: defaults to the scenario's limits.alt_max_m

    [[nfz_polygon]]    # a polygonal prism, exactly as in a scenario TOML (ENU form)
    name = "crane"
    points_m = [[100.0, 0.0], [140.0, 0.0], [140.0, 40.0]]
    floor_m = 10.0     # optional (absent: from the ground)
    ceiling_m = 60.0   # optional: defaults to the scenario's limits.alt_max_m

Zone-events file (zones appearing at given plan times)::

    [[event]]
    t_s = 30.0         # plan time the zones appear [s], >= 0
    [[event.nfz]]      # one or more zones, as above (and / or [[event.nfz_polygon]])
    x_m = 120.0
    y_m = 80.0
    radius_m = 15.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from gcs_planner.errors import PlanFileError
from gcs_planner.plan import NoFlyZoneM, PolygonZoneM
from gcs_planner.scenario.reader import _Table, parse_toml, polygon_zone
from gcs_planner.scenario.schema import NoFlyZone

__all__ = ["ZoneEvent", "load_zone_events", "parse_zone_events", "parse_zones", "read_zones", "zone_top_default"]


def zone_top_default(plan: object) -> float | None:
    """A zone's default ``height_m`` for ``plan``: its scenario's ``limits.alt_max_m`` (as in a
    scenario TOML), or None when the plan carries no scenario (then ``height_m`` is required)."""
    try:
        return float(plan.scenario["limits"]["alt_max_m"])  # type: ignore[attr-defined]
    except (AttributeError, KeyError, TypeError, ValueError):
        return None


@dataclass(frozen=True, slots=True, kw_only=True)
class ZoneEvent:
    """Zones that appear at plan time ``t_s``."""

    t_s: float  # [s]
    zones: tuple[NoFlyZoneM | PolygonZoneM, ...]  # cylinders, then polygon prisms


def _zones(t: _Table, key: str, height_default_m: float | None) -> tuple[NoFlyZoneM | PolygonZoneM, ...]:
    """The ``[[key]]`` cylinders then the ``[[key_polygon]]`` prisms of table ``t``."""
    out: list[NoFlyZoneM | PolygonZoneM] = []
    for z in t.tables(key):
        h = z.number("height_m") if height_default_m is None else z.number("height_m", height_default_m)
        out.append(z.build(NoFlyZone, x_m=z.number("x_m"), y_m=z.number("y_m"), radius_m=z.number("radius_m"),
                           height_m=h).to_plan())
    for z in t.tables(f"{key}_polygon"):
        out.append(polygon_zone(z, height_default_m).to_plan())
    return tuple(out)


def parse_zones(text: str, source: str, *,
                height_default_m: float | None = None) -> tuple[NoFlyZoneM | PolygonZoneM, ...]:
    """The ``[[nfz]]`` and ``[[nfz_polygon]]`` tables of a zones file's text (no other key allowed)."""
    top = _Table(parse_toml(text, source), "", source)
    zones = _zones(top, "nfz", height_default_m)
    top.done()
    return zones


def read_zones(path: str | Path, *,
               height_default_m: float | None = None) -> tuple[NoFlyZoneM | PolygonZoneM, ...]:
    """:func:`parse_zones` of a file; PlanFileError if it cannot be read."""
    return parse_zones(_read(path, "zones file"), str(path), height_default_m=height_default_m)


def parse_zone_events(text: str, source: str, *, height_default_m: float | None = None) -> tuple[ZoneEvent, ...]:
    """The ``[[event]]`` tables of a zone-events file, sorted by time."""
    top = _Table(parse_toml(text, source), "", source)
    events = []
    for e in top.tables("event"):
        t_s = e.number("t_s")
        if not (math.isfinite(t_s) and t_s >= 0):
            raise e.error("t_s", f"must be a finite time >= 0 s, got {t_s}")
        if not (e.has("nfz") or e.has("nfz_polygon")):
            raise e.error("nfz", "needs at least one [[event.nfz]] or [[event.nfz_polygon]] table")
        zones = _zones(e, "nfz", height_default_m)
        e.done()
        events.append(ZoneEvent(t_s=float(t_s), zones=zones))
    top.done()
    return tuple(sorted(events, key=lambda ev: ev.t_s))


def load_zone_events(path: str | Path, *, height_default_m: float | None = None) -> tuple[ZoneEvent, ...]:
    """:func:`parse_zone_events` of a file; PlanFileError if it cannot be read."""
    return parse_zone_events(_read(path, "zone-events file"), str(path), height_default_m=height_default_m)


def _read(path: str | Path, what: str) -> str:
    try:
        return Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise PlanFileError(f"cannot read {what}: {exc}", path=Path(path)) from None

