"""What ``gcs-planner view`` shows, read from a result JSON, an export folder or a flight record.

:func:`load_view_input` dispatches on the path:

- a result JSON (``gcs-planner/result``): the plan alone;
- an export folder (``fleet.json`` + per-vehicle ``.plan`` / ``.waypoints``, or ``fleet.json``
  itself): the missions as uploaded (every item with its command) and the fences, over the source
  plan when it can be found (``fleet.json``'s ``source.path``, or ``plan_path``);
- a flight record folder: flown tracks, traffic tracks, events and ``summary.json``, over the plan
  it flew.  The record is written by ``fly`` (the record format of docs/live.md).  This reader was
  written against the layout described there before the writer existed, so it reads defensively:
  per-vehicle track CSVs with at least ``t_s, x_m, y_m, z_m`` (``plan_t_s`` is the plan clock;
  when absent, ``t_s`` is used and a note says so), the vehicle's sysid from a ``sysid`` column or
  the digits of the file name; a traffic CSV (a file name containing ``traffic``) with an id column
  and ENU or geodetic positions; events as JSON lines (``*.jsonl``; a truncated last line, as a
  crash leaves, is skipped with a note); ``summary.json`` shown as it is.

Every position is in the plan's local ENU frame [m] (x east, y north, z up above the origin's
altitude).  Unreadable inputs raise :class:`~gcs_planner.errors.PlanFileError` naming the file.
"""

from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gcs_planner.errors import GcsPlannerError, PlanFileError
from gcs_planner.plan import GeoOrigin, Plan
from gcs_planner.plan_file import FORMAT as RESULT_FORMAT
from gcs_planner.plan_file import read_json_file, read_plan

TRAFFIC_ID_COLUMNS = ("icao_address", "icao", "traffic_id", "id", "callsign")
EVENT_TIME_KEYS = ("plan_t_s", "t_s", "time_s")
EVENT_KIND_KEYS = ("kind", "event", "type", "state")
EVENT_TEXT_KEYS = ("reason", "message", "text", "statustext", "detail", "to")
PLAN_KEYS = ("result", "result_path", "plan", "plan_path", "result_json")


@dataclass(frozen=True, slots=True, kw_only=True)
class FlownTrack:
    """One vehicle's flown track.  T samples."""

    sysid: int
    name: str  # file stem
    t_s: np.ndarray  # (T,) record clock [s]
    plan_t_s: np.ndarray  # (T,) plan clock at each sample [s]
    xyz_m: np.ndarray  # (T, 3) ENU [m]
    columns: dict[str, list[str]] = field(default_factory=dict)  # other columns as text (mode, state, ...)


@dataclass(frozen=True, slots=True, kw_only=True)
class TrafficTrack:
    """One traffic target as received.  T samples."""

    ident: str  # ICAO address or callsign
    plan_t_s: np.ndarray  # (T,) plan clock [s]
    xyz_m: np.ndarray  # (T, 3) ENU [m]


@dataclass(frozen=True, slots=True, kw_only=True)
class FlightEvent:
    plan_t_s: float  # plan clock [s]
    sysid: int | None  # None for a fleet-wide event
    kind: str  # "failsafe", "replan", "state", ...
    text: str  # reason / message, one line


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionMarkers:
    """One vehicle's mission items, K positional markers."""

    sysid: int
    name: str
    xyz_m: np.ndarray  # (K, 3) ENU [m] of the positional items
    labels: tuple[str, ...]  # (K,) "seq 4 NAV_WAYPOINT ..." (non-positional items folded into the next)


@dataclass(frozen=True, slots=True, kw_only=True)
class FenceShape:
    kind: str  # "circle" or "polygon"
    exclusion: bool  # True: keep out; False: keep in
    xy_m: np.ndarray  # circle: (1, 2) centre; polygon: (V, 2) vertices [m ENU]
    radius_m: float = 0.0  # circle radius [m]
    sysids: tuple[int, ...] = ()  # vehicles carrying this fence


@dataclass(frozen=True, slots=True, kw_only=True)
class ViewInput:
    kind: str  # "result" | "export" | "record"
    path: Path
    plan: Plan | None  # None: an export folder whose source plan was not found
    origin: GeoOrigin
    tracks: tuple[FlownTrack, ...] = ()
    traffic: tuple[TrafficTrack, ...] = ()
    events: tuple[FlightEvent, ...] = ()
    missions: tuple[MissionMarkers, ...] = ()
    fences: tuple[FenceShape, ...] = ()
    summary: dict[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()  # what was skipped or assumed, shown in the page


def load_view_input(path: str | Path, plan_path: str | Path | None = None) -> ViewInput:
    """Read ``path`` (result JSON, export folder / fleet.json, or record folder); ``plan_path``
    names the plan when the folder does not lead to it."""
    path = Path(path)
    if not path.exists():
        raise PlanFileError("no such file or folder", path=path)
    if path.is_file():
        tree = read_json_file(path)
        if isinstance(tree, dict) and tree.get("format") == RESULT_FORMAT:
            plan = read_plan(path)
            return ViewInput(kind="result", path=path, plan=plan, origin=plan.origin)
        if isinstance(tree, dict) and tree.get("format") == "gcs-planner/fleet":
            return _load_export(path, plan_path)
        raise PlanFileError("neither a result JSON nor fleet.json (format key)", path=path, key="format")
    if (path / "fleet.json").is_file():
        return _load_export(path / "fleet.json", plan_path)
    if (path / "summary.json").is_file() or any(path.glob("*.csv")) or any(path.glob("*/*.csv")):
        return _load_record(path, plan_path)
    raise PlanFileError("folder holds neither fleet.json nor a flight record (summary.json, *.csv)", path=path)


# -- export folder -------------------------------------------------------------------------------


def _find_plan(candidates: list[Path], notes: list[str]) -> Plan | None:
    for p in candidates:
        if p.is_file():
            try:
                return read_plan(p)
            except GcsPlannerError as exc:
                notes.append(f"{p}: not used as the plan ({exc})")
    return None


def _load_export(manifest_path: Path, plan_path: str | Path | None) -> ViewInput:
    from gcs_planner.geo import geodetic_to_enu
    from mission_io.fleet import load_fleet_missions
    from mission_io.items import Cmd, Frame

    manifest, missions = load_fleet_missions(manifest_path)
    notes: list[str] = []
    folder = manifest_path.parent
    candidates = [Path(plan_path)] if plan_path else []
    src = manifest.source.get("path")
    if not plan_path and isinstance(src, str) and src:
        from mission_io.fleet import source_plan_path

        s = Path(src)
        candidates += [source_plan_path(manifest, manifest_path)]
        candidates += [] if s.is_absolute() else [folder.parent / s, folder / s.name, folder.parent / s.name]
    plan = _find_plan(candidates, notes)
    if plan is None:
        notes.append("source plan not found: mission items and fences only, no time slider "
                     "(pass --plan RESULT_JSON)")
    o = manifest.origin
    try:
        origin = GeoOrigin(lat_deg=float(o["lat_deg"]), lon_deg=float(o["lon_deg"]), alt_m=float(o["alt_m"]))
    except (KeyError, TypeError, ValueError):
        raise PlanFileError("origin needs lat_deg, lon_deg, alt_m", path=manifest_path, key="origin") from None
    global_frames = (int(Frame.GLOBAL), int(Frame.GLOBAL_INT))
    relative_frames = (int(Frame.GLOBAL_RELATIVE_ALT), int(Frame.GLOBAL_RELATIVE_ALT_INT))
    markers, fences = [], {}
    for m in missions:
        geo, labels, pending = [], [], []
        for it in m.body_items:
            name = Cmd(it.command).name if it.command in Cmd._value2member_map_ else str(it.command)
            text = f"seq {it.seq} {name} ({it.command})"
            if it.frame == int(Frame.MISSION) or (it.x == 0 and it.y == 0):
                if it.command == int(Cmd.DO_CHANGE_SPEED):
                    text += f" {it.param2:g} m/s"
                pending.append(text)
                continue
            if it.frame in global_frames:
                amsl, ref = it.z, "AMSL"
            elif it.frame in relative_frames:
                amsl, ref = m.home.alt_amsl_m + it.z, "above home"
            else:  # terrain frames: the ground under the item is not known here
                amsl, ref = m.home.alt_amsl_m + it.z, "above terrain (drawn above home)"
            geo.append((it.lat_deg, it.lon_deg, amsl))
            labels.append("<br>".join(pending + [f"{text}, alt {it.z:.1f} m {ref}"]))
            pending = []
        if pending and labels:  # trailing non-positional items (e.g. RETURN_TO_LAUNCH): on the last marker
            labels[-1] = "<br>".join([labels[-1]] + pending)
        xyz = geodetic_to_enu(np.asarray(geo, dtype=float).reshape(-1, 3), origin)
        markers.append(MissionMarkers(sysid=m.sysid, name=m.name or f"uav{m.sysid}", xyz_m=xyz, labels=tuple(labels)))
        _collect_fences(m, origin, fences)
    return ViewInput(kind="export", path=manifest_path.parent, plan=plan, origin=plan.origin if plan else origin,
                     missions=tuple(markers), fences=tuple(fences.values()), notes=tuple(notes))


def _collect_fences(m, origin: GeoOrigin, fences: dict) -> None:
    """Circles (5003/5004) and polygons (5001/5002, param1 vertices each) of one vehicle's fence,
    merged into ``fences`` (the same shape on several vehicles is drawn once)."""
    from gcs_planner.geo import geodetic_to_enu

    items = list(m.fence_items)
    i = 0
    while i < len(items):
        it = items[i]
        if it.command in (5003, 5004):
            xy = geodetic_to_enu(np.array([[it.lat_deg, it.lon_deg, origin.alt_m]]), origin)[:, :2]
            key = ("circle", it.x, it.y, round(it.param1, 3), it.command)
            shape = FenceShape(kind="circle", exclusion=it.command == 5004, xy_m=xy, radius_m=float(it.param1))
            i += 1
        elif it.command in (5001, 5002):
            n = max(int(it.param1) if math.isfinite(it.param1) else 0, 1)
            vs = items[i:i + n]
            xy = geodetic_to_enu(np.array([[v.lat_deg, v.lon_deg, origin.alt_m] for v in vs]), origin)[:, :2]
            key = ("polygon", tuple((v.x, v.y) for v in vs), it.command)
            shape = FenceShape(kind="polygon", exclusion=it.command == 5002, xy_m=xy)
            i += n
        else:
            i += 1
            continue
        old = fences.get(key)
        sysids = (old.sysids if old else ()) + (m.sysid,)
        fences[key] = FenceShape(kind=shape.kind, exclusion=shape.exclusion, xy_m=shape.xy_m,
                                 radius_m=shape.radius_m, sysids=sysids)


# -- flight record ------------------------------------------------------------------------------


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if r]
    except OSError as exc:
        raise PlanFileError(f"cannot read: {exc.strerror}", path=path) from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise PlanFileError(f"not a CSV text file: {exc}", path=path) from None
    if not rows:
        return [], []
    return [h.strip() for h in rows[0]], rows[1:]


def _numeric(header: list[str], rows: list[list[str]], name: str) -> np.ndarray | None:
    """Column ``name`` as floats (a short last row, as a crash leaves, is dropped before this)."""
    if name not in header:
        return None
    j = header.index(name)
    out = np.empty(len(rows))
    for i, r in enumerate(rows):
        try:
            out[i] = float(r[j]) if r[j].strip() else math.nan
        except ValueError:
            out[i] = math.nan
    return out


def _positions(header, rows, origin: GeoOrigin, path: Path) -> np.ndarray:
    """(T, 3) ENU [m] from ``x_m, y_m, z_m``; rows without them (or files without those columns)
    from ``lat_deg, lon_deg, alt_amsl_m`` through the plan's origin; NaN where neither is given."""
    cols = [_numeric(header, rows, c) for c in ("x_m", "y_m", "z_m")]
    geo = [_numeric(header, rows, c) for c in ("lat_deg", "lon_deg", "alt_amsl_m")]
    have_enu, have_geo = all(c is not None for c in cols), all(c is not None for c in geo)
    if not have_enu and not have_geo:
        raise PlanFileError("needs columns x_m, y_m, z_m (or lat_deg, lon_deg, alt_amsl_m)", path=path)
    out = np.stack(cols, axis=1) if have_enu else np.full((len(rows), 3), np.nan)
    if have_geo:
        from gcs_planner.geo import geodetic_to_enu

        g = np.stack(geo, axis=1)
        fill = ~np.all(np.isfinite(out), axis=1) & np.all(np.isfinite(g), axis=1)
        if np.any(fill):
            out[fill] = geodetic_to_enu(g[fill], origin)
    return out


def _complete_rows(header: list[str], rows: list[list[str]], path: Path, notes: list[str]) -> list[list[str]]:
    good = [r for r in rows if len(r) >= len(header)]
    if len(good) < len(rows):
        notes.append(f"{path.name}: {len(rows) - len(good)} incomplete row(s) skipped")
    return good


def _sysid_of(path: Path, header: list[str], rows: list[list[str]]) -> int | None:
    if "sysid" in header and rows:
        try:
            return int(float(rows[0][header.index("sysid")]))
        except ValueError:
            pass
    digits = re.findall(r"\d+", path.stem)
    return int(digits[-1]) if digits else None


def _load_record(folder: Path, plan_path: str | Path | None) -> ViewInput:
    notes: list[str] = []
    summary: dict[str, Any] = {}
    if (folder / "summary.json").is_file():
        s = read_json_file(folder / "summary.json")
        summary = s if isinstance(s, dict) else {"summary": s}
    candidates = [Path(plan_path)] if plan_path else []
    for key in PLAN_KEYS:
        v = summary.get(key)
        if isinstance(v, str) and v:
            p = Path(v)
            candidates += [p] if p.is_absolute() else [folder / p, Path.cwd() / p, folder.parent / p]
    for p in sorted(folder.glob("*.json")):
        if p.name != "summary.json":
            try:
                tree = read_json_file(p)
            except PlanFileError:
                continue
            if isinstance(tree, dict) and tree.get("format") == RESULT_FORMAT:
                candidates.append(p)
    plan = _find_plan(candidates, notes)
    if plan is None:
        raise PlanFileError("no plan found for this record (no result JSON in the folder or named in "
                            "summary.json); pass --plan RESULT_JSON", path=folder)
    tracks, traffic = [], []
    for path in sorted(list(folder.glob("*.csv")) + list(folder.glob("*/*.csv"))):
        header, rows = _read_csv(path)
        if not header:
            notes.append(f"{path.name}: empty, skipped")
            continue
        rows = _complete_rows(header, rows, path, notes)
        if "traffic" in path.name.lower():
            traffic += _traffic_tracks(path, header, rows, plan.origin)
            continue
        t = _numeric(header, rows, "t_s")
        if t is None:
            notes.append(f"{path.name}: no t_s column, skipped")
            continue
        sysid = _sysid_of(path, header, rows)
        if sysid is None:
            notes.append(f"{path.name}: no sysid (column or digits in the name), skipped")
            continue
        plan_t = _numeric(header, rows, "plan_t_s")
        if plan_t is None:
            notes.append(f"{path.name}: no plan_t_s column, t_s used as the plan clock")
            plan_t = t
        xyz = _positions(header, rows, plan.origin, path)
        ok = np.isfinite(plan_t) & np.all(np.isfinite(xyz), axis=1)
        text = {h: [r[j] for r, k in zip(rows, ok) if k] for j, h in enumerate(header)
                if h not in ("t_s", "plan_t_s", "x_m", "y_m", "z_m")}
        tracks.append(FlownTrack(sysid=sysid, name=path.stem, t_s=t[ok], plan_t_s=plan_t[ok], xyz_m=xyz[ok],
                                 columns=text))
    events = []
    for path in sorted(folder.glob("*.jsonl")):
        events += _read_events(path, notes)
    return ViewInput(kind="record", path=folder, plan=plan, origin=plan.origin, tracks=tuple(tracks),
                     traffic=tuple(traffic), events=tuple(sorted(events, key=lambda e: e.plan_t_s)),
                     summary=summary, notes=tuple(notes))


def _traffic_tracks(path: Path, header, rows, origin: GeoOrigin) -> list[TrafficTrack]:
    t = _numeric(header, rows, "plan_t_s")
    if t is None:
        t = _numeric(header, rows, "t_s")
    if t is None:
        raise PlanFileError("traffic needs a plan_t_s or t_s column", path=path)
    xyz = _positions(header, rows, origin, path)
    id_col = next((c for c in TRAFFIC_ID_COLUMNS if c in header), None)
    ids = [r[header.index(id_col)] for r in rows] if id_col else [path.stem] * len(rows)
    out = []
    for ident in dict.fromkeys(ids):
        sel = np.array([i == ident for i in ids]) & np.isfinite(t) & np.all(np.isfinite(xyz), axis=1)
        order = np.argsort(t[sel], kind="stable")
        out.append(TrafficTrack(ident=str(ident), plan_t_s=t[sel][order], xyz_m=xyz[sel][order]))
    return out


def _read_events(path: Path, notes: list[str]) -> list[FlightEvent]:
    out = []
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise PlanFileError(f"cannot read events: {exc}", path=path) from None
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            ev = json.loads(line)
        except json.JSONDecodeError:
            notes.append(f"{path.name}: line {n} is not JSON, skipped")
            continue
        if not isinstance(ev, dict):
            continue
        t = next((ev[k] for k in EVENT_TIME_KEYS if isinstance(ev.get(k), (int, float))), None)
        if t is None:
            notes.append(f"{path.name}: line {n} has no time, skipped")
            continue
        sysid = ev.get("sysid")
        kind = next((str(ev[k]) for k in EVENT_KIND_KEYS if ev.get(k) is not None), "event")
        text = next((str(ev[k]) for k in EVENT_TEXT_KEYS if ev.get(k) is not None), "")
        out.append(FlightEvent(plan_t_s=float(t), sysid=int(sysid) if isinstance(sysid, int) else None,
                               kind=kind, text=text))
    return out


def node_lags_s(plan: Plan, track: FlownTrack, vehicle: int, reach_m: float | None = None) -> np.ndarray:
    """(N,) lag behind the plan at each node [s]: the plan clock when the flown track came closest
    to node k (searching forward from node k-1's sample; at the start node, the last sample there,
    i.e. the departure) minus the node's time ``times_s[k]``.  A node the track never came within
    ``reach_m`` of (default: 20 % of the vehicle's median leg, at least 10 m) is NaN, as is every
    node after it."""
    out = np.full(len(plan.times_s), np.nan)
    if len(track.plan_t_s) == 0:
        return out
    wp = plan.waypoints_m[vehicle]
    if reach_m is None:
        legs = np.linalg.norm(np.diff(wp, axis=0), axis=1)
        reach_m = max(10.0, 0.2 * float(np.median(legs[legs > 0])) if np.any(legs > 0) else 10.0)
    i0 = 0
    for k, p in enumerate(wp):
        d = np.linalg.norm(track.xyz_m[i0:] - p, axis=1)
        if len(d) == 0:
            break
        j = len(d) - 1 - int(np.argmin(d[::-1])) if k == 0 else int(np.argmin(d))
        if d[j] > reach_m:
            break
        out[k] = track.plan_t_s[i0 + j] - plan.times_s[k]
        i0 += j
    return out
