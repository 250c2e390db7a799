"""QGC WPL 110 (``.waypoints``): the text format of Mission Planner, MAVProxy and pymavlink.

::

    QGC WPL 110
    <seq>\\t<current>\\t<frame>\\t<command>\\t<p1>\\t<p2>\\t<p3>\\t<p4>\\t<lat>\\t<lon>\\t<alt>\\t<autocontinue>

What we write (``docs/formats.md``): header exactly ``QGC WPL 110``, LF endings, exactly 12 TAB
fields, integers in the integer columns (seq, current, frame, command, autocontinue), lat/lon in
degrees with 8 decimals (exact for degE7 integers), params and altitude as shortest exact decimals,
NaN written as 0.  The lat/lon columns hold param5/param6: degrees in global frames, metres in
local frames, the raw integer otherwise (MISSION_ITEM_INT's x/y encoding).

* Mission files: row 0 is home (``0 1 0 16 0 0 0 0 lat lon home_amsl 1``) on every flavour, the
  mission rows follow from seq 1.  Reading a mission file for PX4 drops that row (home goes to
  :class:`HomePosition`), for ArduPilot it becomes the home item at seq 0.
* Fence (``uavN.fence.waypoints``) and rally (``uavN.rally.waypoints``) files: no home row, items
  from seq 0, as MAVProxy's ``fence save`` / ``rally save`` write them.

The reader is lenient where third-party writers differ (CRLF from Mission Planner on Windows,
trailing whitespace, ``#`` comments and blank lines, 6-decimal ``%f`` floats and ``nan`` from
MAVProxy, space separation) and strict where the content would be misread: a wrong header, a
wrong field count, a non-integer in an integer column, an unparsable number or a seq out of order
raise :class:`MissionFormatError` naming the file and line.
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from gcs_planner.errors import MissionFormatError
from mission_io.items import Autopilot, Cmd, MissionItem, MissionType
from mission_io.mission import (
    GLOBAL_FRAMES, HomePosition, VehicleMission, build_items, params_to_xy, parse_flavour, renumber, xy_scale,
)

log = logging.getLogger(__name__)

HEADER = "QGC WPL 110"
N_FIELDS = 12
INT_COLUMNS = (0, 1, 2, 3, 11)  # seq, current, frame, command, autocontinue
FENCE_COMMANDS = frozenset({5000, 5001, 5002, 5003, 5004})
RALLY_COMMANDS = frozenset({int(Cmd.NAV_RALLY_POINT)})
COLUMN_NAMES = ("seq", "current", "frame", "command", "param1", "param2", "param3", "param4",
                "lat", "lon", "alt", "autocontinue")
_INT_RE = re.compile(r"[+-]?\d+\Z")


def fmt_float(v: float) -> str:
    """Shortest exact positional decimal (no exponent); NaN -> ``0`` (WPL has no NaN)."""
    v = float(v)
    if math.isnan(v):
        return "0.0"
    if math.isinf(v):
        raise MissionFormatError(f"cannot write an infinite value {v}")
    return np.format_float_positional(v, unique=True, trim="0")


def fmt_xy(frame: int, v: int) -> str:
    """MISSION_ITEM_INT x or y -> the lat/lon column: degrees (global frames), metres (local) or the
    raw integer, with 8 decimals (exact: reading back, scaling and rounding gives ``v``)."""
    return f"{int(v) / xy_scale(frame):.8f}"


def format_row(it: MissionItem, *, seq: int | None = None, current: int | None = None) -> str:
    """One WPL line (no newline) for ``it``; ``seq`` / ``current`` override the item's."""
    fields = [
        str(int(it.seq if seq is None else seq)),
        str(int(it.current if current is None else current)),
        str(int(it.frame)),
        str(int(it.command)),
        fmt_float(it.param1), fmt_float(it.param2), fmt_float(it.param3), fmt_float(it.param4),
        fmt_xy(it.frame, it.x), fmt_xy(it.frame, it.y),
        fmt_float(it.z),
        str(int(bool(it.autocontinue))),
    ]
    return "\t".join(fields)


def format_rows(rows: Iterable[str]) -> str:
    return HEADER + "\n" + "".join(r + "\n" for r in rows)


def home_row(home: HomePosition) -> str:
    """Row 0 of a mission file: ``0 1 0 16 0 0 0 0 lat lon home_amsl 1``."""
    return format_row(home.as_item(), seq=0, current=1)


def mission_to_wpl(m: VehicleMission) -> str:
    """The mission file text: home row 0, then the mission rows from seq 1 (any flavour)."""
    rows = [home_row(m.home)]
    rows += [format_row(it, seq=k, current=0) for k, it in enumerate(m.body_items, start=1)]
    return format_rows(rows)


def items_to_wpl(items: Sequence[MissionItem]) -> str:
    """A fence or rally file: items from seq 0, no home row."""
    return format_rows(format_row(it, seq=k, current=0) for k, it in enumerate(items))


# ----------------------------------------------------------------------------------------------
# reading


@dataclass(frozen=True, slots=True, kw_only=True)
class WplRow:
    """One parsed line: the item (mission_type MISSION until classified) and its 1-based line."""

    line: int  # 1-based line number in the file
    item: MissionItem


def _float(tok: str, path, lineno: int, col: int, *, allow_nan: bool) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise MissionFormatError(
            f"column {col + 1} ({COLUMN_NAMES[col]}): not a number: {tok!r}", path=path, line=lineno
        ) from None
    if math.isinf(v) or (math.isnan(v) and not allow_nan):
        raise MissionFormatError(
            f"column {col + 1} ({COLUMN_NAMES[col]}): {tok!r} is not a finite number", path=path, line=lineno
        )
    return v


def parse_wpl_rows(text: str, path: str | Path | None = None, *, strict: bool = False) -> list[WplRow]:
    """Parse WPL 110 text into rows; raises :class:`MissionFormatError` (path, line).

    ``strict=False`` (reading): CRLF, trailing whitespace, blank and ``#`` lines, space separation
    and ``nan`` are accepted.  ``strict=True`` (validating what we write): QGC's rules: exact
    header, LF only, exactly 12 TAB fields per line, no blank or comment lines, no NaN, lat/lon with
    at least 8 decimals, seq 0..n-1.
    """
    if strict:
        if "\r" in text:
            raise MissionFormatError("CR line ending (QGC WPL must use LF)", path=path,
                                     line=1 + text[: text.index("\r")].count("\n"))
        if text and not text.endswith("\n"):
            raise MissionFormatError("last line does not end with LF", path=path, line=text.count("\n") + 1)
        lines = text.split("\n")[:-1] if text else []
    else:
        lines = text.lstrip("\ufeff").splitlines()
    if not lines:
        raise MissionFormatError("empty file (want header 'QGC WPL 110')", path=path, line=1)
    head = lines[0] if strict else lines[0].strip()
    if head != HEADER:
        if head.strip() in ("QGC WPL 100", "QGC WPL PB 110"):
            raise MissionFormatError(f"unsupported WPL version {head.strip()!r} (want {HEADER!r})", path=path, line=1)
        raise MissionFormatError(f"bad header {head!r} (want {HEADER!r})", path=path, line=1)
    rows: list[WplRow] = []
    for lineno, raw in enumerate(lines[1:], start=2):
        if strict:
            if raw.strip() == "" or raw.startswith("#"):
                raise MissionFormatError("blank or comment line (QGC rejects the file)", path=path, line=lineno)
            fields = raw.split("\t")
        else:
            s = raw.strip()
            if not s or s.startswith("#"):
                continue
            fields = s.split("\t") if s.count("\t") == N_FIELDS - 1 else s.split()
            fields = [f.strip() for f in fields]
        if len(fields) != N_FIELDS:
            raise MissionFormatError(
                f"wrong field count: {len(fields)} fields, want {N_FIELDS} TAB-separated", path=path, line=lineno
            )
        ints = {}
        for col in INT_COLUMNS:
            tok = fields[col]
            if not _INT_RE.match(tok):
                raise MissionFormatError(
                    f"column {col + 1} ({COLUMN_NAMES[col]}): non-integer {tok!r} in an integer column",
                    path=path, line=lineno,
                )
            ints[col] = int(tok)
        if not (0 <= ints[2] <= 255 and 0 <= ints[3] <= 65535 and ints[1] in (0, 1) and ints[11] in (0, 1)):
            raise MissionFormatError(
                "out-of-range frame, command, current or autocontinue", path=path, line=lineno
            )
        vals = [_float(fields[c], path, lineno, c, allow_nan=not strict) for c in range(4, 11)]
        if strict:
            for c in (8, 9):
                dec = fields[c].partition(".")[2]
                if len(dec) < 8:
                    raise MissionFormatError(
                        f"column {c + 1} ({COLUMN_NAMES[c]}): {fields[c]!r} has fewer than 8 decimals",
                        path=path, line=lineno,
                    )
        lat, lon = (0.0 if math.isnan(v) else v for v in vals[4:6])
        if ints[2] in GLOBAL_FRAMES and not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise MissionFormatError(f"lat/lon out of range: {lat}, {lon}", path=path, line=lineno)
        x, y = params_to_xy(ints[2], lat, lon)
        if not all(-2**31 <= v < 2**31 for v in (x, y)):
            raise MissionFormatError(f"x/y out of the int32 range: {lat}, {lon}", path=path, line=lineno)
        item = MissionItem(
            seq=ints[0], current=ints[1], frame=ints[2], command=ints[3], autocontinue=ints[11],
            param1=vals[0], param2=vals[1], param3=vals[2], param4=vals[3],
            x=x, y=y, z=0.0 if math.isnan(vals[6]) else vals[6],
        )
        rows.append(WplRow(line=lineno, item=item))
    if rows:
        first = rows[0].item.seq
        allowed = (0,) if strict else (0, 1)
        if first not in allowed:
            raise MissionFormatError(f"first seq is {first}, want {' or '.join(map(str, allowed))}", path=path,
                                     line=rows[0].line)
        for k, r in enumerate(rows):
            if r.item.seq != first + k:
                raise MissionFormatError(f"seq {r.item.seq} out of order (want {first + k})", path=path, line=r.line)
    return rows


def classify(items: Sequence[MissionItem]) -> MissionType:
    """Mission type of a file from its commands: all fence commands -> FENCE, all rally -> RALLY."""
    cmds = {int(it.command) for it in items}
    if cmds and cmds <= FENCE_COMMANDS:
        return MissionType.FENCE
    if cmds and cmds <= RALLY_COMMANDS:
        return MissionType.RALLY
    return MissionType.MISSION


@dataclass(frozen=True, slots=True, kw_only=True)
class WplFile:
    """A parsed WPL file: its mission type, the home row (mission files) and the other items."""

    mission_type: MissionType
    home: HomePosition | None  # row 0 of a mission file, None for fence/rally files
    items: tuple[MissionItem, ...]  # the remaining rows, renumbered from 0, with ``mission_type``


def parse_wpl(text: str, path: str | Path | None = None, *, mission_type: MissionType | None = None) -> WplFile:
    """Parse WPL text; ``mission_type=None`` infers it from the commands (see :func:`classify`).

    A mission file's row 0 is home when it is a NAV_WAYPOINT (or command 0, Mission Planner's old
    home row); otherwise the file has no home row (``home=None``)."""
    rows = parse_wpl_rows(text, path)
    items = [r.item for r in rows]
    mtype = classify(items) if mission_type is None else MissionType(mission_type)
    home = None
    if mtype is MissionType.MISSION and items and items[0].seq == 0 and items[0].command in (0, int(Cmd.NAV_WAYPOINT)):
        h = items.pop(0)
        try:
            home = HomePosition(lat_deg=h.lat_deg, lon_deg=h.lon_deg, alt_amsl_m=h.z)
        except MissionFormatError as exc:
            raise MissionFormatError(f"home row: {exc}", path=path, line=rows[0].line) from None
    return WplFile(mission_type=mtype, home=home, items=renumber(items, mtype))


def read_wpl(path: str | Path, *, mission_type: MissionType | None = None) -> WplFile:
    """Read a ``.waypoints`` file (see :func:`parse_wpl`)."""
    return parse_wpl(read_text(path), path, mission_type=mission_type)


def read_text(path: str | Path) -> str:
    path = Path(path)
    try:
        return path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise MissionFormatError("no such file", path=path) from None
    except UnicodeDecodeError as exc:
        raise MissionFormatError(f"not UTF-8 text (byte {exc.start})", path=path) from None
    except OSError as exc:
        raise MissionFormatError(f"cannot read: {exc.strerror}", path=path) from None


def wpl_to_mission(
    mission: WplFile,
    *,
    flavour: Autopilot | str = Autopilot.PX4,
    sysid: int = 1,
    fence: WplFile | None = None,
    rally: WplFile | None = None,
    name: str = "",
    path: str | Path | None = None,
    **kw,
) -> VehicleMission:
    """Build a :class:`VehicleMission` from a mission WPL (+ optional fence / rally files).

    Without a home row, home is the first positional item's lat/lon at 0 m AMSL (logged)."""
    flav = parse_flavour(flavour)
    if mission.mission_type is not MissionType.MISSION:
        raise MissionFormatError(f"not a mission file (it holds {mission.mission_type.label} items)", path=path)
    home = mission.home
    if home is None:
        pos = next((it for it in mission.items if it.frame in GLOBAL_FRAMES and (it.x or it.y)), None)
        if pos is None:
            raise MissionFormatError("no home row and no positional item to place home", path=path)
        log.warning("%s: no home row; using the first positional item as home at 0 m AMSL", path or "<string>")
        home = HomePosition(lat_deg=pos.lat_deg, lon_deg=pos.lon_deg, alt_amsl_m=0.0)
    for label, f, want in (("fence", fence, MissionType.FENCE), ("rally", rally, MissionType.RALLY)):
        if f is not None and f.items and f.mission_type is not want:
            raise MissionFormatError(f"{label} file holds {f.mission_type.label} items", path=path)
    return VehicleMission(
        sysid=sysid, flavour=flav, home=home,
        items=build_items([replace_current(it) for it in mission.items], flav, home),
        fence_items=renumber(fence.items, MissionType.FENCE) if fence else (),
        rally_items=renumber(rally.items, MissionType.RALLY) if rally else (),
        name=name, **kw,
    )


def replace_current(it: MissionItem) -> MissionItem:
    """The item with ``current`` = 0 (files mark current rows; missions we hold never do)."""
    return it if it.current == 0 else replace(it, current=0)


def read_wpl_mission(
    path: str | Path,
    *,
    flavour: Autopilot | str = Autopilot.PX4,
    sysid: int = 1,
    fence_path: str | Path | None = None,
    rally_path: str | Path | None = None,
    **kw,
) -> VehicleMission:
    """Read ``uavN.waypoints`` (and optionally its fence / rally files) into a VehicleMission."""
    mission = read_wpl(path, mission_type=MissionType.MISSION)
    fence = read_wpl(fence_path, mission_type=MissionType.FENCE) if fence_path else None
    rally = read_wpl(rally_path, mission_type=MissionType.RALLY) if rally_path else None
    return wpl_to_mission(mission, flavour=flavour, sysid=sysid, fence=fence, rally=rally, path=path, **kw)

