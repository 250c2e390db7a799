"""One feature of a zone file -> a checked :class:`GeoPolygon` / :class:`GeoCircle` (pure): the
step every reader shares after it has found the coordinates and the properties."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

from gcs_planner.errors import ZoneFileError
from gcs_planner.scenario.sources.model import GeoCircle, GeoPolygon, ZoneFile
from gcs_planner.scenario.sources.props import PropertyError, ZoneProps
from gcs_planner.scenario.sources.rings import RingError, check_polygon, clean_ring, oriented

__all__ = ["feature_label", "make_circle", "make_polygon", "read_text", "read_text_file", "zone_file"]

MAX_FILE_BYTES = 64 * 1024 * 1024  # a zone file larger than this is refused (airspace files are far smaller)


def feature_label(kind: str, index: int, name: str = "") -> str:
    """``"feature 3 'stadium'"``: how messages name a feature."""
    return f"{kind} {index}" + (f" {name!r}" if name else "")


def make_polygon(outer: Sequence[tuple[float, float]], holes: Sequence[Sequence[tuple[float, float]]],
                 props: ZoneProps, where: str) -> GeoPolygon:
    """A checked, oriented polygon from (lat, lon) rings; RingError on a ring that must be refused."""
    o = clean_ring(outer, "outer ring")
    hs = tuple(clean_ring(h, f"hole {k}") for k, h in enumerate(holes))
    check_polygon(o, hs)
    o, hs = oriented(o, hs)
    return GeoPolygon(name=props.name, where=where, outer_deg=o, holes_deg=hs, floor=props.floor,
                      ceiling=props.ceiling)


def make_circle(lat_deg: float, lon_deg: float, props: ZoneProps, where: str) -> GeoCircle:
    """A cylinder from a point and its ``radius`` property."""
    if props.radius_m is None:
        raise PropertyError("a Point is a zone only with a radius property (radius_m, in metres)")
    if not (math.isfinite(lat_deg) and math.isfinite(lon_deg)) or not (-90 < lat_deg < 90) \
            or not (-180 <= lon_deg <= 180):
        raise RingError(f"point ({lat_deg}, {lon_deg}) is out of range or on a pole")
    return GeoCircle(name=props.name, where=where, lat_deg=float(lat_deg), lon_deg=float(lon_deg),
                     radius_m=float(props.radius_m), floor=props.floor, ceiling=props.ceiling)


def refuse(exc: ValueError, path: str | Path, where: str) -> ZoneFileError:
    """A reader's RingError / PropertyError as the one-line ZoneFileError naming file and feature."""
    return ZoneFileError(str(exc), path=path, feature=where)


def zone_file(path: str | Path, items: Sequence[GeoPolygon | GeoCircle], inclusion: Sequence[bool]) -> ZoneFile:
    """Split ``items`` into zones and areas (inclusion)."""
    zones = tuple(it for it, inc in zip(items, inclusion) if not inc)
    areas = []
    for it, inc in zip(items, inclusion):
        if inc:
            areas.append(it.as_inscribed_polygon() if isinstance(it, GeoCircle) else it)
    return ZoneFile(path=str(path), zones=zones, areas=tuple(areas))


def read_text_file(path: str | Path, what: str) -> bytes:
    """The bytes of a zone file (bounded); ZoneFileError when it cannot be read."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ZoneFileError(f"{what} of {size} bytes is larger than the {MAX_FILE_BYTES} supported", path=p)
        return p.read_bytes()
    except FileNotFoundError:
        raise ZoneFileError("no such file", path=p) from None
    except IsADirectoryError:
        raise ZoneFileError(f"is a folder, not a {what}", path=p) from None
    except OSError as exc:
        raise ZoneFileError(f"cannot read: {exc.strerror}", path=p) from None


def read_text(path: str | Path, what: str, encoding: str = "utf-8") -> str:
    """A zone file's text (:func:`read_text_file`, decoded; ``utf-8-sig`` drops a BOM);
    ZoneFileError naming the first byte that is not UTF-8."""
    data = read_text_file(path, what)
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        raise ZoneFileError(f"not UTF-8 text (byte {exc.start})", path=path) from None
