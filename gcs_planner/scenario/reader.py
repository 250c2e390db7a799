"""The scenario tree reader: a parsed TOML tree -> a validated :class:`~gcs_planner.scenario.schema.Scenario`.

Every key is checked (type, presence, no unknown keys); every problem is a
:class:`~gcs_planner.errors.ConfigError` naming the source and the dotted key (``formation.spacing_m``).
Terrain files (grids, GeoTIFF DEMs) named by the tree are read here, relative to ``base_dir``.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from gcs_planner.errors import ConfigError
from gcs_planner.plan import GeoOrigin
from gcs_planner.scenario.schema import (Bounds, CostWeights, Formation, NoFlyZone, Scenario, VehicleLimits,
                                         _rewrap, register_tree_builder)
from gcs_planner.scenario.terrain import AnalyticTerrain, GridTerrain, Terrain, load_geotiff, load_grid_file

__all__ = ["build", "parse_toml"]

_MISSING = object()


class _Table:
    """Typed, key-checked access to one TOML table; ``path`` is its dotted key ('' at the top)."""

    def __init__(self, tree: Any, path: str, source: str):
        self.path = path
        self.source = source
        if not isinstance(tree, Mapping):
            raise ConfigError(f"must be a table, got {type(tree).__name__}", source=source, field=path or None)
        self.tree = tree
        self.used: set[str] = set()

    def key(self, k: str) -> str:
        return f"{self.path}.{k}" if self.path else k

    def error(self, k: str, message: str) -> ConfigError:
        return ConfigError(message, source=self.source, field=self.key(k))

    def has(self, k: str) -> bool:
        return k in self.tree

    def raw(self, k: str, default: Any = _MISSING) -> Any:
        self.used.add(k)
        if k not in self.tree:
            if default is _MISSING:
                where = f"[{self.path}]" if self.path else "the top level"
                raise self.error(k, f"missing required key {k!r} in {where}")
            return default
        return self.tree[k]

    def number(self, k: str, default: Any = _MISSING) -> Any:
        v = self.raw(k, default)
        if v is default and default is not _MISSING:
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(k, f"must be a number, got {_tname(v)} {v!r}")
        try:
            return float(v)
        except OverflowError:
            raise self.error(k, f"must be a number a float can hold, got an integer of {len(str(abs(v)))} digits") from None

    def integer(self, k: str, default: Any = _MISSING) -> Any:
        v = self.raw(k, default)
        if v is default and default is not _MISSING:
            return v
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(k, f"must be an integer, got {_tname(v)} {v!r}")
        return v

    def string(self, k: str, default: Any = _MISSING) -> Any:
        v = self.raw(k, default)
        if v is default and default is not _MISSING:
            return v
        if not isinstance(v, str):
            raise self.error(k, f"must be a string, got {_tname(v)} {v!r}")
        return v

    def numbers(self, k: str, length: int | None = None, default: Any = _MISSING) -> Any:
        v = self.raw(k, default)
        if v is default and default is not _MISSING:
            return v
        if not isinstance(v, (list, tuple)) or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v):
            raise self.error(k, f"must be an array of numbers, got {_tname(v)} {v!r}")
        if length is not None and len(v) != length:
            raise self.error(k, f"must have {length} numbers, got {len(v)}")
        try:
            return tuple(float(x) for x in v)
        except OverflowError:
            raise self.error(k, "holds an integer too large for a float") from None

    def table(self, k: str, default: Any = _MISSING) -> "_Table":
        v = self.raw(k, default)
        if v is not _MISSING and v is default:
            return _Table({}, self.key(k), self.source)
        if not isinstance(v, Mapping):
            raise self.error(k, f"must be a table [{self.key(k)}], got {_tname(v)}")
        return _Table(v, self.key(k), self.source)

    def tables(self, k: str) -> list["_Table"]:
        v = self.raw(k, [])
        if not isinstance(v, (list, tuple)):
            raise self.error(k, f"must be an array of tables [[{self.key(k)}]], got {_tname(v)}")
        return [_Table(t, f"{self.key(k)}[{i}]", self.source) for i, t in enumerate(v)]

    def done(self) -> None:
        """Reject keys nobody asked for."""
        extra = [k for k in self.tree if k not in self.used]
        if extra:
            where = f"section [{self.path}]" if self.path else "the top level"
            allowed = ", ".join(sorted(self.used))
            raise self.error(extra[0], f"unknown key {extra[0]!r} in {where} (allowed: {allowed})")

    def build(self, factory: Callable[..., Any], **kwargs: Any) -> Any:
        """``factory(**kwargs)`` with its ConfigErrors placed under this table's key and source."""
        self.done()
        try:
            return factory(**kwargs)
        except ConfigError as err:
            raise _rewrap(err, self.path or None, self.source) from None


def _tname(v: Any) -> str:
    return {bool: "boolean", int: "integer", float: "float", str: "string", list: "array",
            dict: "table"}.get(type(v), type(v).__name__)


def build(tree: Mapping[str, Any], source: str, base_dir: Path) -> Scenario:
    top = _Table(tree, "", source)
    name = top.string("name", None)
    if name is None:
        name = Path(source).stem if not source.startswith("<") else "unnamed"
    description = top.string("description", "")
    n_waypoints = top.integer("n_waypoints")
    cell_size_m = top.number("cell_size_m", 1.0)
    start_m = top.numbers("start_m", 3)
    goal_m = top.numbers("goal_m", 3)

    t = top.table("origin")
    origin = t.build(GeoOrigin, lat_deg=t.number("lat_deg"), lon_deg=t.number("lon_deg"), alt_m=t.number("alt_m"))

    t = top.table("bounds")
    bounds = t.build(Bounds, x_min_m=t.number("x_min_m"), x_max_m=t.number("x_max_m"),
                     y_min_m=t.number("y_min_m"), y_max_m=t.number("y_max_m"))

    t = top.table("formation")
    formation = t.build(Formation, kind=t.string("kind"), n_uav=t.integer("n_uav"),
                        spacing_m=t.number("spacing_m"), heading_deg=t.number("heading_deg", None),
                        goal_heading_deg=t.number("goal_heading_deg", None))

    t = top.table("limits")
    limits = t.build(
        VehicleLimits,
        speed_min_mps=t.number("speed_min_mps"),
        speed_max_mps=t.number("speed_max_mps"),
        yaw_max_deg=t.number("yaw_max_deg"),
        pitch_max_deg=t.number("pitch_max_deg"),
        alt_max_m=t.number("alt_max_m"),
        clearance_m=t.number("clearance_m"),
        safety_distance_m=t.number("safety_distance_m"),
    )

    t = top.table("weights", {})
    d = CostWeights()
    weights = t.build(
        CostWeights,
        length=t.number("length", d.length),
        threat=t.number("threat", d.threat),
        chara=t.number("chara", d.chara),
        coord=t.number("coord", d.coord),
        coord_penalty=t.number("coord_penalty", d.coord_penalty),
    )

    nfz = []
    for t in top.tables("nfz"):
        nfz.append(t.build(NoFlyZone, x_m=t.number("x_m"), y_m=t.number("y_m"), radius_m=t.number("radius_m"),
                           height_m=t.number("height_m", limits.alt_max_m)))

    terrain = _build_terrain(top.table("terrain", {"kind": "analytic"}), source, base_dir, origin, bounds,
                             cell_size_m)
    top.done()
    return Scenario(
        name=name,
        description=description,
        bounds=bounds,
        terrain=terrain,
        nfz=tuple(nfz),
        formation=formation,
        start_m=start_m,
        goal_m=goal_m,
        limits=limits,
        n_waypoints=n_waypoints,
        weights=weights,
        origin=origin,
        cell_size_m=cell_size_m,
        source=source,
    )


_TERRAIN_KINDS = ("analytic", "grid", "geotiff")


def _build_terrain(t: _Table, source: str, base_dir: Path, origin: GeoOrigin, bounds: Bounds,
                   cell_size_m: float) -> Terrain:
    kind = t.string("kind", "analytic")
    if kind == "analytic":
        hills = t.raw("hills", [])
        if not isinstance(hills, (list, tuple)):
            raise t.error("hills", f"must be an array of [x_m, y_m, height_m, sigma_x_m, sigma_y_m], got {_tname(hills)}")
        for i, h in enumerate(hills):
            if (not isinstance(h, (list, tuple))
                    or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in h)):
                raise ConfigError(f"must be an array of 5 numbers, got {h!r}", source=source,
                                  field=f"{t.path}.hills[{i}]")
        return t.build(AnalyticTerrain, base_m=t.number("base_m", 0.0), hills=tuple(tuple(h) for h in hills))
    if kind == "grid":
        x0 = t.number("x0_m", 0.0)
        y0 = t.number("y0_m", 0.0)
        cell = t.number("cell_m")
        if t.has("file") == t.has("heights_m"):
            raise t.error("file", "give exactly one of 'file' (a .npy or .csv grid) or 'heights_m' (inline rows)")
        if t.has("file"):
            path = (base_dir / t.string("file")).resolve()
            heights = load_grid_file(path, source=source, field_name=t.key("file"))
            spec: dict[str, Any] | None = {"kind": "grid", "file": str(path), "x0_m": x0, "y0_m": y0, "cell_m": cell}
        else:
            rows = t.raw("heights_m")
            if (not isinstance(rows, list) or not rows
                    or any(not isinstance(r, list) or any(isinstance(x, bool) or not isinstance(x, (int, float))
                                                          for x in r) for r in rows)
                    or len({len(r) for r in rows}) != 1):
                raise t.error("heights_m", "must be an array of equal-length arrays of numbers (rows going north)")
            heights = np.asarray(rows, dtype=float)
            spec = None
        return t.build(GridTerrain, heights_m=heights, x0_m=x0, y0_m=y0, cell_m=cell, spec=spec)
    if kind == "geotiff":
        path = (base_dir / t.string("file")).resolve()
        default_res = max(cell_size_m, max(bounds.x_max_m - bounds.x_min_m, bounds.y_max_m - bounds.y_min_m) / 500.0)
        res = t.number("resolution_m", default_res)
        if res <= 0:
            raise t.error("resolution_m", f"must be > 0, got {res}")
        t.done()
        spec = {"kind": "geotiff", "file": str(path), "resolution_m": res}
        return load_geotiff(path, origin, x_min_m=bounds.x_min_m, x_max_m=bounds.x_max_m,
                            y_min_m=bounds.y_min_m, y_max_m=bounds.y_max_m, resolution_m=res, spec=spec,
                            source=source, field_name=t.key("file"))
    raise t.error("kind", f"unknown terrain kind {kind!r} (use one of {', '.join(_TERRAIN_KINDS)})")


def parse_toml(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        # tomllib's message ends with "(at line L, column C)" or "(at end of document)"
        msg = str(exc)
        if "end of document" in msg:
            msg += f" (line {text.count(chr(10)) + (0 if text.endswith(chr(10)) else 1)} is the last)"
        raise ConfigError(f"invalid TOML: {msg}", source=source) from None
    except RecursionError:
        raise ConfigError("invalid TOML: nested too deeply", source=source) from None
    except ValueError as exc:  # an integer longer than Python's digit limit
        raise ConfigError(f"invalid TOML: {exc}", source=source) from None


def embedded_dir() -> Path:
    """The folder of the embedded scenarios (package data ``gcs_planner/scenario/embedded``)."""
    return Path(str(resources.files("gcs_planner.scenario"))) / "embedded"


def scenario_from_dict(tree: Mapping[str, Any], source: str | Path = "<dict>", *,
                       base_dir: str | Path | None = None) -> Scenario:
    """Build and validate a scenario from a TOML-like tree (what :meth:`Scenario.from_dict` calls).

    ``source`` is used in error messages; relative terrain file paths resolve against
    ``base_dir`` (default: the embedded folder for ``<embedded:NAME>``, the folder of ``source``
    if it is a file path, else the cwd).
    """
    src = str(source)
    if base_dir is None:
        if src.startswith("<embedded:"):
            base_dir = embedded_dir()
        elif src.startswith("<"):
            base_dir = Path.cwd()
        else:
            base_dir = Path(src).parent
    return build(tree, src, Path(base_dir))


register_tree_builder(scenario_from_dict)
