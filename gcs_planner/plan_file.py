"""Read and write the result JSON (``out/result.json``) that carries a :class:`Plan`.

Layout (format ``gcs-planner/result`` version 1)::

    {"format": "gcs-planner/result", "version": 1,
     "plan": {scenario_name, origin{lat_deg,lon_deg,alt_m}, times_s[N], nfz[...], polygons[...], area_m,
              safety_distance_m,
              speed_min_mps, speed_max_mps, sysids, algorithm, algorithm_params, seed, n_agents,
              n_iter, nfev, runtime_s, fitness, costs, metrics, convergence_best, convergence_mean,
              success, message, scenario},
     "vehicles": [{"index": i, "sysid": s,
                   "waypoints_m": [[x, y, z], ...],               # local ENU [m]
                   "waypoints_geo": [[lat_deg, lon_deg, alt_amsl_m], ...]}]}

``polygons``: ``[{"outer_m": [[x, y], ...], "holes_m": [[[x, y], ...], ...], "floor_m": null | z,
"ceiling_m": z, "name": "..."}]`` (ENU [m], the prisms of :class:`PolygonZoneM`); ``area_m``:
``[[x, y], ...]`` the operating area ([] = none).  Files written before polygon zones existed have
neither key and read as none.

Writing is atomic (temp file + rename).  Reading rejects malformed files with a
:class:`PlanFileError` naming the file and the key.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

from gcs_planner.errors import PlanFileError
from gcs_planner.plan import GeoOrigin, NoFlyZoneM, Plan, PolygonZoneM, clean_ring, rings_problem

FORMAT = "gcs-planner/result"
VERSION = 1


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically: a temp file in the same folder (mode 0666 & ~umask),
    fsync, rename.  On any failure the temp file is removed and ``path`` is untouched."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual mode
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8, newlines as given) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def json_ready(obj: Any) -> Any:
    """A tree made JSON-ready: numpy -> plain Python, NaN/inf -> None (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def plan_to_dict(plan: Plan, geodetic: Callable[[np.ndarray], np.ndarray] | None = None) -> dict:
    """The JSON tree of a plan.  ``geodetic`` maps (K, 3) ENU [m] -> (K, 3) lat, lon, alt AMSL;
    by default :func:`gcs_planner.geo.enu_to_geodetic` with the plan's origin."""
    if geodetic is None:
        from gcs_planner.geo import enu_to_geodetic

        def geodetic(p: np.ndarray) -> np.ndarray:
            return enu_to_geodetic(p, plan.origin)

    head = {
        "scenario_name": plan.scenario_name,
        "origin": {"lat_deg": plan.origin.lat_deg, "lon_deg": plan.origin.lon_deg, "alt_m": plan.origin.alt_m},
        "times_s": plan.times_s,
        "nfz": [
            {"x_m": z.x_m, "y_m": z.y_m, "radius_m": z.radius_m, "height_m": z.height_m} for z in plan.nfz
        ],
        "polygons": [polygon_to_dict(z) for z in plan.polygons],
        "area_m": [list(p) for p in plan.area_m],
        "safety_distance_m": plan.safety_distance_m,
        "speed_min_mps": plan.speed_min_mps,
        "speed_max_mps": plan.speed_max_mps,
        "sysids": list(plan.vehicle_sysids),
        "algorithm": plan.algorithm,
        "algorithm_params": plan.algorithm_params,
        "seed": plan.seed,
        "n_agents": plan.n_agents,
        "n_iter": plan.n_iter,
        "nfev": plan.nfev,
        "runtime_s": plan.runtime_s,
        "fitness": plan.fitness,
        "costs": plan.costs,
        "metrics": plan.metrics,
        "convergence_best": plan.convergence_best,
        "convergence_mean": plan.convergence_mean,
        "success": plan.success,
        "message": plan.message,
        "scenario": plan.scenario,
    }
    vehicles = []
    for i, sysid in enumerate(plan.vehicle_sysids):
        wp = plan.waypoints_m[i]
        vehicles.append(
            {"index": i, "sysid": sysid, "waypoints_m": wp, "waypoints_geo": geodetic(wp)}
        )
    return json_ready({"format": FORMAT, "version": VERSION, "plan": head, "vehicles": vehicles})


def polygon_to_dict(zone: PolygonZoneM) -> dict[str, Any]:
    """The JSON tree of one polygon zone (the ``polygons`` entries of result.json)."""
    return {"outer_m": [list(p) for p in zone.outer_m], "holes_m": [[list(p) for p in h] for h in zone.holes_m],
            "floor_m": zone.floor_m, "ceiling_m": zone.ceiling_m, "name": zone.name}


def polygon_from_dict(tree: Any, path: str | Path = "<dict>", key: str = "polygons[0]") -> PolygonZoneM:
    """Inverse of :func:`polygon_to_dict`, topology checked (:func:`gcs_planner.plan.rings_problem`);
    a :class:`PlanFileError` names ``key`` and what is wrong."""
    path = Path(path)
    if not isinstance(tree, dict):
        raise PlanFileError("expected an object", path=path, key=key)
    extra = sorted(set(tree) - {"outer_m", "holes_m", "floor_m", "ceiling_m", "name"})
    if extra:
        raise PlanFileError(f"unknown key {extra[0]!r}", path=path, key=key)
    try:
        zone = PolygonZoneM(
            outer_m=_get(tree, "outer_m", list, path, f"{key}."),
            holes_m=tuple(_get(tree, "holes_m", list, path, f"{key}.", [])),
            floor_m=_get(tree, "floor_m", float, path, f"{key}.", None),
            ceiling_m=_get(tree, "ceiling_m", float, path, f"{key}."),
            name=_get(tree, "name", str, path, f"{key}.", ""),
        )
    except PlanFileError as exc:
        if exc.path is not None:
            raise
        raise PlanFileError(str(exc).removeprefix("polygons: "), path=path, key=key) from None
    problem = rings_problem(zone.rings())
    if problem:
        raise PlanFileError(problem, path=path, key=key)
    return zone


def write_plan(plan: Plan, path: str | Path) -> Path:
    """Write the result JSON atomically; returns the path."""
    text = json.dumps(plan_to_dict(plan), indent=1, allow_nan=False)
    atomic_write_text(path, text + "\n")
    return Path(path)


def _get(tree: dict, key: str, kind: type | tuple[type, ...], path: Path, where: str, default: Any = ...):
    if key not in tree:
        if default is not ...:
            return default
        raise PlanFileError("missing", path=path, key=f"{where}{key}")
    val = tree[key]
    if val is None and default is not ...:
        return default
    if kind is float and isinstance(val, int) and not isinstance(val, bool):
        val = float(val)
    if not isinstance(val, kind) or (kind in (int, float) and isinstance(val, bool)):
        raise PlanFileError(
            f"expected {getattr(kind, '__name__', kind)}, got {type(val).__name__}", path=path, key=f"{where}{key}"
        )
    return val


def _num(v: Any) -> float:
    return float("nan") if v is None else float(v)


def plan_from_dict(tree: Any, path: str | Path = "<dict>") -> Plan:
    """Inverse of :func:`plan_to_dict`; raises :class:`PlanFileError` naming the bad key."""
    path = Path(path)
    if not isinstance(tree, dict):
        raise PlanFileError("top level must be a JSON object", path=path)
    if tree.get("format") != FORMAT:
        raise PlanFileError(f"not a gcs-planner result (format != {FORMAT!r})", path=path, key="format")
    if tree.get("version") != VERSION:
        raise PlanFileError(f"unsupported version {tree.get('version')!r} (want {VERSION})", path=path, key="version")
    head = _get(tree, "plan", dict, path, "")
    veh = _get(tree, "vehicles", list, path, "")
    if not veh:
        raise PlanFileError("no vehicles", path=path, key="vehicles")
    try:
        wps = []
        for i, v in enumerate(veh):
            if not isinstance(v, dict):
                raise PlanFileError("expected an object", path=path, key=f"vehicles[{i}]")
            arr = np.asarray(_get(v, "waypoints_m", list, path, f"vehicles[{i}]."), dtype=float)
            if arr.ndim != 2 or arr.shape[1] != 3:
                raise PlanFileError("expected a list of [x, y, z]", path=path, key=f"vehicles[{i}].waypoints_m")
            wps.append(arr)
        if len({w.shape for w in wps}) != 1:
            raise PlanFileError("every vehicle needs the same number of nodes", path=path, key="vehicles")
        o = _get(head, "origin", dict, path, "plan.")
        origin = GeoOrigin(
            lat_deg=_get(o, "lat_deg", float, path, "plan.origin."),
            lon_deg=_get(o, "lon_deg", float, path, "plan.origin."),
            alt_m=_get(o, "alt_m", float, path, "plan.origin."),
        )
        nfz = tuple(
            NoFlyZoneM(
                x_m=_get(z, "x_m", float, path, f"plan.nfz[{k}]."),
                y_m=_get(z, "y_m", float, path, f"plan.nfz[{k}]."),
                radius_m=_get(z, "radius_m", float, path, f"plan.nfz[{k}]."),
                height_m=_get(z, "height_m", float, path, f"plan.nfz[{k}]."),
            )
            for k, z in enumerate(_get(head, "nfz", list, path, "plan.", []))
        )
        polygons = tuple(polygon_from_dict(z, path, f"plan.polygons[{k}]")
                         for k, z in enumerate(_get(head, "polygons", list, path, "plan.", [])))
        area = _get(head, "area_m", list, path, "plan.", [])
        if area:
            try:
                area = clean_ring(area)
            except ValueError as exc:
                raise PlanFileError(str(exc), path=path, key="plan.area_m") from None
            problem = rings_problem((area,))
            if problem:
                raise PlanFileError(problem.replace("the outer ring", "the area"), path=path, key="plan.area_m")
        return Plan(
            scenario_name=_get(head, "scenario_name", str, path, "plan."),
            origin=origin,
            waypoints_m=np.stack(wps),
            times_s=np.asarray(_get(head, "times_s", list, path, "plan."), dtype=float),
            nfz=nfz,
            polygons=polygons,
            area_m=tuple(area),
            safety_distance_m=_get(head, "safety_distance_m", float, path, "plan.", 0.0),
            speed_min_mps=_get(head, "speed_min_mps", float, path, "plan.", 0.0),
            speed_max_mps=_get(head, "speed_max_mps", float, path, "plan.", 0.0),
            sysids=tuple(int(s) for s in _get(head, "sysids", list, path, "plan.", [])),
            algorithm=_get(head, "algorithm", str, path, "plan.", ""),
            algorithm_params=_get(head, "algorithm_params", dict, path, "plan.", {}),
            seed=_get(head, "seed", int, path, "plan.", None),
            n_agents=_get(head, "n_agents", int, path, "plan.", 0),
            n_iter=_get(head, "n_iter", int, path, "plan.", 0),
            nfev=_get(head, "nfev", int, path, "plan.", 0),
            runtime_s=_get(head, "runtime_s", float, path, "plan.", 0.0),
            fitness=_num(head.get("fitness")),
            costs={k: _num(v) for k, v in _get(head, "costs", dict, path, "plan.", {}).items()},
            metrics=_get(head, "metrics", dict, path, "plan.", {}),
            convergence_best=np.asarray([_num(v) for v in _get(head, "convergence_best", list, path, "plan.", [])]),
            convergence_mean=np.asarray([_num(v) for v in _get(head, "convergence_mean", list, path, "plan.", [])]),
            success=_get(head, "success", bool, path, "plan.", True),
            message=_get(head, "message", str, path, "plan.", ""),
            scenario=_get(head, "scenario", dict, path, "plan.", {}),
        )
    except (TypeError, ValueError, OverflowError) as exc:
        raise PlanFileError(f"malformed value: {exc}", path=path) from None
    except PlanFileError as exc:  # raised by Plan itself, which does not know the file
        if exc.path is not None:
            raise
        raise PlanFileError(str(exc), path=path) from None


def read_json_file(path: str | Path) -> Any:
    """Parse a JSON file; a missing, unreadable or invalid file is a :class:`PlanFileError`
    naming the file (and the line and column of a syntax error)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PlanFileError("no such file", path=path) from None
    except OSError as exc:
        raise PlanFileError(f"cannot read: {exc.strerror}", path=path) from None
    except UnicodeDecodeError:
        raise PlanFileError("not UTF-8 text", path=path) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlanFileError(f"invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}", path=path) from None
    except RecursionError:
        raise PlanFileError("invalid JSON: nested too deeply", path=path) from None
    except ValueError as exc:  # an integer longer than Python's digit limit
        raise PlanFileError(f"invalid JSON: {exc}", path=path) from None


def read_plan(path: str | Path) -> Plan:
    """Read a result JSON written by :func:`write_plan`."""
    return plan_from_dict(read_json_file(path), Path(path))
